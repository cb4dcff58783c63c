"""Bad input gets one clear line naming the file or argument, its value and the fix, and no
output destroys an input (issue 32)."""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ex2_gym.evaluation.episodes import EpisodeSetError, check_episode_set, finish_set, load_episode_set


def _set_with(edit):
    doc, _ = load_episode_set("mini")
    body = copy.deepcopy({k: v for k, v in doc.items() if k not in ("format", "version", "checksum")})
    edit(body["episodes"][1])
    return finish_set(body)  # a correct checksum: the field itself must be refused


@pytest.mark.parametrize(("edit", "message"), [
    (lambda e: e.update(seed=1.7), "field 'episodes[1].seed' is 1.7; expected an integer"),
    (lambda e: e.update(seed="40"), "field 'episodes[1].seed' is '40'; expected an integer"),
    (lambda e: e.update(seed=True), "field 'episodes[1].seed' is true; expected an integer"),
    (lambda e: e.update(seed=2**32), "field 'episodes[1].seed' is 4294967296; expected a value < 4294967296"),
    (lambda e: e["start"].__setitem__(2, 1e30), "1e+30]: out of range (|x|, |y| <= 10000 m, |yaw| <= 4 pi rad)"),
    (lambda e: e["start"].__setitem__(0, float("nan")), "field 'episodes[1].start[0]' is nan; expected a finite"),
    (lambda e: e.update(start=[1, 2]), "field 'episodes[1].start' is [1, 2]: expected [x, y, yaw]"),
    (lambda e: e.update(scene=""), "field 'episodes[1].scene' is ''; expected a non-empty string"),
    (lambda e: e.update(scene="test/99"), "field 'episodes[1].scene' is 'test/99': not a procedural house (train/00"),
    (lambda e: e.update(scene="x" * 1000), "field 'episodes[1].scene' is 'xxxxxxxx"),
    (lambda e: e.update(id="é" * 100), "field 'episodes[1].id' is 'éééé"),
    (lambda e: e.pop("id"), "field 'episodes[1].id' is missing"),
])
def test_episode_set_fields_are_strictly_typed(tmp_path, edit, message):
    doc = json.loads(json.dumps(_set_with(edit)))  # as read back from a file
    with pytest.raises(EpisodeSetError) as err:
        check_episode_set(doc, "my-set.json")
    assert str(err.value).startswith("my-set.json: ") and message in str(err.value)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("generator", {}, "field 'generator' is an object; expected a string"),
    ("scene_options", [1], "field 'scene_options' is a list of 1; expected an object"),
    ("scene_paths", "absolute", "field 'scene_paths' is 'absolute'; expected 'relative'"),
    ("seed", 2.5, "field 'seed' is 2.5; expected an integer"),
    ("seed", None, "field 'seed' is missing or null; a set records the seed"),
    ("generator", None, "field 'generator' is missing or null"),
    ("generator", "blender", "field 'generator' is 'blender'; expected procedural-v<N> or datasets-v<N>"),
    ("generator", "procedural-v0", "drawn on procedural-v0 houses, and this ex2-gym builds procedural-v1, whose"),
])
def test_episode_set_header_fields_are_typed(field, value, message):
    doc, _ = load_episode_set("mini")
    body = {k: v for k, v in doc.items() if k not in ("format", "version", "checksum")} | {field: value}
    with pytest.raises(EpisodeSetError) as err:
        check_episode_set(json.loads(json.dumps(finish_set(body))), "my-set.json")
    assert str(err.value).startswith("my-set.json: ") and message in str(err.value)


