"""``ex2-bench``: runs, records, resume, workers and backends, and its command line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ex2_gym.agents import AgentLoadError, load_agent
from ex2_gym.evaluation.episodes import SETS_DIR, EpisodeSetError, load_episode_set
from ex2_gym.metrics.surprisal import ReferenceModelError, ReferenceSurprisal, navigation_score


def test_navigation_score_sums_windows_of_20():
    s = np.arange(45, dtype=float)  # two full windows, a partial one left out
    assert navigation_score(s) == pytest.approx((s[:20].sum() + s[20:40].sum()) / 2)
    assert np.isnan(navigation_score(np.ones(5)))


def test_reference_model_is_deterministic_and_checked(tmp_path):
    ref = ReferenceSurprisal()
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (11, 8, 84, 84), dtype=np.uint8)
    actions = rng.integers(0, 3, 10)
    a, b = ref.score(frames, actions), ReferenceSurprisal().score(frames, actions)
    assert a.shape == (10,) and np.all(a >= 0)
    np.testing.assert_array_equal(a, b)
    from ex2_gym.metrics.surprisal import REFERENCE_PATH

    tampered = tmp_path / "w.pt"
    tampered.write_bytes(REFERENCE_PATH.read_bytes() + b"\0")
    with pytest.raises(ReferenceModelError, match="does not match"):
        ReferenceSurprisal(tampered)


def _bench(*args, cwd=None):
    """``ex2-bench`` through its ``main(argv)`` in this process (``tests/cli_run.py``)."""
    from cli_run import run_cli

    from ex2_gym.evaluation.cli import main

    return run_cli(main, *args, cwd=cwd)


def test_records_do_not_depend_on_batch_size_or_workers(tmp_path):
    """A batched agent (the eX² policy) and a per-episode one (bump): the same record bytes
    with --batch 1, --batch 3 and --batch 2 over 2 workers."""
    from ex2_gym.evaluation.episodes import draw_episode_set

    path = tmp_path / "set.json"
    doc = draw_episode_set("bt", "val", per_house=3, houses=2, seed=11, steps=40)
    path.write_text(json.dumps(doc))
    for agent in ("baselines.ex2", "baselines.controls:bump"):
        outs = []
        for k, extra in enumerate((["--batch", "1"], ["--batch", "3"], ["--batch", "2", "--workers", "2"])):
            out = tmp_path / f"{agent}-{k}"
            res = _bench("--agent", agent, "--split", str(path), "--out", str(out), *extra)
            assert res.returncode == 0, res.stderr
            outs.append({p.name: p.read_bytes() for p in (out / "records").glob("*.json")})
        assert len(outs[0]) == 6 and outs[0] == outs[1] == outs[2], agent


def test_bench_runs_resumes_and_is_independent_of_workers(tmp_path):
    one = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "2", "--out", str(tmp_path / "a"))
    assert one.returncode == 0, one.stderr
    assert ("| agent | area seen (m²) ↑ | coverage ratio (%) | area at 100 / 250 / 500 steps (m²) | "
            "objects seen (%) ↑ | exploration surprisal ↑ | surprisal (paper's measure) | episodes |") in one.stdout
    two = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "2", "--workers", "2",
                 "--out", str(tmp_path / "b"))
    assert two.returncode == 0, two.stderr
    for rec in (tmp_path / "a" / "records").glob("*.json"):
        assert rec.read_bytes() == (tmp_path / "b" / "records" / rec.name).read_bytes()
    results = json.loads((tmp_path / "a" / "results.json").read_text())
    assert results["episodes"] == 2 and results["summary"]["area"]["mean"] > 0
    assert (tmp_path / "a" / "trajectories.png").stat().st_size > 10_000
    # resume: the records are read back, not rerun; a corrupt one is a clear error and kept
    again = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "2", "--out", str(tmp_path / "a"))
    assert again.returncode == 0 and "resuming: 2 of 2" in again.stderr
    victim = next((tmp_path / "a" / "records").glob("*.json"))
    victim.write_text(victim.read_text()[:100])
    broken = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "2", "--out", str(tmp_path / "a"))
    assert broken.returncode == 2 and "corrupt episode record" in broken.stderr and victim.exists()


def test_bench_bad_agent_is_a_clear_message(tmp_path):
    res = _bench("--agent", "nope.agent", "--split", "mini", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and "cannot import 'nope.agent'" in res.stderr and "Traceback" not in res.stderr


def test_names_that_would_leave_the_output_folder_are_refused(tmp_path):
    from ex2_gym.evaluation.records import record_path

    doc = json.loads((SETS_DIR / "mini.json").read_text())
    for bad, message in (({"name": "x/../../../../tmp/elsewhere"}, "field 'name'"),
                         ({"steps": 0}, "field 'steps' is 0"), ({"steps": "abc"}, "field 'steps'"),
                         ({"steps": 2.5}, "field 'steps'"),
                         ({"episodes": []}, "field 'episodes' is a list of 0; expected a non-empty list")):
        path = tmp_path / "set.json"
        path.write_text(json.dumps(doc | bad))
        with pytest.raises(EpisodeSetError, match=message):
            load_episode_set(str(path))
    res = _bench("--agent", "baselines.random", "--split", "mini", "--name", "../../escape", "--out",
                 str(tmp_path / "o"))
    assert res.returncode == 2 and "--name '../../escape'" in res.stderr
    # distinct ids get distinct record files inside records/
    a, b = record_path(tmp_path, "a/b"), record_path(tmp_path, "a-b")
    assert a != b and a.parent == b.parent == tmp_path / "records"
    assert record_path(tmp_path, "../../x").parent == tmp_path / "records"


def test_a_failing_episode_stops_the_run_with_one_message(tmp_path):
    (tmp_path / "boom_agent.py").write_text(
        "class A:\n    def reset(self, seed):\n        self.t = 0\n"
        "    def act(self, observation, info):\n        self.t += 1\n"
        "        if self.t == 5:\n            raise RuntimeError('sensor unplugged')\n        return 0\n"
        "def make_agent():\n    return A()\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    res = subprocess.run([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "boom_agent", "--split", "mini",
                          "--out", str(tmp_path / "run"), "--batch", "1"], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=600)
    assert res.returncode == 2
    assert "failed with agent 'boom_agent': RuntimeError: sensor unplugged" in res.stderr
    assert "Traceback" not in res.stderr and "rerun the same command to resume" in res.stderr


def _console_bench(*args, cwd):
    """``ex2-bench`` as its console script runs it: the current folder is not on ``sys.path``
    (``python -m`` would put it there)."""
    code = "import sys; sys.path.remove(''); from ex2_gym.evaluation.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def test_an_agent_in_the_current_folder_or_given_as_a_file_loads(tmp_path):
    """What a new user writes first: my_agent.py beside them, run as --agent my_agent (found in
    the current folder, spawned workers included) or --agent path/to/my_agent.py."""
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "helper.py").write_text("PERIOD = 4\n")
    (folder / "my_agent.py").write_text(
        "from helper import PERIOD\n\n\nclass Agent:\n    def reset(self, seed):\n        self.t = 0\n\n"
        "    def act(self, observation, info):\n        self.t += 1\n        return 0 if self.t % PERIOD else 1\n\n\n"
        "def make_agent():\n    return Agent()\n")
    from ex2_gym.evaluation.episodes import draw_episode_set

    short = tmp_path / "short.json"  # two 40-step episodes: what is tested is how the agent is found
    short.write_text(json.dumps(draw_episode_set("short", "test", per_house=1, houses=2, seed=5, steps=40)))
    common = ["--split", str(short), "--workers", "2"]
    here = _console_bench("--agent", "my_agent", *common, "--out", str(tmp_path / "a"), cwd=folder)
    assert here.returncode == 0, here.stderr
    by_file = _console_bench("--agent", str(folder / "my_agent.py"), *common, "--out", str(tmp_path / "b"),
                             cwd=tmp_path)
    assert by_file.returncode == 0, by_file.stderr
    a, b = (json.loads((tmp_path / d / "results.json").read_text()) for d in "ab")
    assert a["name"] == b["name"] == "my_agent" and a["summary"] == b["summary"]
    actions = [[json.loads(p.read_text())["actions"] for p in sorted((tmp_path / d / "records").glob("*.json"))]
               for d in "ab"]
    assert len(actions[0]) == 2 and actions[0] == actions[1] and "1" in actions[0][0]
    missing = _bench("--agent", "their_agent", *common, "--out", str(tmp_path / "c"), cwd=folder)  # in-process
    assert missing.returncode == 2 and "cannot import 'their_agent'" in missing.stderr
    assert "--agent path/to/their_agent.py" in missing.stderr
    no_file = _bench("--agent", "mine/their_agent.py", *common, "--out", str(tmp_path / "c"), cwd=tmp_path)
    assert no_file.returncode == 2 and "no file 'mine/their_agent.py'" in no_file.stderr
    assert not (tmp_path / "c").exists()
    (folder / "needs.py").write_text("import no_such_library_xyz\n")
    with pytest.raises(AgentLoadError, match="the module needs 'no_such_library_xyz': install it"):
        load_agent(str(folder / "needs.py"))


def test_a_record_of_another_episode_is_not_reused(tmp_path):
    out = tmp_path / "run"
    first = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "1", "--out", str(out))
    assert first.returncode == 0, first.stderr
    rec = next((out / "records").glob("*.json"))
    doc = json.loads(rec.read_text())
    doc["start"][0] += 1.0
    rec.write_text(json.dumps(doc))
    again = _bench("--agent", "baselines.random", "--split", "mini", "--episodes", "1", "--out", str(out))
    assert again.returncode == 2 and "its 'start' is" in again.stderr


def test_no_worker_outlives_a_killed_bench(tmp_path):
    import os
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "baselines.random", "--split",
                             "mini", "--workers", "2", "--batch", "1", "--out", str(tmp_path / "run")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children() -> list[int]:
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True).stdout
        return [int(p) for p in out.split()]

    deadline = time.time() + 120
    while time.time() < deadline and len(children()) < 2:
        time.sleep(0.5)
    kids = children()
    assert kids, "the bench started no workers"
    time.sleep(3)  # let them reach their episodes
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 20
    alive = kids
    while time.time() < deadline and alive:
        alive = [k for k in alive if os.path.exists(f"/proc/{k}") and
                 open(f"/proc/{k}/stat").read().split()[2] != "Z"]
        time.sleep(0.5)
    assert not alive, f"workers {alive} outlived their parent"


def test_leaderboard_takes_only_complete_runs_of_shipped_sets(tmp_path):
    from ex2_gym.evaluation import board as report
    from ex2_gym.evaluation.episodes import load_episode_set

    results_dir, board = tmp_path / "benchmark" / "results", tmp_path / "leaderboard.md"
    results_dir.mkdir(parents=True)
    board.write_text("the board\n")
    doc, episodes = load_episode_set("mini")
    target = results_dir / "random-mini.json"
    target.write_text(json.dumps({"episodes": 5}))
    src = tmp_path / "results.json"
    src.write_text("{}")

    def refusal(results, set_doc=doc, size=len(episodes)):
        with pytest.raises(report.PublishRefusedError) as exc:
            report.publish(tmp_path, src, {"name": "random", **results}, set_doc, size)
        return str(exc.value)

    assert "covers 1 of the 4 episodes" in refusal({"steps": doc["steps"], "episodes": 1})
    assert "holds 5 episodes and this run 4" in refusal({"steps": doc["steps"], "episodes": 4})
    assert "only runs of the shipped sets" in refusal({"steps": doc["steps"], "episodes": 4},
                                                       doc | {"checksum": "0" * 64})
    assert "steps per episode" in refusal({"steps": 5, "episodes": 4})
    assert json.loads(target.read_text()) == {"episodes": 5}  # every refusal kept the published file
    assert board.read_text() == "the board\n"
    with pytest.raises(report.PublishRefusedError, match="not an ex2-gym checkout"):
        report.publish(tmp_path / "x", src, {"name": "random"}, doc, 4)


def test_bad_cli_inputs_are_one_line_errors(tmp_path, monkeypatch, capsys):
    from ex2_gym.evaluation.cli import main as bench
    from ex2_gym.metrics.cli import main as score_captions
    from ex2_gym.preview import main as preview

    pkg = tmp_path / "badpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "synerr.py").write_text("def make_agent(:\n")
    (pkg / "raises.py").write_text("def make_agent():\n    raise RuntimeError('boom in factory')\n")
    (pkg / "in_workers.py").write_text(
        "import multiprocessing\nfrom baselines.random import make_agent as _make\n\n\ndef make_agent():\n"
        "    if multiprocessing.current_process().name != 'MainProcess':\n"
        "        raise RuntimeError('only in workers')\n    return _make()\n")
    (tmp_path / "afile").write_text("x")
    (tmp_path / "corrupt").mkdir()
    (tmp_path / "corrupt" / "run.json").write_text("{bad")
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers get the same sys.path
    cases = [
        (["--agent", "baselines.random", "--out", str(tmp_path / "afile")], "is a file; pass a folder"),
        (["--agent", "baselines.random", "--out", ""], "name the run's own folder"),
        (["--agent", "baselines.random", "--ray-address", "127.0.0.1:1", "--out", str(tmp_path / "o")],
         "does nothing without --backend ray"),
        (["--agent", "badpkg.synerr", "--out", str(tmp_path / "o")], "synerr.py:1: syntax error"),
        (["--agent", "badpkg.raises", "--out", str(tmp_path / "o")], "raised RuntimeError: boom in factory (at "),
        (["--agent", "baselines.random", "--agent-option", "speed=3", "--out", str(tmp_path / "o")],
         "bad --agent-option {'speed': 3}"),
        (["--agent", "baselines.ex2", "--agent-option", "deterministic=maybe", "--episodes", "1",
          "--out", str(tmp_path / "d")], "deterministic='maybe': expected true or false"),
        (["--agent", "baselines.random", "--out", str(tmp_path / "corrupt")], "run.json: not valid JSON"),
        (["--agent", "baselines.random", "--workers", "9" * 30, "--out", str(tmp_path / "o")],
         "--workers 1e+30: expected 1 to 1024 worker processes"),
        (["--agent", "baselines.random", "--batch", "0", "--out", str(tmp_path / "o")],
         "--batch 0: expected 1 to 1024 episodes in lockstep per worker"),
        (["--agent", "baselines.random", "--episodes", "9" * 30, "--out", str(tmp_path / "o")],
         "--episodes 1e+30: set 'mini' has 4 episodes; pass at most that many"),
        (["--agent", "baselines.random", "--speaker-period", "10" + "0" * 30, "--out", str(tmp_path / "o")],
         "the speaker would never decide in the set's"),
        (["--agent", "baselines.random", "--device", "gpu0", "--out", str(tmp_path / "o")],
         "--device 'gpu0': expected auto, cpu, cuda or cuda:N"),
        (["--agent", "baselines.random", "--step-timeout", "inf", "--out", str(tmp_path / "o")],
         "--step-timeout inf: expected seconds from 0 to 1,000,000 (0: no limit)"),
        (["--agent", "badpkg.in_workers", "--episodes", "2", "--workers", "2", "--batch", "1",
          "--out", str(tmp_path / "w")],
         "a worker could not start: AgentLoadError: --agent 'badpkg.in_workers': make_agent(**{}) raised "
         "RuntimeError: only in workers"),
    ]
    for args, message in cases:
        capsys.readouterr()
        with pytest.raises(SystemExit) as stop:
            bench(["--split", "mini", *args])
        err = capsys.readouterr().err
        assert stop.value.code == 2 and message in err and "Traceback" not in err, (args, err)
    assert (tmp_path / "afile").read_text() == "x"
    with pytest.raises(SystemExit) as stop:
        score_captions([str(tmp_path)])
    assert stop.value.code == 2 and "is a folder" in capsys.readouterr().err
    assert preview(["test/00", "-o", str(tmp_path), "--size", "16"]) in (0, None)
    assert (tmp_path / "preview-test-00.png").is_file()
    assert f"wrote {tmp_path / 'preview-test-00.png'}" in capsys.readouterr().out


def test_a_runaway_caption_is_refused():
    from ex2_gym.captioning import CaptionerError, check_captions
    from ex2_gym.metrics.speech_records import RecordError, parse_speech_records

    with pytest.raises(CaptionerError, match="a caption of 1,000,000 characters"):
        check_captions("cap", ["x" * 1_000_000], 1, "step 20 of e")
    doc = {"format": "ex2-speech-records", "version": 1,
           "episodes": [{"episode": "e", "captions": [{"step": 1, "text": "a " * 600, "category_fractions": {}}]}]}
    with pytest.raises(RecordError, match="has 1,200 characters"):
        parse_speech_records(doc)


def test_the_ray_backend_writes_the_same_records_and_resumes(tmp_path):
    """Against a local Ray instance started here (ray is in the dev extra): a run recorded in
    this process, half of it copied into a new folder, and the rest recorded there by two Ray
    workers, which find the agent in the driver's current folder: the same record bytes."""
    import shutil

    import ray  # noqa: F401  (fails loudly if the dev extra is not installed)

    from ex2_gym.evaluation.episodes import draw_episode_set

    split = tmp_path / "set.json"
    split.write_text(json.dumps(draw_episode_set("rayset", "val", per_house=2, houses=2, seed=9, steps=40)))
    local, remote = tmp_path / "local", tmp_path / "ray"
    common = ["--agent", "my_bump", "--split", str(split), "--batch", "2"]
    (tmp_path / "my_bump.py").write_text("from baselines.controls import bump as make_agent\n")
    assert _bench(*common, "--out", str(local), cwd=tmp_path).returncode == 0
    names = sorted(p.name for p in (local / "records").glob("*.json"))
    assert len(names) == 4
    (remote / "records").mkdir(parents=True)
    shutil.copy(local / "run.json", remote / "run.json")
    for name in names[:2]:
        shutil.copy(local / "records" / name, remote / "records" / name)
    res = _console_bench(*common, "--out", str(remote), "--backend", "ray", "--workers", "2", cwd=tmp_path)
    assert res.returncode == 0 and "resuming: 2 of 4" in res.stderr, res.stderr
    for name in names:
        assert (remote / "records" / name).read_bytes() == (local / "records" / name).read_bytes(), name
    mine, theirs = (json.loads((d / "results.json").read_text()) for d in (remote, local))
    assert mine["per_episode"] == theirs["per_episode"] and mine["summary"] == theirs["summary"]