def test_an_output_never_replaces_an_input(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.metrics.cli import main as score_captions

    mine = tmp_path / "mine"  # the user's own folder, not a run
    mine.mkdir()
    (mine / "table.md").write_text("my notes")
    with pytest.raises(SystemExit):
        bench(["--agent", "baselines.random", "--split", "mini", "--out", str(mine)])
    assert "holds files but no run.json or records/" in capsys.readouterr().err
    assert (mine / "table.md").read_text() == "my notes" and sorted(p.name for p in mine.iterdir()) == ["table.md"]
    records = tmp_path / "speech.json"
    records.write_text("{}")
    with pytest.raises(SystemExit):
        score_captions([str(records), "-o", str(records)])
    assert "is the speech records being scored" in capsys.readouterr().err and records.read_text() == "{}"
    from baselines.captioners.cli import main as captions

    ckpt = tmp_path / "checkpoint.pt"
    ckpt.write_bytes(b"not touched")
    with pytest.raises(SystemExit):
        captions(["pack", str(ckpt), "-o", str(ckpt)])
    assert "is the checkpoint being packed" in capsys.readouterr().err and ckpt.read_bytes() == b"not touched"


def test_an_agent_that_never_returns_ends_the_run_with_a_message(tmp_path, monkeypatch, capsys):
    from ex2_gym.evaluation.cli import main as bench

    (tmp_path / "stuck_agent.py").write_text(
        "import time\n\nclass A:\n    def reset(self, seed):\n        self.t = 0\n"
        "    def act(self, observation, info):\n        self.t += 1\n"
        "        while self.t == 3:\n            time.sleep(0.05)\n        return 0\n\n"
        "def make_agent():\n    return A()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(SystemExit) as stop:
        bench(["--agent", "stuck_agent", "--split", "mini", "--episodes", "1", "--step-timeout", "1",
               "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err
    assert "agent 'stuck_agent''s act() at step 2 of test/00#00 did not return within 1 s (--step-timeout)" in err


@pytest.mark.parametrize("where, plugin, said", [
    ("import", "import sys\nsys.exit(0)\n", "--agent 'quits': importing 'quits' called sys.exit(0)"),
    ("factory", "import os\n\ndef make_agent():\n    os._exit(0)\n", "make_agent(**{}) called os._exit(0)"),
    ("act", "import os\n\nclass A:\n    def reset(self, seed):\n        pass\n"
            "    def act(self, observation, info):\n        os._exit(0)\n\ndef make_agent():\n    return A()\n",
     "failed with agent 'quits': it called os._exit(0)"),
])
def test_a_plugin_that_ends_the_process_fails_the_run_with_a_message(tmp_path, where, plugin, said):
    """An agent run in the bench's own process (``--workers 1``) that calls ``sys.exit(0)`` or
    ``os._exit(0)`` at import, in its factory or in ``act`` once ended the run with exit 0, no
    results and no message (issue 44): now the run fails, exit 2, saying what the plugin did."""
    (tmp_path / "quits.py").write_text(plugin)
    res = subprocess.run([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "quits", "--split", "mini",
                          "--episodes", "1", "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300,
                         env=os.environ | {"PYTHONPATH": str(tmp_path)})
    assert res.returncode == 2 and said in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "run" / "results.json").exists()


@pytest.mark.parametrize("where, plugin, said", [
    ("import", "import time\ntime.sleep(600)\n", "loading agent 'hung' (its import and make_agent)"),
    ("factory", "import time\n\ndef make_agent():\n    time.sleep(600)\n",
     "loading agent 'hung' (its import and make_agent)"),
    ("reset", "import time\n\nclass A:\n    def reset(self, seed):\n        time.sleep(600)\n"
              "    def act(self, observation, info):\n        return 0\n\ndef make_agent():\n    return A()\n",
     "agent 'hung''s reset() of test/00#00"),
    ("reset_batch", "import time\n\nclass A:\n    def reset_batch(self, seeds):\n        time.sleep(600)\n"
                    "    def act_batch(self, observations, infos):\n        return [0] * len(observations)\n"
                    "    def reset(self, seed):\n        pass\n"
                    "    def act(self, observation, info):\n        return 0\n\n"
                    "def make_agent():\n    return A()\n", "agent 'hung''s reset_batch() of test/00#00"),
])
def test_step_timeout_covers_the_import_the_factory_and_reset(tmp_path, where, plugin, said):
    """``--step-timeout`` limits every call into a plugin, not only ``act`` (issue 44): an agent
    that hangs at import, in its factory or in ``reset()`` ends the run with a message."""
    (tmp_path / "hung.py").write_text(plugin)
    res = subprocess.run([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "hung", "--split", "mini",
                          "--episodes", "1", "--step-timeout", "2", "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300,
                         env=os.environ | {"PYTHONPATH": str(tmp_path)})
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert said in res.stderr and "did not return within 2 s (--step-timeout)" in res.stderr, res.stderr


def test_a_run_stopped_and_continued_mid_step_goes_on_but_a_stuck_step_still_times_out():
    """Ctrl-Z then ``fg`` (SIGSTOP, SIGCONT) during a call: the time stopped does not count."""
    import os
    import signal
    import subprocess
    import time

    from ex2_gym.evaluation.run import StepAlarm, StepTimeoutError

    with StepAlarm(0.5) as alarm:
        with alarm.limit("agent 'slow''s act()"):
            waker = subprocess.Popen(["sh", "-c", f"sleep 1.5; kill -CONT {os.getpid()}"])
            os.kill(os.getpid(), signal.SIGSTOP)  # stopped past the limit, then continued
            time.sleep(0.2)  # the rest of the call, within its limit
        waker.wait()
        with pytest.raises(StepTimeoutError, match=r"agent 'slow''s act\(\) did not return within 0.5 s"):
            with alarm.limit("agent 'slow''s act()"):
                time.sleep(5)


def test_a_ray_address_where_nothing_listens_is_a_clear_error(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench

    with pytest.raises(SystemExit) as stop:
        bench(["--agent", "baselines.random", "--split", "mini", "--backend", "ray", "--ray-address", "127.0.0.1:1",
               "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "--ray-address '127.0.0.1:1': no Ray head answers there" in err


def test_deep_json_corrupt_gzip_and_bad_unicode_are_the_projects_own_errors(tmp_path):
    import gzip

    from ex2_gym.captioning import CaptionerError, check_captions
    from ex2_gym.evaluation.records import EpisodeRecordError, read_record
    from ex2_gym.evaluation.submission import SubmissionError, read_submission
    from ex2_gym.metrics.speech_records import RecordError, load_speech_records

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    for read, error in ((lambda p: load_episode_set(str(p)), EpisodeSetError), (read_submission, SubmissionError),
                        (load_speech_records, RecordError), (read_record, EpisodeRecordError)):
        with pytest.raises(error, match=r"deep\.json"):
            read(deep)
    packed = bytearray(gzip.compress(json.dumps({"format": "ex2-submission", "pad": "x" * 5000}).encode()))
    packed[len(packed) // 2] ^= 0xFF  # one flipped byte
    sub = tmp_path / "flipped.ex2sub"
    sub.write_bytes(bytes(packed))
    with pytest.raises(SubmissionError, match=r"flipped\.ex2sub: not a readable submission"):
        read_submission(sub)
    with pytest.raises(CaptionerError, match="not valid Unicode"):
        check_captions("my.captioner", ["a chair \ud800"], 1, "step 20 of test/00#00")


@pytest.fixture(scope="module")
def one_record(tmp_path_factory):
    """A real 40-step record of the random agent."""
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.evaluation.episodes import draw_episode_set

    root = tmp_path_factory.mktemp("rec")
    (root / "set.json").write_text(json.dumps(draw_episode_set("r", "val", per_house=1, houses=1, seed=2, steps=40)))
    assert bench(["--agent", "baselines.random", "--split", str(root / "set.json"), "--out", str(root / "run")]) == 0
    return next((root / "run" / "records").glob("*.json"))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda r: r["area_seen"].__setitem__(-1, 9999.0), "'area_seen' ends at 9999.0 m² but the steps' 'new_area'"),
    (lambda r: r.update(area_seen=[r["area_seen"][-1] + 1, r["area_seen"][-1]]), "areas (m² >= 0) that never shrink"),
    (lambda r: r.update(objects_seen=500), "'objects_seen' 500 must be between 0 and 'objects_total'"),
    (lambda r: r["surprisal"].__setitem__(3, float("nan")), "field 'surprisal[3]' is nan; expected a finite number"),
    (lambda r: r["poses"][1].__setitem__(0, 1e30), "field 'poses[1]' is [1e+30,"),
    (lambda r: r["poses"][1].__setitem__(2, 1e30), "expected a heading within 4 pi rad"),
    (lambda r: r["poses"].__setitem__(3, [0.0, "x", 0.0]), "field 'poses[3][1]' is 'x'; expected a number"),
    (lambda r: r.update(collisions=41), "'collisions' 41 must be between 0 and the 40 steps"),
    (lambda r: r.update(collisions=-1), "field 'collisions' is -1; expected a value >= 0"),
    (lambda r: r["surprisal"].__setitem__(3, "0.5"), "field 'surprisal[3]' is '0.5'; expected a number"),
    (lambda r: r.update(steps="40"), "field 'steps' is '40'; expected an integer"),
    (lambda r: r.update(actions="01x"), "field 'actions' is '01x'"),
    (lambda r: r["decisions"].append({"step": 99, "objects": 1, "depth": 1.0}), "decisions[2].step is 99"),
    (lambda r: r["decisions"][0].update(text="a chair \ud800", category_fractions={"chair": 0.9, "bed": 0.9}),
     "field 'decisions[0].text' is 'a chair \\ud800': a lone surrogate"),
    (lambda r: r["decisions"][0].update(text="a chair", category_fractions={"chair": 0.9, "bed": 0.9}),
     "decisions[0].category_fractions add up to 1.800"),
])
def test_a_record_edited_by_hand_is_refused_on_resume(tmp_path, one_record, edit, message):
    from ex2_gym.evaluation.records import EpisodeRecordError, read_record

    rec = json.loads(one_record.read_text())
    edit(rec)
    path = tmp_path / one_record.name
    path.write_text(json.dumps(rec))
    with pytest.raises(EpisodeRecordError) as err:
        read_record(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value)
    assert "delete the file to run that episode again" in str(err.value)


def test_a_worker_that_dies_is_reported_with_how_it_ended(tmp_path, monkeypatch, capsys):
    from ex2_gym.evaluation.cli import main as bench

    (tmp_path / "dying_agent.py").write_text(
        "import os\n\nclass A:\n    def reset(self, seed):\n        self.t = 0\n"
        "    def act(self, observation, info):\n        self.t += 1\n        if self.t == 3:\n            os._exit(7)\n"
        "        return 0\n\ndef make_agent():\n    return A()\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers get the same sys.path
    with pytest.raises(SystemExit) as stop:
        bench(["--agent", "dying_agent", "--split", "mini", "--episodes", "2", "--workers", "2", "--batch", "1",
               "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    # the exit code is named when the pool still lists the dead process (it may have dropped it)
    assert stop.value.code == 2 and "a worker process of agent 'dying_agent' died" in err
    assert " at step 2 of episode(s) " in err and "no episode had finished" in err
    assert "(exit code 7)" in err or "died at step" in err
    assert "Traceback" not in err and err.count("ex2-bench: error:") == 1 and err.endswith("to resume\n")


@pytest.mark.parametrize(("args", "message"), [
    (["--gamma", "2"], "--gamma 2.0: expected a discount in (0, 1]"),
    (["--warmup-steps", "-5"], "--warmup-steps -5: expected a number of steps >= 0"),
    (["--resolution", "3"], "--resolution 3: expected an image side of 8 to 2048 pixels"),
    (["--n-envs", "9" * 30], "--n-envs 1e+30: expected at most 256 environments"),
    (["--threads", "-2"], "--threads -2: expected 0 (torch's default) to 256 torch threads"),
    (["--curiosity-options", "penalty=nan"], "'nan' is not a finite number"),
    (["--learning-rate", "inf"], "--learning-rate inf: expected a positive step size"),
])
def test_ex2_train_refuses_numbers_out_of_range(args, message, capsys):
    from baselines.train import parse_args

    with pytest.raises(SystemExit):
        parse_args(["--agent", "ex2", *args])
    assert message in capsys.readouterr().err


def test_a_set_is_never_written_under_a_name_its_readers_refuse(tmp_path, capsys):
    from ex2_gym.evaluation.episodes import draw_episode_set
    from ex2_gym.scene_cli import main as scene

    assert scene(["episodes", "test/00", "--name", "../../x", "-o", str(tmp_path / "x.json")]) == 2
    assert "--name '../../x': a set's name names output folders" in capsys.readouterr().err
    assert scene(["episodes", "test/00", "--name", "n" * 101, "-o", str(tmp_path / "x.json")]) == 2
    assert "must be at most 100 letters" in capsys.readouterr().err
    assert scene(["episodes", "test/00", "--name", "", "-o", str(tmp_path / "x.json")]) == 2
    assert "--name '': pass the set's name, or leave --name out to name it after the file ('x')" in \
        capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
    with pytest.raises(EpisodeSetError, match="set name 'a/b'"):
        draw_episode_set("a/b", "val", per_house=1, houses=1, seed=0, steps=10)


def test_a_malformed_set_or_submission_names_what_is_wrong(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench

    doc, _ = load_episode_set("mini")
    for value, message in ((None, "field 'episodes' is missing"), ({"a": 1}, "field 'episodes' is an object")):
        bad = dict(doc)
        bad.pop("episodes")
        if value is not None:
            bad["episodes"] = value
        with pytest.raises(EpisodeSetError, match=message):
            check_episode_set(bad, "set.json")
    for content, message in (("null", "holds a JSON null, not a submission"),
                             ("[1, 2]", "holds a JSON array, not a submission"),
                             ('"text"', "holds a JSON string, not a submission"),
                             ('{"format": "ex2-episode-set"}', "holds a format 'ex2-episode-set', not a submission")):
        sub = tmp_path / "s.ex2sub"
        sub.write_text(content)
        with pytest.raises(SystemExit):
            bench(["score", str(sub), "--out", str(tmp_path / "out")])
        assert message in capsys.readouterr().err


def test_env_arguments_of_the_wrong_type_say_what_is_expected():
    import gymnasium as gym

    import ex2_gym  # noqa: F401

    with pytest.raises(TypeError, match=r"expected an ex2_gym\.sim\.AgentConfig"):
        gym.make("ExploreExplain-v0", scene="test/00", agent={"forward_step": 0.5})
    env = gym.make("ExploreExplain-v0", scene="test/00", width=16, height=16)
    with pytest.raises(TypeError, match=r"reset\(options='scene'\): expected a dict"):
        env.reset(options="scene")


def test_a_folder_where_a_file_is_expected_says_so(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench

    folder = tmp_path / "stuff"
    folder.mkdir()
    for args, message in (
            (["--agent", str(folder)], "is a folder; pass the module's file"),
            (["--agent", "baselines.random", "--split", str(folder)], "is a folder; pass a set file (.json)"),
            (["--agent", "baselines.ex2", "--agent-option", f"checkpoint={folder}"],
             "is a folder; pass the exported policy file")):
        with pytest.raises(SystemExit):
            bench([*args, "--out", str(tmp_path / "out"), *([] if "--split" in args else ["--split", "mini"])])
        assert message in capsys.readouterr().err, args


def test_a_scene_too_large_for_a_navigable_map_is_refused_before_allocating(tmp_path):
    from ex2_gym.scenes import load_scene
    from ex2_gym.scenes.loaders import SceneLoadError

    obj = tmp_path / "far.obj"  # a floor of 1 m² and one stray vertex 10,000 km away
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 1e7 0 0\nf 1 2 3\nf 2 4 3\nf 1 2 5\n")
    with pytest.raises(SceneLoadError, match=r"far\.obj: the mesh spans 1e\+07 m x [0-9.]+ m across the floor"):
        load_scene(str(obj))


@pytest.mark.parametrize(("content", "message"), [
    ("[1, 2]", "holds a JSON array, not a run's results"),
    ('{"name": "x"', "not valid JSON"),
    ('{"name": 5}', "field 'name' is 5; expected a string"),
    ('{"name": "x", "track": "gold"}',
     "field 'track' is 'gold'; expected 'standard', 'privileged', 'noisy' or 'privileged-noisy'"),
])
def test_submit_names_a_corrupt_results_file(tmp_path, one_record, capsys, content, message):
    from ex2_gym.evaluation.cli import main as bench

    run = one_record.parent.parent
    (tmp_path / "run").mkdir()
    for name in ("run.json", "records"):
        src = run / name
        (tmp_path / "run" / name).symlink_to(src, target_is_directory=src.is_dir())
    (tmp_path / "run" / "results.json").write_text(content)
    with pytest.raises(SystemExit) as stop:
        bench(["submit", str(tmp_path / "run"), "-o", str(tmp_path / "x.ex2sub")])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert f"{tmp_path / 'run' / 'results.json'}: {message}" in err and "Traceback" not in err
    assert not (tmp_path / "x.ex2sub").exists()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: [m], "holds a JSON array, not ex2-bench run metadata"),
    (lambda m: m["episode_set"].update(checksum=7), "field 'episode_set.checksum' is 7; expected a string"),
    (lambda m: m.pop("episode_set") and None, "field 'episode_set' is missing"),
    (lambda m: m.update(steps="40"), "field 'steps' is '40'; expected an integer"),
    (lambda m: m["agent_options"].update(x=json.loads("[" * 80 + "]" * 80)), "nested too deeply"),
])
def test_submit_and_resume_name_a_malformed_run_json(tmp_path, one_record, capsys, edit, message):
    from ex2_gym.evaluation.cli import main as bench

    run = one_record.parent.parent
    meta = json.loads((run / "run.json").read_text())
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "records").symlink_to(run / "records", target_is_directory=True)
    changed = edit(meta)
    text = json.dumps(meta if changed is None else changed)
    (tmp_path / "run" / "run.json").write_text(text)
    for argv in (["submit", str(tmp_path / "run"), "-o", str(tmp_path / "x.ex2sub"), "--name", "x"],
                 ["--agent", "baselines.random", "--split", "mini", "--out", str(tmp_path / "run")]):
        with pytest.raises(SystemExit) as stop:
            bench(argv)
        err = capsys.readouterr().err
        assert stop.value.code == 2 and f"{tmp_path / 'run' / 'run.json'}: " in err and message in err, (argv, err)
        assert "Traceback" not in err and err.count("\n") == 1
    assert (tmp_path / "run" / "run.json").read_text() == text and not (tmp_path / "x.ex2sub").exists()


@pytest.mark.parametrize(("content", "message"), [
    ("[]", "holds a JSON array, not a training run's run.json"),
    ('{"args": 5', "not valid JSON"),
    ('{"args": 5}', "field 'args' is 5; expected an object"),
    ('{"args": {}, "wall_s": -1}', "field 'wall_s' is -1; expected a value >= 0"),
])
def test_ex2_train_names_a_corrupt_run_json_and_keeps_it(tmp_path, content, message):
    from baselines.train import main as train

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "run.json").write_text(content)
    with pytest.raises(SystemExit, match=re.escape(message)) as stop:
        train(["--agent", "ex2", "--steps", "64", "--out", str(tmp_path / "run")])
    assert str(stop.value).startswith(f"ex2-train: error: {tmp_path / 'run' / 'run.json'}: ")
    assert (tmp_path / "run" / "run.json").read_text() == content and not (tmp_path / "run" / "checkpoint").exists()


MANIFEST_CASES = [
    ("ex2", lambda m: m.update(modality="thermal"),
     "field 'modality' is 'thermal': expected one of 'rgbd', 'rgb', 'depth'"),
    ("ex2", lambda m: m["policy"].update(inputs="image+smell"),
     "field 'policy.inputs' is 'image+smell': expected one of"),
    ("ex2", lambda m: m.update(sha256=5), "field 'sha256' is 5; expected a string"),
    ("ex2", lambda m: m.update(version="2"), "field 'version' is '2'; expected 2"),
    ("ex2", lambda m: m.update(policy=[1]), "field 'policy' is a list of 1; expected an object"),
    ("captioner-L1", lambda m: m["config"].update(heads="8"), "field 'config.heads' is '8'; expected an integer"),
    ("captioner-L1", lambda m: m.pop("config"), "field 'config' is missing"),
    ("captioner-L1", lambda m: m["config"].update(dropout=2), "field 'config.dropout' is 2; expected a value <= 1"),
    ("captioner-L1", lambda m: m.update(vocabulary=5), "field 'vocabulary' is 5; expected a list"),
]


@pytest.mark.parametrize(("shipped", "edit", "message"), MANIFEST_CASES)
def test_a_checkpoint_manifest_with_a_bad_field_names_it(tmp_path, shipped, edit, message):
    """A policy's or a captioner's manifest (NAME.json beside NAME.pt) with one field wrong."""
    import shutil

    from baselines.captioners.transformer import TransformerCaptioner
    from baselines.policy import CHECKPOINTS, CheckpointError, PolicyAgent
    from ex2_gym.captioning import CaptionerError

    meta = json.loads((CHECKPOINTS / f"{shipped}.json").read_text())
    edit(meta)
    shutil.copy(CHECKPOINTS / f"{shipped}.pt", tmp_path / "mine.pt")
    (tmp_path / "mine.json").write_text(json.dumps(meta))
    load, error = (PolicyAgent, CheckpointError) if shipped == "ex2" else (TransformerCaptioner, CaptionerError)
    with pytest.raises(error) as err:
        load(tmp_path / "mine.pt")
    assert str(err.value).startswith(f"{tmp_path / 'mine.json'}: {message}")


# Fuzzing the readers: any bytes, any JSON, and valid documents with one part replaced, deleted
# or added give the reader's own error or a valid document, never another exception.
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12)


def _mutated(data, doc):
    """``doc`` (a JSON document) with one value somewhere in it replaced, deleted or added."""
    doc = copy.deepcopy(doc)
    parent, key = None, None
    node = doc
    while isinstance(node, (dict, list)) and node and data.draw(st.integers(0, 3), label="descend") > 0:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        parent, key = node, data.draw(st.sampled_from(keys), label="key")
        node = parent[key]
    what = data.draw(st.sampled_from(("replace", "delete", "add")), label="edit")
    if parent is None:
        return data.draw(JSON_VALUES) if what == "replace" else doc
    if what == "delete":
        del parent[key]
    elif what == "add" and isinstance(parent, dict):
        parent[data.draw(st.text(max_size=8), label="new key")] = data.draw(JSON_VALUES)
    else:
        parent[key] = data.draw(JSON_VALUES, label="value")
    return doc


@pytest.fixture(scope="module")
def documents(one_record):
    """One valid document of each format, and how to read each (with its own error class)."""
    from ex2_gym.evaluation.records import EpisodeRecordError, read_record
    from ex2_gym.evaluation.submission import SubmissionError, check_submission, pack
    from ex2_gym.metrics.speech_records import RecordError, parse_speech_records

    record = json.loads(one_record.read_text())
    set_doc = json.loads((one_record.parent.parent.parent / "set.json").read_text())
    set_episodes = check_episode_set(set_doc, "set.json")
    nav = pack([record], set_doc, set_episodes, "fuzz", "", "standard")
    captioned = copy.deepcopy(nav) | {"captioner": {"spec": "baselines.captioners.oracle", "options": {},
                                                    "resolution": [64, 64], "privileged": True}}
    captioned["episodes"][0]["captions"] = [{"step": 20, "text": "a bed"}, {"step": 40, "text": "a chair"}]
    speech = {"format": "ex2-speech-records", "version": 1, "episodes": [
        {"episode": "val/00#00", "captions": [{"step": 20, "text": "a bed", "category_fractions": {"bed": 0.3}},
                                              {"step": 40, "text": "a chair", "category_fractions": [0.01] * 42}]}]}

    def read_record_doc(doc):
        path = Path(tempfile.mkdtemp()) / "r.json"
        path.write_text(json.dumps(doc))
        return read_record(path)

    return {
        "set": (set_doc, lambda d: check_episode_set(d, "set.json"), EpisodeSetError),
        "record": (record, read_record_doc, EpisodeRecordError),
        "submission": (nav, lambda d: check_submission(d, "s.ex2sub", set_doc, set_episodes), SubmissionError),
        "captioned submission": (captioned, lambda d: check_submission(d, "s.ex2sub", set_doc, set_episodes),
                                 SubmissionError),
        "speech records": (speech, lambda d: parse_speech_records(d, "speech.json"), RecordError),
    }


@pytest.mark.parametrize("kind", ["set", "record", "submission", "captioned submission", "speech records"])
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_documents_give_only_the_readers_own_errors(documents, kind, data):
    doc, read, error = documents[kind]
    read(doc)  # the document itself is valid
    try:
        read(_mutated(data, doc))
    except error as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 1000  # one line


@settings(max_examples=60, deadline=None)
@given(raw=st.binary(max_size=64) | JSON_VALUES.map(lambda v: json.dumps(v).encode()))
def test_any_bytes_give_only_the_readers_own_errors(raw):
    from ex2_gym.evaluation.records import EpisodeRecordError, read_record
    from ex2_gym.evaluation.submission import SubmissionError, read_submission
    from ex2_gym.metrics.speech_records import RecordError, load_speech_records

    path = Path(tempfile.mkdtemp()) / "file.json"
    path.write_bytes(raw)
    for read, error in ((lambda p: load_episode_set(str(p)), EpisodeSetError), (read_record, EpisodeRecordError),
                        (load_speech_records, RecordError), (read_submission, SubmissionError)):
        try:
            read(path)
        except error:
            pass


def _clis():
    from baselines.captioners.cli import main as captions
    from baselines.train import main as train
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.metrics.cli import main as score_captions
    from ex2_gym.preview import main as preview
    from ex2_gym.scene_cli import main as scene

    return {"ex2-bench --out": (bench, ["--agent", "baselines.random", "--split", "mini", "--episodes", "1",
                                        "--out", "{out}"]),
            "ex2-scene episodes -o": (scene, ["episodes", "test/00", "-o", "{out}"]),
            "ex2-scene preview -o": (scene, ["preview", "test/00", "-o", "{out}/p.png"]),
            "ex2-preview -o": (preview, ["test/00", "-o", "{out}/p.png"]),
            "ex2-score-captions -o": (score_captions, ["{records}", "-o", "{out}"]),
            "ex2-bench submit -o": (bench, ["submit", "{run}", "-o", "{out}"]),
            "ex2-captions export -o": (captions, ["export", "--layers", "1", "-o", "{out}"]),
            "ex2-train --export": (train, ["--agent", "ex2", "--export", "{out}", "--out", "{run}"])}


_FOLDER_OUTPUTS = ("ex2-bench --out", "ex2-scene preview -o", "ex2-preview -o")  # a folder is what they take


@pytest.mark.parametrize(("command", "where"), [
    (command, where) for command in ("ex2-bench --out", "ex2-scene episodes -o", "ex2-scene preview -o",
                                     "ex2-preview -o", "ex2-score-captions -o", "ex2-bench submit -o",
                                     "ex2-captions export -o",
                                     "ex2-train --export")
    for where in ("a folder", "under a file", "a name of 300 characters")
    if not (where == "a folder" and command in _FOLDER_OUTPUTS)])
def test_an_output_that_cannot_be_written_is_one_line_before_any_work(tmp_path, command, where):
    from cli_run import run_cli

    main, argv = _clis()[command]
    (tmp_path / "a-file").write_text("mine")
    (tmp_path / "a-folder").mkdir()
    records = tmp_path / "speech.json"
    records.write_text(json.dumps({"format": "ex2-speech-records", "version": 1, "episodes": []}))
    out = {"a folder": tmp_path / "a-folder", "under a file": tmp_path / "a-file" / "x",
           "a name of 300 characters": tmp_path / ("n" * 300)}[where]
    res = run_cli(main, *(a.format(out=out, records=records, run=tmp_path / "run") for a in argv))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()[-1]) < 400 and ("is a folder" in res.stderr or
                                                               "is a file, not a folder" in res.stderr or
                                                               "characters" in res.stderr or
                                                               "too long" in res.stderr.lower())
    assert (tmp_path / "a-file").read_text() == "mine" and not list(tmp_path.glob("**/*.tmp*"))
    assert not (tmp_path / "run").exists()  # nothing was trained or run


def test_run_files_in_the_way_are_named_before_any_episode(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench

    (tmp_path / "run" / "records").mkdir(parents=True)
    (tmp_path / "run" / "results.json").mkdir()
    with pytest.raises(SystemExit) as stop:
        bench(["--agent", "baselines.random", "--split", "mini", "--episodes", "1", "--out", str(tmp_path / "run")])
    assert stop.value.code == 2
    assert "results.json/ is a folder, where the run writes a file; move it out of the way" in capsys.readouterr().err
    assert not any((tmp_path / "run" / "records").iterdir())


class _Payload:
    """Unpickling this creates the file ``marker``: it must never happen."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def _bad_weights(kind, path, marker):
    import pickle

    import torch

    if kind == "truncated":
        torch.save({"model": {"w": torch.zeros(64, 64)}}, path)
        path.write_bytes(path.read_bytes()[:300])
    elif kind == "random bytes":
        path.write_bytes(bytes(range(256)) * 8)
    elif kind == "pickle payload":
        path.write_bytes(pickle.dumps(_Payload(marker)))
    else:  # a torch file of the wrong shape
        torch.save({"something": 1}, path)


@pytest.mark.parametrize("kind", ["truncated", "random bytes", "pickle payload", "another torch file"])
def test_a_damaged_captioner_checkpoint_is_one_line_and_never_runs_code(tmp_path, capsys, kind):
    from baselines.captioners.cli import main as captions

    _bad_weights(kind, tmp_path / "checkpoint.pt", tmp_path / "ran")
    with pytest.raises(SystemExit) as stop:
        captions(["pack", str(tmp_path / "checkpoint.pt"), "-o", str(tmp_path / "packed.pt")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"{tmp_path / 'checkpoint.pt'}: " in err and "pass the checkpoint.pt of a captioner run" in err
    assert not (tmp_path / "ran").exists() and not (tmp_path / "packed.pt").exists()


def test_ex2_train_resuming_from_a_damaged_checkpoint_names_it_and_runs_no_code(tmp_path):
    from dataclasses import asdict

    from baselines.train import parse_args, train

    argv = ["--agent", "coverage", "--steps", "512", "--n-envs", "1", "--out", str(tmp_path / "run")]
    (tmp_path / "run" / "checkpoint").mkdir(parents=True)
    (tmp_path / "run" / "run.json").write_text(json.dumps({"args": asdict(parse_args(argv))}))
    _bad_weights("pickle payload", tmp_path / "run" / "checkpoint" / "ppo.pt", tmp_path / "ran")
    with pytest.raises(SystemExit) as stop:
        train(parse_args(argv))
    assert str(stop.value).startswith(f"ex2-train: error: {tmp_path / 'run' / 'checkpoint' / 'ppo.pt'}: cannot be "
                                      "read as a weights-only torch file (UnpicklingError: ")
    assert "move" in str(stop.value) and not (tmp_path / "ran").exists()


def test_records_deleted_mid_run_are_named_and_a_rerun_records_them_again(tmp_path, monkeypatch, capsys):
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.evaluation.episodes import draw_episode_set

    (tmp_path / "set.json").write_text(json.dumps(draw_episode_set("two", "val", per_house=2, houses=1, seed=3,
                                                                   steps=30)))
    (tmp_path / "deleting_agent.py").write_text(
        "import os, shutil\n\nclass A:\n    episodes = 0\n    def reset(self, seed):\n        A.episodes += 1\n"
        "        self.t = 0\n    def act(self, observation, info):\n        self.t += 1\n"
        "        if A.episodes == 2 and self.t == 5 and os.environ.get('DELETE_RECORDS'):\n"
        "            shutil.rmtree(os.environ['DELETE_RECORDS'])\n        return 0\n\n"
        "def make_agent():\n    return A()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("DELETE_RECORDS", str(tmp_path / "run" / "records"))
    argv = ["--agent", "deleting_agent", "--split", str(tmp_path / "set.json"), "--batch", "1",
            "--out", str(tmp_path / "run")]
    with pytest.raises(SystemExit) as stop:
        bench(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err
    assert "1 of the run's 2 records are gone" in err and "rerun the same ex2-bench command" in err
    monkeypatch.delenv("DELETE_RECORDS")
    assert bench(argv) == 0
    assert "resuming: 1 of 2 episodes already recorded" in capsys.readouterr().err
    assert len(list((tmp_path / "run" / "records").glob("*.json"))) == 2


def test_a_resumed_record_of_another_captioner_is_refused_even_without_run_json(tmp_path, capsys):
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.evaluation.episodes import draw_episode_set

    (tmp_path / "set.json").write_text(json.dumps(draw_episode_set("two", "val", per_house=2, houses=1, seed=3,
                                                                   steps=40)))
    common = ["--agent", "baselines.random", "--split", str(tmp_path / "set.json"), "--out", str(tmp_path / "run")]
    assert bench([*common, "--captioner", "baselines.captioners.oracle", "--episodes", "1"]) == 0
    (tmp_path / "run" / "run.json").unlink()  # as the corrupt-run.json message advises
    record = next((tmp_path / "run" / "records").glob("*.json")).read_bytes()
    results = (tmp_path / "run" / "results.json").read_bytes()
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        bench([*common, "--captioner", "baselines.captioners.constant"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "its captioner is {'spec': 'baselines.captioners.oracle', 'options': {}}" in err
    assert next((tmp_path / "run" / "records").glob("*.json")).read_bytes() == record
    assert (tmp_path / "run" / "results.json").read_bytes() == results  # one row never mixes two captioners


def test_a_folder_given_as_agent_says_it_is_a_folder(tmp_path, capsys):
    from cli_run import run_cli

    from ex2_gym.evaluation.cli import main as bench

    (tmp_path / "agents").mkdir()
    res = run_cli(bench, "--agent", "agents", "--split", "mini", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert res.returncode == 2
    assert "'agents' is a folder, not a module; pass the module's file (--agent agents/NAME.py)" in res.stderr


@pytest.mark.parametrize(("sig", "code", "said"), [("SIGINT", 130, "interrupted"),
                                                   ("SIGTERM", 143, "terminated (SIGTERM)")])
def test_a_signal_mid_run_is_one_line_and_the_resume_gives_the_same_records(tmp_path, monkeypatch, capsys, sig,
                                                                            code, said, terminal_sigint):
    """Ctrl-C, or SIGTERM from ``kill`` or a batch scheduler, in the middle of an episode: one line,
    exit 130 or 143, the finished records kept; the same command then resumes to exactly the
    records of a run that was never stopped."""
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.evaluation.episodes import draw_episode_set

    agent = f"stopping_agent_{sig.lower()}"  # a module of its own per signal (imports are cached)
    (tmp_path / f"{agent}.py").write_text(
        "import os, signal\nfrom pathlib import Path\nimport numpy as np\n\nclass A:\n"
        "    def reset(self, seed):\n        self.rng, self.seed, self.t = np.random.default_rng(seed), seed, 0\n"
        "    def act(self, observation, info):\n        self.t += 1\n"
        "        flag = Path(os.environ['STOP_FLAG'])\n"
        "        if flag.exists() and self.t == 5 and self.seed == int(flag.read_text()):\n"
        "            flag.unlink()\n"
        f"            os.kill(os.getpid(), signal.{sig})\n"
        "        return int(self.rng.integers(3))\n\ndef make_agent():\n    return A()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    set_doc = draw_episode_set("sig", "val", per_house=1, houses=2, seed=4, steps=30)
    (tmp_path / "set.json").write_text(json.dumps(set_doc))
    flag = tmp_path / "stop"
    monkeypatch.setenv("STOP_FLAG", str(flag))
    argv = ["--agent", agent, "--split", str(tmp_path / "set.json"), "--batch", "1"]
    assert bench([*argv, "--out", str(tmp_path / "whole")]) == 0
    flag.write_text(str(set_doc["episodes"][1]["seed"]))  # stop in the second episode
    capsys.readouterr()
    assert bench([*argv, "--out", str(tmp_path / "stopped")]) == code
    err = capsys.readouterr().err
    assert f"ex2-bench: {said}; the episode records written so far are kept" in err and "Traceback" not in err
    records = sorted(p.name for p in (tmp_path / "stopped" / "records").glob("*.json"))
    assert len(records) == 1 and not list(tmp_path.glob("stopped/**/*.tmp*"))
    assert bench([*argv, "--out", str(tmp_path / "stopped")]) == 0
    for path in (tmp_path / "whole" / "records").glob("*.json"):
        assert path.read_bytes() == (tmp_path / "stopped" / "records" / path.name).read_bytes()


@pytest.mark.parametrize(("args", "message"), [
    (["--views-per-batch", "0"], "--views-per-batch 0: expected 1 to 10,000"),
    (["--threads", "9" * 30], "--threads 1e+30: expected 1 to 256"),
    (["--xe-epochs", "-1"], "--xe-epochs -1: expected 0 to 1,000"),
    (["--seed", "-3"], "--seed -3: expected 0 to 4,294,967,295"),
])
def test_ex2_captions_training_arguments_have_ranges(tmp_path, capsys, args, message):
    from baselines.captioners.cli import main as captions

    with pytest.raises(SystemExit) as stop:
        captions(["train", "--layers", "1", "--root", str(tmp_path / "root"), *args])
    assert stop.value.code == 2 and message in capsys.readouterr().err and not (tmp_path / "root").exists()


def test_writers_never_remove_a_file_they_did_not_create(tmp_path):
    """A set written with ``-o set.json`` goes through a temporary file of its own: the user's
    ``set.json.tmp`` beside it is left as it was (issue 44), and no temporary file stays."""
    from ex2_gym.paths import write_atomic
    from ex2_gym.scene_cli import main as scene

    mine = tmp_path / "set.json.tmp"
    mine.write_text("the user's notes")
    assert scene(["episodes", "test/00", "--per-scene", "1", "-o", str(tmp_path / "set.json")]) == 0
    assert mine.read_text() == "the user's notes"
    assert json.loads((tmp_path / "set.json").read_text())["episodes"]
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "set.json").stat().st_mode & 0o777 == 0o666 & ~umask  # as a plain write makes it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set.json", "set.json.tmp"]


    target = tmp_path / "keep.json"  # a write that fails half-way: the target is kept, the temporary file goes
    target.write_text("old")
    with pytest.raises(TypeError):
        write_atomic(target, 3.5)  # type: ignore[arg-type]
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "keep.json", "set.json", "set.json.tmp"]


def test_wrong_values_are_refused_not_truncated_or_ignored(tmp_path):
    """Issue 44's silently wrong cases: each is refused with a message naming the argument."""
    import gymnasium as gym
    import numpy as np

    import ex2_gym  # noqa: F401
    from baselines.ex2 import make_agent
    from baselines.policy import CheckpointError
    from ex2_gym.evaluation.compare import main as compare
    from ex2_gym.scene_cli import main as scene

    for kwargs, said in ((dict(format="bogus"), "format='bogus'"), (dict(max_visible=10**8), "max_visible=")):
        with pytest.raises(ValueError, match=said):
            gym.make("ExploreExplain-v0", **kwargs)
    gym.make("ExploreExplain-v0", hfov=np.float32(90))  # a numpy number is a number
    env = gym.make("ExploreExplain-v0")
    with pytest.raises(ValueError, match="start_pose"):
        env.reset(seed=0, options={"start_pose": (1.0, 2.0, True)})
    with pytest.raises(CheckpointError, match=r"chunk=2\.7: expected a whole number"):
        make_agent(chunk=2.7)
    assert scene(["info", "test/00", "--floor-z", "nan"]) == 2
    assert scene(["info", "test/00", "--floor-z", "0.1"]) == 2  # a procedural house has no floor to override
    row = json.loads((Path(__file__).resolve().parents[1] / "benchmark" / "results" / "random-test-216.json")
                     .read_text())
    bad = copy.deepcopy(row)
    bad["per_episode"][0]["area"] = float("nan")
    (tmp_path / "nan.json").write_text(json.dumps(bad))
    (tmp_path / "row.json").write_text(json.dumps(row))
    with pytest.raises(SystemExit) as stop:
        compare([str(tmp_path / "nan.json"), "--against", str(tmp_path / "row.json")])
    assert stop.value.code == 2
    for edit in (lambda d: d.__setitem__("per_episode", [1, 2]), lambda d: d.pop("name"),
                 lambda d: d.__setitem__("version", "3")):
        bad = copy.deepcopy(row)
        edit(bad)
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(SystemExit):
            compare([str(tmp_path / "bad.json"), "--against", str(tmp_path / "row.json")])


def test_output_paths_that_cannot_be_written_are_named_before_any_work(tmp_path, capsys):
    """An immutable folder (or file) where an output goes is found before any work, in one line
    naming the path and the reason (issue 44): written to with a real write, since permissions
    alone do not stop root."""
    import shutil

    if not shutil.which("chattr") or subprocess.run(["chattr", "+i", str(tmp_path)], capture_output=True).returncode:
        pytest.skip("no chattr +i on this file system (needs root and ext4 or the like)")
    subprocess.run(["chattr", "-i", str(tmp_path)], check=True)
    from baselines.train import parse_args
    from ex2_gym.paths import output_file_problem

    locked, file = tmp_path / "locked", tmp_path / "results.json"
    locked.mkdir()
    file.write_text("{}")
    for path in (locked, file):
        subprocess.run(["chattr", "+i", str(path)], check=True)
    try:
        assert "cannot write there (not permitted: the folder or file is immutable" in \
            output_file_problem(locked / "out.json")
        assert "immutable" in output_file_problem(file)
        with pytest.raises(SystemExit):
            parse_args(["--export", str(locked / "x.pt")])
        err = capsys.readouterr().err
        assert f"--export '{locked / 'x.pt'}': cannot write there" in err and "Traceback" not in err
        assert output_file_problem(tmp_path / "free.json") is None and not list(tmp_path.glob(".ex2-write-check*"))
    finally:
        for path in (locked, file):
            subprocess.run(["chattr", "-i", str(path)], check=True)


def test_ctrl_c_is_one_line_and_endless_sizes_are_refused(tmp_path, terminal_sigint):
    """Ctrl-C in ex2-scene (drawing a large set) ends with one line and exit 130, nothing half
    written; sizes that would run for ever are refused with their limits (issue 44)."""
    import signal
    import time

    from ex2_gym.scene_cli import main as scene

    out = tmp_path / "set.json"
    proc = subprocess.Popen([sys.executable, "-m", "ex2_gym.scene_cli", "episodes", "test", "--per-scene", "10000",
                             "-o", str(out)], stderr=subprocess.PIPE, text=True, preexec_fn=terminal_sigint)
    time.sleep(4)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the set was drawn before the interrupt came")
    assert proc.returncode == 130 and "Traceback" not in err and err.strip().count("\n") == 0, err
    assert "ex2-scene: interrupted; nothing was written" in err and not out.exists()
    assert scene(["episodes", "test/00", "--per-scene", "1000000000", "-o", str(out)]) == 2
    doc = json.loads((Path(__file__).resolve().parents[1] / "ex2_gym" / "evaluation" / "sets" / "mini.json")
                     .read_text())
    doc["steps"] = 10**30
    with pytest.raises(EpisodeSetError, match="field 'steps'"):
        check_episode_set(doc, "huge.json")
