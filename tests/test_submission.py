"""Leaderboard submissions: pack a run, replay it, and refuse every kind of tampering."""

from __future__ import annotations

import copy
import gzip
import json

import pytest

from ex2_gym.evaluation.cli import main as bench
from ex2_gym.evaluation.submission import read_submission


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A small set (2 houses x 2 episodes, 60 steps), a random run and a captioned bump run on
    it, each packed into a submission."""
    from ex2_gym.evaluation.episodes import draw_episode_set

    root = tmp_path_factory.mktemp("sub")
    split = root / "set.json"
    split.write_text(json.dumps(draw_episode_set("subset", "val", per_house=2, houses=2, seed=3, steps=60)))
    nav, cap = root / "nav", root / "cap"
    assert bench(["--agent", "baselines.random", "--split", str(split), "--out", str(nav), "--batch", "2"]) == 0
    assert bench(["--agent", "baselines.controls:bump", "--captioner", "baselines.captioners.constant",
                  "--speaker-period", "15", "--split", str(split), "--out", str(cap)]) == 0
    for run in (nav, cap):
        assert bench(["submit", str(run), "-o", str(run.with_suffix(".ex2sub")), "--split", str(split)]) == 0
    return {"root": root, "split": split, "nav": nav, "cap": cap}


def _score(runs, sub, out, *extra):
    return bench(["score", str(sub), "--split", str(runs["split"]), "--out", str(out), *extra])


def _tampered(runs, tmp_path, edit, which="nav"):
    doc, _ = read_submission(runs[which].with_suffix(".ex2sub"))
    doc = copy.deepcopy(doc)
    edit(doc)
    path = tmp_path / "t.ex2sub"
    path.write_text(json.dumps(doc))
    return path


def test_an_honest_submission_replays_to_the_same_records_and_row(runs, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "score"
    assert _score(runs, runs["nav"].with_suffix(".ex2sub"), out) == 0
    printed = capsys.readouterr().out
    for rec in sorted((runs["nav"] / "records").glob("*.json")):
        assert (out / "records" / rec.name).read_bytes() == rec.read_bytes()
    mine = json.loads((runs["nav"] / "results.json").read_text())
    replayed = json.loads((out / "results.json").read_text())
    assert replayed["summary"] == mine["summary"] and replayed["per_episode"] == mine["per_episode"]
    assert replayed["verification"]["method"] == "replay" and not replayed["verification"]["rescored"]
    row = [line for line in printed.splitlines() if line.startswith("| random ")]
    assert row and row[0].endswith("| replayed |")
    assert (runs["nav"] / "table.md").read_text().replace("self-reported", "replayed") in printed


def test_a_captioned_submission_replays_its_captions_and_table_two(runs, tmp_path):
    out = tmp_path / "score"
    assert _score(runs, runs["cap"].with_suffix(".ex2sub"), out, "--workers", "2") == 0
    for rec in sorted((runs["cap"] / "records").glob("*.json")):
        assert (out / "records" / rec.name).read_bytes() == rec.read_bytes()
    assert json.loads((out / "results.json").read_text())["speech"] == \
        json.loads((runs["cap"] / "results.json").read_text())["speech"]


def test_replay_with_one_or_two_workers_is_identical_and_resumes(runs, tmp_path, capsys):
    sub = runs["nav"].with_suffix(".ex2sub")
    one, two = tmp_path / "one", tmp_path / "two"
    assert _score(runs, sub, one, "--workers", "1", "--batch", "1") == 0
    assert _score(runs, sub, two, "--workers", "2") == 0
    assert (one / "results.json").read_bytes() == (two / "results.json").read_bytes()
    victim = sorted((two / "records").glob("*.json"))[0]
    victim.unlink()  # as if the scoring run was killed before that episode finished
    capsys.readouterr()
    assert _score(runs, sub, two, "--workers", "2") == 0
    assert "resuming: 3 of 4 episodes" in capsys.readouterr().err
    fresh, resumed = (json.loads((d / "results.json").read_text()) for d in (one, two))
    assert resumed["verification"].pop("resumed_episodes") == 3 and resumed == fresh
    assert "| replayed, 3 episodes resumed |" in (two / "table.md").read_text()
    # a record edited in a replay folder (its first surprisal +1) of a claims-free submission (the
    # board's copy, which nothing checks the records against) is resumed, said so, and verifies no row
    from ex2_gym.evaluation.submission import without_claims, write_submission

    bare, three = tmp_path / "bare.ex2sub", tmp_path / "three"
    write_submission(without_claims(read_submission(sub)[0]), bare)
    assert _score(runs, bare, three) == 0
    victim = sorted((three / "records").glob("*.json"))[0]
    edited = json.loads(victim.read_text())
    edited["surprisal"][0] += 1.0
    victim.write_text(json.dumps(edited))
    capsys.readouterr()
    assert _score(runs, bare, three, "--against", str(one / "results.json")) == 1
    err = capsys.readouterr().err
    assert "not verified" in err and "4 episode(s) were resumed from records already in the replay folder" in err
    assert _score(runs, bare, tmp_path / "new", "--against", str(one / "results.json")) == 0
    # another submission into the same folder is refused
    other = _tampered(runs, tmp_path, lambda d: d["agent"].update(name="other"))
    with pytest.raises(SystemExit):
        _score(runs, other, two)


def test_a_replay_of_some_episodes_re_verifies_the_row_they_came_from(runs, tmp_path, capsys):
    """``--episodes N`` and ``--episode ID`` replay part of a whole submission, which still is
    the row's (its content checksum), so ``--against`` checks those episodes' scores; a bad
    count or an unknown id is one line naming it."""
    sub = runs["nav"].with_suffix(".ex2sub")
    assert _score(runs, sub, tmp_path / "whole") == 0
    row = tmp_path / "whole" / "results.json"
    ids = [p["episode"] for p in json.loads(row.read_text())["per_episode"]]
    capsys.readouterr()
    assert _score(runs, sub, tmp_path / "two", "--episodes", "2", "--against", str(row)) == 0
    assert "its replay of 2 episodes gives the row's scores of those episodes" in capsys.readouterr().out
    assert _score(runs, sub, tmp_path / "one", "--episode", ids[-1], "--against", str(row)) == 0
    assert [p["episode"] for p in json.loads((tmp_path / "one" / "results.json").read_text())["per_episode"]] == \
        [ids[-1]]
    for extra, said in ((["--episodes", "0"], "--episodes 0: expected a positive number"),
                        (["--episode", "val/99#9"], f"--episode 'val/99#9': {sub} holds no such episode (it holds 4"),
                        (["--device", "tpu"], "--device 'tpu': expected")):
        with pytest.raises(SystemExit):
            _score(runs, sub, tmp_path / "bad", *extra)
        assert said in capsys.readouterr().err


def _first(doc):
    return doc["episodes"][0]


def _set_claim(field, value_of):
    def edit(doc):
        claimed = _first(doc)["claimed"]
        claimed[field] = value_of(claimed[field])
    return edit


def _teleport(doc):
    poses = _first(doc)["claimed"]["poses"]
    poses[30] = [poses[30][0] + 3.0, poses[30][1], poses[30][2]]


TAMPERED = [
    ("actions too short", lambda d: _first(d).update(actions=_first(d)["actions"][:-1]),
     "field 'actions' must be 60 characters"),
    ("actions with other characters", lambda d: _first(d).update(actions="3" + _first(d)["actions"][1:]),
     "with ['3']"),
    ("duplicate episode", lambda d: d["episodes"].append(copy.deepcopy(_first(d))), "appears twice"),
    ("missing episode", lambda d: d["episodes"].pop(), "misses 1 episodes of set 'subset'"),
    ("unknown episode", lambda d: _first(d).update(id="val/00#99"), "'val/00#99' is not in set 'subset'"),
    ("path in an episode id", lambda d: _first(d).update(id="../../../tmp/x"), "is not in set 'subset'"),
    ("set checksum", lambda d: d["episode_set"].update(checksum="0" * 64), "does not match the shipped set"),
    ("newer format", lambda d: d.update(version=2), "version 2 is newer than this ex2-gym reads"),
    ("agent name with a path", lambda d: d["agent"].update(name="../x"), "field 'agent.name' is '../x'"),
    ("no package", lambda d: d.update(package=None), "field 'package' is null; expected an object"),
    # a claim given as null is damage, not "no claim" (that is a missing field)
    ("null claims", lambda d: _first(d).update(claimed=None),
     "field 'episodes[0].claimed' is null: an object of claims, not null"),
]


@pytest.mark.parametrize(("case", "edit", "message"), TAMPERED, ids=[t[0] for t in TAMPERED])
def test_a_tampered_submission_is_refused_before_any_replay(runs, tmp_path, capsys, case, edit, message):
    path = _tampered(runs, tmp_path, edit)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        _score(runs, path, tmp_path / "out")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written


FORGED = [
    ("surprisal", _set_claim("surprisal", lambda s: [s[0] + 0.5, *s[1:]]), "step 1, field 'surprisal'"),
    ("area", _set_claim("area_seen", lambda a: [*a[:-1], a[-1] + 10.0]), "step 60, field 'area_seen'"),
    ("objects", _set_claim("objects_seen", lambda n: n + 3), "field 'objects_seen'"),
    ("collisions", _set_claim("collisions", lambda n: n + 1), "field 'collisions'"),
    ("teleport", _teleport, "step 31, field 'poses'"),
]


@pytest.mark.parametrize(("case", "edit", "message"), FORGED, ids=[t[0] for t in FORGED])
def test_forged_claims_are_rejected_or_rescored_and_flagged(runs, tmp_path, capsys, case, edit, message):
    path = _tampered(runs, tmp_path, edit)
    capsys.readouterr()
    with pytest.raises(SystemExit):
        _score(runs, path, tmp_path / "out")
    err = capsys.readouterr().err
    assert "rejected" in err and message in err and "episode 'val/00#00'" in err
    assert _score(runs, path, tmp_path / "rescored", "--rescore") == 0
    results = json.loads((tmp_path / "rescored" / "results.json").read_text())
    honest = json.loads((runs["nav"] / "results.json").read_text())
    assert results["verification"]["rescored"] and results["summary"] == honest["summary"]
    assert "| replayed, re-scored |" in (tmp_path / "rescored" / "table.md").read_text()


CAPTIONS = [
    ("caption after the episode", lambda d: _first(d)["captions"].append({"step": 75, "text": "x"}), "step 75"),
    ("captions out of order", lambda d: _first(d)["captions"].reverse(), "is out of place"),
    ("caption that is not text", lambda d: _first(d)["captions"][0].update(text=5), "captions must be strings"),
    ("provenance that is not an object", lambda d: d["captioner"].update(provenance="trained well"),
     "field 'captioner.provenance' is 'trained well': expected an object of at most 4,096 characters"),
    ("provenance too long", lambda d: d["captioner"].update(provenance={"notes": "x" * 5000}),
     "field 'captioner.provenance': expected an object of at most 4,096"),
]


@pytest.mark.parametrize(("case", "edit", "message"), CAPTIONS, ids=[t[0] for t in CAPTIONS])
def test_bad_captions_are_refused(runs, tmp_path, capsys, case, edit, message):
    path = _tampered(runs, tmp_path, edit, which="cap")
    capsys.readouterr()
    with pytest.raises(SystemExit):
        _score(runs, path, tmp_path / "out")
    assert message in capsys.readouterr().err


def test_unreadable_files_are_clear_errors(runs, tmp_path, capsys):
    good = runs["nav"].with_suffix(".ex2sub").read_bytes()
    for name, data in (("truncated", good[: len(good) // 2]), ("text", b"hello"),
                       ("json", gzip.compress(b"[1, 2]"))):
        path = tmp_path / f"{name}.ex2sub"
        path.write_bytes(data)
        capsys.readouterr()
        with pytest.raises(SystemExit):
            _score(runs, path, tmp_path / "out")
        err = capsys.readouterr().err
        assert str(path) in err and "Traceback" not in err


def test_submit_refuses_a_partial_run_unless_asked(runs, tmp_path, capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(runs["nav"], run)
    victim = sorted((run / "records").glob("*.json"))[-1]
    victim.unlink()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        bench(["submit", str(run), "-o", str(tmp_path / "p.ex2sub"), "--split", str(runs["split"])])
    assert "misses 1 of the 4 episodes" in capsys.readouterr().err and not (tmp_path / "p.ex2sub").exists()
    assert bench(["submit", str(run), "-o", str(tmp_path / "p.ex2sub"), "--split", str(runs["split"]),
                  "--partial"]) == 0
    doc, _ = read_submission(tmp_path / "p.ex2sub")
    assert doc["partial"] is True and len(doc["episodes"]) == 3
    assert _score(runs, tmp_path / "p.ex2sub", tmp_path / "out") == 0
    assert "(subset, partial) | replayed |" in (tmp_path / "out" / "table.md").read_text()


def test_shipped_sets_are_package_data():
    from importlib import resources

    from ex2_gym.evaluation.episodes import SHIPPED_SETS, load_episode_set

    for name in SHIPPED_SETS:
        text = resources.files("ex2_gym.evaluation").joinpath("sets", f"{name}.json").read_text()
        doc, episodes = load_episode_set(name)
        assert json.loads(text)["checksum"] == doc["checksum"] and doc["version"] == 2
    test, small = load_episode_set("test")[1], load_episode_set("test-216")[1]
    assert len(small) == 216 and set(small) <= set(test)


def test_a_row_is_re_verified_against_its_results_with_or_without_claims(runs, tmp_path, capsys):
    from ex2_gym.evaluation.submission import content_sha256, without_claims, write_submission

    first = tmp_path / "first"
    assert _score(runs, runs["nav"].with_suffix(".ex2sub"), first) == 0
    row = first / "results.json"
    doc, _ = read_submission(runs["nav"].with_suffix(".ex2sub"))
    bare = tmp_path / "bare.ex2sub"  # the board's copy: actions only, the same content checksum
    write_submission(without_claims(doc), bare)
    assert content_sha256(read_submission(bare)[0]) == json.loads(row.read_text())["verification"]["content_sha256"]
    capsys.readouterr()
    assert _score(runs, bare, tmp_path / "again", "--against", str(row)) == 0
    assert "verified:" in capsys.readouterr().out
    other = copy.deepcopy(doc)  # one action changed: another submission, refused whatever it scores
    other["episodes"][0]["actions"] = "1" + other["episodes"][0]["actions"][1:]
    for e in other["episodes"]:
        e.pop("claimed")
    write_submission(other, tmp_path / "other.ex2sub")
    assert _score(runs, tmp_path / "other.ex2sub", tmp_path / "other", "--against", str(row)) == 1
    assert "content checksum" in capsys.readouterr().err


def test_every_board_row_has_its_submission():
    """``benchmark/submissions/<row>.ex2sub`` is each board row's evidence: every row has one,
    and its content checksum is the one the row's results record (the next test replays it)."""
    from pathlib import Path

    from ex2_gym.evaluation.submission import content_sha256

    root = Path(__file__).resolve().parents[1]
    rows = sorted((root / "benchmark" / "results").glob("*.json"))
    for f in rows:
        v = json.loads(f.read_text()).get("verification") or {}
        sub = root / "benchmark" / "submissions" / f"{f.stem}.ex2sub"
        assert v.get("content_sha256"), f"{f.name} records no content checksum: replay its submission and publish it"
        assert sub.is_file(), f"{f.name} has no submission {sub.name}"
        doc, _ = read_submission(sub)
        assert content_sha256(doc) == v["content_sha256"], f.name
        assert all(set(e) <= {"id", "actions", "captions"} for e in doc["episodes"]), f"{sub}: claims left in"
    assert {"random-test-216", "bump-test-216", "frontier-test-216", "coverage-test-216"} <= {f.stem for f in rows}
    subs = {f.stem for f in (root / "benchmark" / "submissions").glob("*.ex2sub")}
    assert subs == {f.stem for f in rows}, "a submission without its board row"
    assert "Rows without their submission" not in (root / "leaderboard.md").read_text()


def _board_rows() -> list[str]:
    from pathlib import Path

    return sorted(f.stem for f in (Path(__file__).resolve().parents[1] / "benchmark" / "results").glob("*.json"))


@pytest.mark.parametrize("row_name", _board_rows())
def test_one_episode_of_every_board_row_replays_to_its_scores(row_name, tmp_path, capsys):
    """Every board row is re-verified here as a user does it, on one of its episodes (a different
    one per row): ``ex2-bench score SUB --episode ID --against RESULTS``. A row forged as a
    whole, or an episode's navigation or speech scores edited, fails (issue 43)."""
    import zlib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sub = root / "benchmark" / "submissions" / f"{row_name}.ex2sub"
    doc, _ = read_submission(sub)
    episode = doc["episodes"][zlib.crc32(row_name.encode()) % len(doc["episodes"])]["id"]
    row = root / "benchmark" / "results" / f"{row_name}.json"
    capsys.readouterr()
    assert bench(["score", str(sub), "--episode", episode, "--batch", "1", "--out", str(tmp_path / "replay"),
                  "--against", str(row)]) == 0, capsys.readouterr().err
    assert "its replay of 1 episode gives the row's scores of those episodes" in capsys.readouterr().out
    replayed = json.loads((tmp_path / "replay" / "results.json").read_text())
    assert [p["episode"] for p in replayed["per_episode"]] == [episode]


def _publish_and_checkout(root, tmp_path):  # type: ignore[no-untyped-def]
    """``benchmark/publish.py`` as a module, and an empty board checkout to publish into."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("publish", root / "benchmark" / "publish.py")
    publish = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(publish)
    checkout = tmp_path / "checkout"
    (checkout / "benchmark" / "results").mkdir(parents=True)
    (checkout / "leaderboard.md").write_text("old board\n")
    return publish, checkout


def test_publishing_replays_the_submission_itself_and_trusts_no_folder(oracle_mini_run, tmp_path, capsys):
    """``benchmark/publish.py SUB`` replays the submission afresh and publishes that replay into
    its checkout: it takes no replay folder (one written by hand, with the file's SHA-256, once
    put 999 m² on the board marked replayed), keeps its replay only in a new or empty ``--out``,
    and a submission whose claims the replay contradicts is refused with the board unchanged
    (issue 43). The installed commands have no ``--leaderboard``. ``--withdraw ROW --why`` takes
    a row off the board, which then says so and why."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    publish, checkout = _publish_and_checkout(root, tmp_path)
    run, _ = oracle_mini_run
    sub = tmp_path / "bump+oracle-mini.ex2sub"
    assert bench(["submit", str(run), "-o", str(sub)]) == 0
    name = json.loads((run / "results.json").read_text())["name"]
    stem = f"{name}-mini"

    forged = tmp_path / "forged"  # a hand-written "replay" of this very file: no longer an argument at all
    forged.mkdir()
    row = json.loads((run / "results.json").read_text())
    row["verification"] = {"method": "replay", "submission_sha256": hashlib.sha256(sub.read_bytes()).hexdigest()}
    (forged / "results.json").write_text(json.dumps(row))
    assert publish.main([str(sub), str(forged), "--checkout", str(checkout)]) == 2
    assert "takes no replay folder" in capsys.readouterr().err
    assert publish.main([str(sub), "--out", str(forged), "--checkout", str(checkout)]) == 2
    assert "is not a new or empty folder" in capsys.readouterr().err
    doc, _ = read_submission(sub)
    lying = copy.deepcopy(doc)
    lying["episodes"][0]["claimed"]["area_seen"][-1] += 10.0  # its final area, 10 m² more
    (tmp_path / "lying.ex2sub").write_text(json.dumps(lying))
    assert publish.main([str(tmp_path / "lying.ex2sub"), "--batch", "4", "--checkout", str(checkout)]) == 2
    assert "replay disagrees with what the submission claims" in capsys.readouterr().err
    assert (checkout / "leaderboard.md").read_text() == "old board\n"
    assert not list((checkout / "benchmark" / "results").iterdir())

    kept = tmp_path / "kept"
    args = [str(sub), "--batch", "4", "--checkout", str(checkout)]
    assert publish.main([*args, "--out", str(kept)]) == 0
    published = json.loads((checkout / "benchmark" / "results" / f"{stem}.json").read_text())
    assert published == json.loads((kept / "results.json").read_text())
    assert published["verification"]["submission_sha256"] == hashlib.sha256(sub.read_bytes()).hexdigest()
    assert "resumed_episodes" not in published["verification"]
    assert f"| {name} |" in (checkout / "leaderboard.md").read_text()
    assert (checkout / "benchmark" / "submissions" / f"{stem}.ex2sub").is_file()
    assert (checkout / "docs" / "board" / "reports" / f"{stem}.html").is_file()
    assert f'data-name="{name}"' in (checkout / "docs" / "board" / "index.html").read_text()
    with pytest.raises(SystemExit):
        bench(["score", str(sub), "--leaderboard"])
    assert "python benchmark/publish.py SUB" in capsys.readouterr().err

    # a row withdrawn leaves the board with its reason, and comes back when it is published again
    assert publish.main(["--withdraw", "no-such-row", "--why", "x", "--checkout", str(checkout)]) == 2
    err = capsys.readouterr().err
    assert "'no-such-row': no such row" in err and stem in err
    assert publish.main(["--withdraw", stem, "--checkout", str(checkout)]) == 2
    assert "give the reason with --why" in capsys.readouterr().err
    assert publish.main(["--withdraw", stem, "--why", "its submission was lost", "--checkout", str(checkout)]) == 0
    board = (checkout / "leaderboard.md").read_text()
    assert f"| {name} |" not in board and f"- `{stem}` (" in board and "its submission was lost" in board
    assert not (checkout / "benchmark" / "results" / f"{stem}.json").exists()
    assert not (checkout / "benchmark" / "submissions" / f"{stem}.ex2sub").exists()
    page = (checkout / "docs" / "board" / "index.html").read_text()
    assert f'data-name="{name}"' not in page and f"<code>{stem}</code>" in page
    assert "its submission was lost" in page
    record = checkout / "benchmark" / "withdrawn.json"
    kept_record = record.read_text()
    record.write_text(f'[{{"row": "{stem}", "date": "2026-12-22"}}]')  # a damaged record: refused before the replay
    assert publish.main(args) == 2
    assert "withdrawn.json[0]: field 'why'" in capsys.readouterr().err
    assert not (checkout / "benchmark" / "results" / f"{stem}.json").exists()
    record.write_text(kept_record)
    assert publish.main(args) == 0
    board = (checkout / "leaderboard.md").read_text()
    assert f"| {name} |" in board and "Withdrawn rows" not in board


def test_withdraw_takes_a_board_row_by_name_and_nothing_outside_the_board(tmp_path, capsys):
    """``--withdraw`` names a row, never a path: names that lead out of ``benchmark/results/``
    (to the withdrawn record, a checkpoint's manifest, an absolute path) are refused, and
    every file is left as it was (issue 44)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    publish, checkout = _publish_and_checkout(root, tmp_path)
    row = (root / "benchmark" / "results" / "random-test-216.json").read_text()
    (checkout / "benchmark" / "results" / "random-test-216.json").write_text(row)
    outside = {checkout / "benchmark" / "withdrawn.json": "[]\n",
               checkout / "baselines" / "checkpoints" / "ex2.json": "{}\n",
               tmp_path / "elsewhere.json": "{}\n"}
    for path, text in outside.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (checkout / "benchmark" / "results" / "linked.json").symlink_to(tmp_path / "elsewhere.json")
    for name in ("../withdrawn", "../../baselines/checkpoints/ex2", str(tmp_path / "elsewhere"), "linked",
                 "random-test-216/../random-test-216", ""):
        assert publish.main(["--withdraw", name, "--why", "x", "--checkout", str(checkout)]) == 2, name
        err = capsys.readouterr().err
        assert "no such row" in err and "never a path" in err and "random-test-216" in err
    for path, text in outside.items():
        assert path.read_text() == text, path
    assert (checkout / "benchmark" / "results" / "random-test-216.json").read_text() == row
    assert (checkout / "leaderboard.md").read_text() == "old board\n"


def test_leaderboard_markdown_keeps_declared_text_as_text(tmp_path):
    """Text a submission declares (a captioner's provenance) and a withdrawal's reason reach
    ``leaderboard.md``, which the docs site renders as Markdown: they come out as text, never as
    HTML (issue 44)."""
    import shutil
    from pathlib import Path

    import markdown

    from ex2_gym.evaluation.board import write_leaderboard

    root = Path(__file__).resolve().parents[1]
    hostile = '<img src=x onerror="alert(1)"> `<script>alert(2)</script>` | cell'
    results_dir = tmp_path / "benchmark" / "results"
    results_dir.mkdir(parents=True)
    name = "ex2+transformer-L2-test-216.json"
    doc = json.loads((root / "benchmark" / "results" / name).read_text())
    doc["speech"]["captioner"]["provenance"] = {"layers": 2, "note": hostile, "commands": [f"x train {hostile}"]}
    (results_dir / name).write_text(json.dumps(doc))
    shutil.copy(root / "benchmark" / "results" / "random-test-216.json", results_dir)
    gone = [{"row": "old", "date": "2026-12-22", "why": hostile}]
    (results_dir.parent / "withdrawn.json").write_text(json.dumps(gone))
    board = write_leaderboard(results_dir, tmp_path / "leaderboard.md").read_text()
    html = markdown.markdown(board, extensions=["tables"])
    assert "<img" not in html and "<script" not in html
    assert "&lt;img src=x onerror" in html  # shown, as text


def _numbers(doc, path=""):  # type: ignore[no-untyped-def]
    """Every numeric leaf of a JSON document, as (path, container, key)."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        where = f"{path}.{key}" if isinstance(doc, dict) and path else (str(key) if isinstance(doc, dict)
                                                                         else f"{path}[{key}]")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            yield where, doc, key
        else:
            yield from _numbers(value, where)


def test_score_against_checks_every_field_of_a_whole_replay(runs, tmp_path, capsys):
    """A whole replay is compared with every field of the row's results (issue 43): a forged
    Table II cell or summary fails naming the field, and so does a change to any single number
    of the file (Table III, Spearman, per-episode scores, counts) beyond the replay tolerance."""
    from ex2_gym.evaluation.scoring import MAY_DIFFER, document_difference

    sub = runs["cap"].with_suffix(".ex2sub")
    assert _score(runs, sub, tmp_path / "first") == 0
    row = json.loads((tmp_path / "first" / "results.json").read_text())
    assert "house_f1" in row["speech"]["columns"]["object>1"]
    capsys.readouterr()
    assert _score(runs, sub, tmp_path / "again", "--against", str(tmp_path / "first" / "results.json")) == 0
    assert "gives every field of the row's results" in capsys.readouterr().out
    forged = copy.deepcopy(row)
    forged["speech"]["columns"]["object>1"]["cov>1%"]["mean"] = 0.123
    (tmp_path / "forged.json").write_text(json.dumps(forged))
    assert _score(runs, sub, tmp_path / "cov", "--against", str(tmp_path / "forged.json")) == 1
    assert "speech.columns.object>1.cov>1%.mean" in capsys.readouterr().err
    forged = copy.deepcopy(row)
    forged["summary"]["area"]["mean"] = 999.0
    (tmp_path / "forged.json").write_text(json.dumps(forged))
    assert _score(runs, sub, tmp_path / "area", "--against", str(tmp_path / "forged.json")) == 1
    assert "summary.area.mean" in capsys.readouterr().err
    leaves = list(_numbers(row))
    assert len(leaves) > 300
    for where, _, _ in leaves:
        edited = copy.deepcopy(row)
        holder = next(h for w, h, _ in _numbers(edited) if w == where)
        key = next(k for w, _, k in _numbers(edited) if w == where)
        holder[key] = holder[key] * 1.01 + 0.02
        if where in MAY_DIFFER:
            continue
        problem = document_difference(row, edited)
        assert problem is not None and where in problem, where
    older = copy.deepcopy(row)
    del older["speech"]["columns"]["object>1"]["house_f1"]
    assert "only the replay has it" in document_difference(row, older)

    # a replay of one episode checks that episode's speech scores too (the board test replays one
    # episode of each row): one edited Table III value of it fails, naming the episode and cell
    from ex2_gym.evaluation.scoring import row_disagreement
    from ex2_gym.evaluation.submission import write_submission

    doc, _ = read_submission(sub)
    one = doc["episodes"][1]
    write_submission(doc | {"episodes": [one], "partial": True}, tmp_path / "one.ex2sub")
    assert _score(runs, tmp_path / "one.ex2sub", tmp_path / "one") == 0
    replayed = json.loads((tmp_path / "one" / "results.json").read_text())
    assert row_disagreement(row, doc, replayed) is None
    k = row["speech"]["per_episode"]["episodes"].index(one["id"])
    forged = copy.deepcopy(row)
    values = forged["speech"]["per_episode"]["columns"]["depth>0.5"]["loquacity"]
    values[k] += 1.0
    problem = row_disagreement(forged, doc, replayed)
    assert problem is not None and one["id"] in problem and "depth>0.5 loquacity" in problem


def test_the_committed_board_is_generated_from_its_results(tmp_path):
    """``leaderboard.md`` and ``docs/board/index.html`` are what the board code writes from
    ``benchmark/results/`` (issue 43): a hand-edited cell of either fails here. And each results
    file's summary is the aggregate of its own per-episode scores."""
    import shutil
    from pathlib import Path

    from ex2_gym.evaluation.board import write_board_page, write_leaderboard
    from ex2_gym.evaluation.report import MEASURES
    from ex2_gym.metrics.stats import mean_ci95

    root = Path(__file__).resolve().parents[1]
    checkout = tmp_path / "checkout"
    shutil.copytree(root / "benchmark" / "results", checkout / "benchmark" / "results")
    shutil.copy(root / "benchmark" / "withdrawn.json", checkout / "benchmark" / "withdrawn.json")
    shutil.copytree(root / "benchmark" / "submissions", checkout / "benchmark" / "submissions")
    shutil.copytree(root / "docs" / "board" / "reports", checkout / "docs" / "board" / "reports")
    board = write_leaderboard(checkout / "benchmark" / "results", checkout / "leaderboard.md").read_text()
    assert board == (root / "leaderboard.md").read_text(), "leaderboard.md differs from its results: regenerate it"
    page = write_board_page(checkout / "benchmark" / "results", checkout / "docs" / "board" / "index.html",
                            checkout / "benchmark" / "submissions")
    assert page.read_text() == (root / "docs" / "board" / "index.html").read_text(), \
        "docs/board/index.html differs from its results: regenerate it"
    for f in sorted((root / "benchmark" / "results").glob("*.json")):
        doc = json.loads(f.read_text())
        for key, cell in doc["summary"].items():
            if key in MEASURES:
                again = mean_ci95(p.get(key) for p in doc["per_episode"])
                assert (again.mean, again.ci95, again.n) == pytest.approx(
                    (cell["mean"], cell["ci95"], cell["n"]), rel=1e-12), (f.name, key)
        speech = doc.get("speech")
        if speech is None:
            continue
        assert "per_episode" in speech, f"{f.name}: no per-episode speech scores; replay its submission and publish it"
        assert speech["per_episode"]["episodes"] == [p["episode"] for p in doc["per_episode"]], f.name
        assert speech["per_episode"]["columns"].keys() == speech["columns"].keys(), f.name
        for col, cells in speech["columns"].items():  # every Table II and III cell
            values = speech["per_episode"]["columns"][col]
            assert values.keys() == cells.keys(), (f.name, col)
            for key, cell in cells.items():
                defined = [v for v in values[key] if v is not None]
                assert len(defined) == cell["n"], (f.name, col, key)
                if defined:  # the mean by hand; the interval by the one definition (tested on its own)
                    assert sum(defined) / len(defined) == pytest.approx(cell["mean"], rel=1e-5, abs=1e-6), \
                        (f.name, col, key)
                    again = mean_ci95(values[key])
                    assert again.ci95 == pytest.approx(cell["ci95"], rel=1e-4, abs=1e-6), (f.name, col, key)


def test_document_difference_on_hand_built_documents():
    """Whole-file comparison by hand: a field only the row has, a dict against a number, list
    lengths, integers exactly, area to its cell tolerance, the one field that may differ."""
    from ex2_gym.evaluation.scoring import document_difference

    row = {"summary": {"area": {"mean": 10.0, "n": 2}}, "per_episode": [{"episode": "e", "area": 5.0}],
           "verification": {"submission_sha256": "aa"}}
    assert document_difference(row, copy.deepcopy(row)) is None
    assert document_difference(row | {"verification": {"submission_sha256": "bb"}}, row) is None
    extra = copy.deepcopy(row) | {"speech": {}}
    assert document_difference(row, extra) == ("field speech: only the row has it (the row was scored by another "
                                               "ex2-gym results version: replay its submission and publish it again)")
    assert document_difference(extra, row).startswith("field speech: only the replay has it")
    assert document_difference({"summary": {"b": 1}}, {"summary": 5}) == \
        "field summary: {'b': 1} from the replay, 5 on the row"
    assert document_difference({"s": [1]}, {"s": 1}) == "field s: [1] from the replay, 1 on the row"
    assert document_difference({"s": [1, 2]}, {"s": [1]}) == "field s: 2 entries from the replay, 1 on the row"
    assert document_difference({"s": [1, 2]}, {"s": [1, 3]}) == "field s[1]: 2 from the replay, 3 on the row"
    assert document_difference({"n": 2}, {"n": 2.0}) is None and document_difference({"n": 2}, {"n": 3}) is not None
    assert document_difference({"x": {"area": 5.0}}, {"x": {"area": 5.012}}) is None  # within one 5 cm cell
    assert document_difference({"a": {"b": {"area": [5.0]}}}, {"a": {"b": {"area": [5.012]}}}) is None  # any depth
    assert document_difference({"x": {"area": 5.0}}, {"x": {"area": 5.02}}) == \
        "field x.area: 5.0 from the replay, 5.02 on the row"
    assert document_difference({"x": {"objects": 0.5}}, {"x": {"objects": 0.5004}}) is None  # relative 1e-3
    assert document_difference({"x": {"objects": 0.5}}, {"x": {"objects": 0.501}}) is not None
    assert document_difference({"flag": True}, {"flag": 1}) is not None  # a boolean is no number
    assert document_difference({"n": 2}, {"n": 2.0005}) is None  # an integer against a float: the float's tolerance
    # Spearman is a rank statistic: within 1e-3 absolute or relative (a replay may swap near-ties)
    assert document_difference({"spearman": {"a": 0.0}}, {"spearman": {"a": 0.0009}}) is None
    assert document_difference({"spearman": {"a": 5.0}}, {"spearman": {"a": 5.004}}) is None
    assert document_difference({"spearman": {"a": 0.5}}, {"spearman": {"a": 0.502}}) is not None


def test_row_disagreement_messages():
    """Why a replay does not re-verify a row: the row has no content checksum, or the
    submission's is not the row's; then, for each replayed episode, that it is not the row's, that
    the row has scores the replay lacks, or the first score or speech cell that differs."""
    from ex2_gym.evaluation.scoring import row_disagreement
    from ex2_gym.evaluation.submission import content_sha256

    doc = {"format": "ex2-submission", "episodes": [{"id": "e", "actions": "0"}]}
    mine = content_sha256(doc)
    empty = {"per_episode": []}
    assert row_disagreement({"per_episode": []}, doc, empty) == (
        "the row records no content checksum of its submission (published before benchmark/submissions/)")
    assert row_disagreement({"verification": {"content_sha256": "f" * 64}, "per_episode": []}, doc, empty) == (
        f"the submission's content checksum {mine[:12]} is not the row's ffffffffffff")
    row = {"verification": {"content_sha256": mine}, "per_episode": []}
    assert row_disagreement(row, doc, row) is None
    # a replay of some of the row's episodes: each replayed episode's scores against the row's
    # (numbers within 1e-3 relative, area also within 0.0125 m²: 10.011 against 10.0 is the same)
    row = {"verification": {"content_sha256": mine},
           "per_episode": [{"episode": "e0", "area": 10.0, "objects": 0.5},
                           {"episode": "e1", "area": 2.0, "objects": 0.25}]}

    def replay(**scores: object) -> dict:
        return {"per_episode": [{"episode": "e0", "area": 10.0, "objects": 0.5} | scores]}

    assert row_disagreement(row, doc, replay(area=10.011, objects=0.5004)) is None
    assert row_disagreement(row, doc, replay(area=10.5)) == "episode e0: area 10.5 from the replay, 10.0 on the row"
    assert row_disagreement(row, doc, replay(objects=0.51)) == (
        "episode e0: objects 0.51 from the replay, 0.5 on the row")
    assert row_disagreement(row, doc, replay(episode="e9")) == "episode e9: not an episode of the row"
    assert row_disagreement(row, doc, replay(novel=1.0)) is None  # a newer column than the row's: only a whole replay
    text = dict(row, per_episode=[{"episode": "e0", "area": "10.0", "objects": 0.5}])  # a number as text differs
    assert row_disagreement(text, doc, replay()) == "episode e0: area 10.0 from the replay, '10.0' on the row"
    older = {"per_episode": [{"episode": "e0", "area": 10.0}]}
    assert row_disagreement(row, doc, older) == "episode e0: the row has objects, which the replay lacks"
    oldest = {"per_episode": [{"episode": "e0"}]}
    assert row_disagreement(row, doc, oldest) == "episode e0: the row has area, objects, which the replay lacks"
    # and each replayed episode's speech scores against the row's
    speech = {"episodes": ["e0", "e1"], "columns": {"depth>0.5": {"loquacity": [0.25, 0.5]}}}
    row["speech"] = {"per_episode": speech}
    one = {"episodes": ["e0"], "columns": {"depth>0.5": {"loquacity": [0.25]}}}
    spoken = replay() | {"speech": {"per_episode": one}}
    assert row_disagreement(row, doc, spoken) is None
    one["columns"]["depth>0.5"]["loquacity"] = [0.3]
    assert row_disagreement(row, doc, spoken) == (
        "episode e0: speech depth>0.5 loquacity 0.3 from the replay, 0.25 on the row")
    one["columns"]["depth>0.5"]["loquacity"] = [0.25]
    spoken["speech"]["per_episode"]["episodes"] = ["e9"]
    assert row_disagreement(row, doc, spoken) == (
        "episode e9: speech depth>0.5 loquacity 0.25 from the replay, None on the row")


def test_the_same_submission_is_the_same_bytes(tmp_path):
    """A submission file is compact JSON in gzip with no time and no file name in its header, so
    packing the same content again gives the same file (and the same SHA-256)."""
    from ex2_gym.evaluation.submission import write_submission

    doc = {"format": "ex2-submission", "episodes": [{"id": "e", "actions": "01"}]}
    write_submission(doc, tmp_path / "a.ex2sub")
    data = (tmp_path / "a.ex2sub").read_bytes()
    # magic, deflate, no flags (so no name), modification time 0, "maximum compression", then the OS byte
    assert data[:9] == b"\x1f\x8b\x08\x00\x00\x00\x00\x00\x02"
    assert gzip.decompress(data) == b'{"format":"ex2-submission","episodes":[{"id":"e","actions":"01"}]}'
    assert list(tmp_path.iterdir()) == [tmp_path / "a.ex2sub"]  # no temporary file left


def test_pack_by_hand():
    """``pack`` on hand-built records: the episodes in the set's order with their actions (and
    captions, and claims unless left out), the header from the run; a run that misses episodes
    is refused naming five of them and how many more, unless partial; records of two runs are
    refused naming the field."""
    from types import SimpleNamespace

    from ex2_gym.evaluation.submission import SubmissionError, pack

    def record(episode: str, **extra: object) -> dict:
        return {"episode": episode, "actions": "012", "agent": {"spec": "my_agent", "options": {"k": 1}},
                "steps": 3, "speaker_period": 20, "captioner": None, "collisions": 1, "objects_seen": 2,
                "poses": [[0.0, 0.0, 0.0]], "area_seen": [1.5], "surprisal": [0.25]} | extra

    ids = [f"test/00#{k:02d}" for k in range(8)]
    set_doc, episodes = {"name": "s8", "checksum": "c"}, [SimpleNamespace(id=i) for i in ids]
    records = [record(i) for i in reversed(ids)]
    doc = pack(records, set_doc, episodes, "mine", "what it is", "standard")
    assert [e["id"] for e in doc["episodes"]] == ids and doc["partial"] is False
    assert doc["episodes"][0] == {"id": ids[0], "actions": "012", "claimed": {
        "collisions": 1, "objects_seen": 2, "poses": [[0.0, 0.0, 0.0]], "area_seen": [1.5], "surprisal": [0.25]}}
    assert {k: doc[k] for k in ("format", "version", "agent", "episode_set", "steps", "speaker_period", "captioner")} \
        == {"format": "ex2-submission", "version": 1, "episode_set": set_doc, "steps": 3, "speaker_period": 20,
            "captioner": None, "agent": {"name": "mine", "description": "what it is", "spec": "my_agent",
                                         "options": {"k": 1}, "track": "standard"}}
    assert "noise" not in doc and doc["package"]["name"] == "ex2-gym"
    bare = pack(records, set_doc, episodes, "mine", "", "standard", claims=False)
    assert bare["episodes"][0] == {"id": ids[0], "actions": "012"}
    with pytest.raises(SubmissionError) as err:
        pack(records[:1], set_doc, episodes, "mine", "", "standard")
    assert str(err.value) == (
        "the run misses 7 of the 8 episodes of set 's8' (test/00#00, test/00#01, test/00#02, test/00#03, "
        "test/00#04 and 2 more); finish the run (rerun the same ex2-bench command) or pass --partial to submit it "
        "marked as partial")
    with pytest.raises(SubmissionError, match=r"misses 1 of the 8 episodes of set 's8' \(test/00#03\); finish"):
        pack([r for r in records if r["episode"] != ids[3]], set_doc, episodes, "mine", "", "standard")
    some = pack([r for r in records if r["episode"] != ids[3]], set_doc, episodes, "mine", "", "standard", partial=True)
    assert [e["id"] for e in some["episodes"]] == ids[:3] + ids[4:] and some["partial"] is True
    spoken = [record(i, captioner={"spec": "c"}, decisions=[{"step": 20, "text": "a bed", "objects": 1}])
              for i in ids]
    said = pack(spoken, set_doc, episodes, "mine", "", "standard")
    assert said["episodes"][0]["captions"] == [{"step": 20, "text": "a bed"}] and said["captioner"] == {"spec": "c"}
    assert pack([record(i, noise="locobot") for i in ids], set_doc, episodes, "m", "", "noisy")["noise"] == "locobot"
    with pytest.raises(SubmissionError) as err:
        pack(records[:-1] + [record(ids[0], steps=4)], set_doc, episodes, "mine", "", "standard")
    assert str(err.value) == (f"episode {ids[0]!r}: its steps 4 is not that of episode {ids[-1]!r} (3); a submission "
                              "packs the records of one run")
    for field, value in (("agent", {"spec": "other", "options": {}}), ("speaker_period", 10),
                         ("captioner", {"spec": "c"}), ("noise", "locobot")):
        with pytest.raises(SubmissionError, match=rf"^episode '{ids[0]}': its {field} {value!r} is not that of"):
            pack(records[:-1] + [record(ids[0], **{field: value})], set_doc, episodes, "mine", "", "standard")
    # records written before the speaker period was recorded had the paper's 20 steps
    old = [{k: v for k, v in r.items() if k != "speaker_period"} for r in records]
    assert pack(old, set_doc, episodes, "mine", "", "standard")["speaker_period"] == 20
    # and a run with another period carries its own
    every15 = [record(i, speaker_period=15) for i in ids]
    assert pack(every15, set_doc, episodes, "mine", "", "standard")["speaker_period"] == 15
    # five missing episodes are all named; a sixth is counted
    for n, more in ((5, ""), (6, " and 1 more")):
        with pytest.raises(SubmissionError, match=rf"misses {n} of the 8 .*test/00#04{more}\); finish"):
            pack(records[:8 - n], set_doc, episodes, "mine", "", "standard")


def test_a_submission_names_the_package_version_that_wrote_it(monkeypatch):
    """The installed ex2-gym's version, or ``0+unknown`` from a checkout without an install."""
    import importlib.metadata

    from ex2_gym.evaluation.submission import package_version

    assert package_version() == importlib.metadata.version("ex2-gym")

    def not_installed(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert package_version() == "0+unknown"


def test_caption_steps_texts_and_disagreements_by_hand():
    """A captioned episode's captions come one per speaker decision (steps 20, 40, 60 of 70):
    a step out of place, one missing, one too many and a bad text are each a message naming
    the episode; a disagreement names its step or the episode; the board's copy has no claims."""
    from ex2_gym.evaluation.submission import (
        SubmissionError,
        SubmittedCaption,
        _check_captions,
        describe_disagreement,
        without_claims,
    )

    def caps(*steps: int, text: object = "a bed") -> list:
        return [SubmittedCaption(step=s, text=text) for s in steps]

    _check_captions(caps(20, 40, 60), "ep", 70, 20, "c")  # as asked
    expected = "ep: captions must come one per speaker decision, at steps 20, 40, ... 60, in order; "
    for given, tail in (((20, 50, 60), "step 50 is out of place"), ((20, 40), "got 2 of 3"),
                        ((20, 40, 60, 80), "step 80 is out of place")):
        with pytest.raises(SubmissionError) as err:
            _check_captions(caps(*given), "ep", 70, 20, "c")
        assert str(err.value) == expected + tail
    _check_captions([], "ep", 5, 10, "c")  # an episode shorter than the period is never asked
    with pytest.raises(SubmissionError) as err:
        _check_captions(caps(10), "ep", 5, 10, "c")
    assert str(err.value) == "ep: captions must come one per speaker decision, at steps 10, 20, ... 10, in order; " \
                             "step 10 is out of place"
    with pytest.raises(SubmissionError) as err:
        _check_captions(caps(20, text=7), "test/00#01 caption 0", 20, 20, "my.captioner")
    assert str(err.value).startswith("captioner 'my.captioner' returned a int (7) at test/00#01 caption 0; ")
    d = {"step": 12, "field": "area_seen", "submitted": 1.0, "replay": 2.0}
    assert describe_disagreement("e", d) == "episode 'e', step 12, field 'area_seen': submitted 1.0, replay 2.0"
    assert describe_disagreement("e", d | {"step": None}).startswith("episode 'e', the episode, field 'area_seen'")
    doc = {"format": "ex2-submission", "episodes": [{"id": "e", "actions": "0", "claimed": {"collisions": 0}}]}
    assert without_claims(doc) == {"format": "ex2-submission", "episodes": [{"id": "e", "actions": "0"}]}


def test_score_against_names_a_file_that_is_not_a_row_and_refuses_a_resumed_replay(tmp_path, capsys):
    """``--against`` takes a board row's results file: anything else (not JSON, not an object,
    an object without per-episode scores) is one message naming the file and what to pass. A
    replay that resumed records this command did not write verifies nothing (issue 43)."""
    from ex2_gym.evaluation.arguments import UsageError
    from ex2_gym.evaluation.scoring import _read_row, _verified

    for name, text, why in (("a.json", "not json", "Expecting value: line 1 column 1 (char 0)"),
                            ("b.json", "[1, 2]", "no per_episode scores"),
                            ("c.json", '{"per_episode": {}}', "no per_episode scores"),
                            ("d.json", '{"summary": {}}', "no per_episode scores")):
        (tmp_path / name).write_text(text)
        with pytest.raises(UsageError) as err:
            _read_row(tmp_path / name)
        assert str(err.value) == (f"--against {str(tmp_path / name)!r}: not a board row's results file ({why}); "
                                  "pass one of benchmark/results/*.json")
    row = {"per_episode": [{"episode": "e0"}]}
    (tmp_path / "row.json").write_text(json.dumps(row))
    assert _read_row(tmp_path / "row.json") == row
    results = {"verification": {"resumed_episodes": 3}, "per_episode": [{"episode": "e0"}]}
    assert _verified(row, {}, results, tmp_path / "row.json", "s.ex2sub") is False
    assert capsys.readouterr().err == (
        f"ex2-bench score: not verified against {tmp_path / 'row.json'}: 3 episode(s) were resumed from records "
        "already in the replay folder, which this command did not write; replay into a new --out\n")
    # a replay written afresh: of every episode, it gives every field; of some, their scores
    from ex2_gym.evaluation.scoring import MAY_DIFFER
    from ex2_gym.evaluation.submission import content_sha256

    doc = {"format": "ex2-submission", "episodes": [{"id": "e0", "actions": "0"}]}
    row = {"verification": {"content_sha256": content_sha256(doc)}, "per_episode": [{"episode": "e0", "area": 1.0}]}
    assert _verified(row, doc, json.loads(json.dumps(row)), tmp_path / "row.json", "s.ex2sub") is True
    assert capsys.readouterr().out == (
        f"verified: s.ex2sub is the submission of {tmp_path / 'row.json'} and its replay of 1 episode gives every "
        "field of the row's results (summary, Tables I to III, Spearman, provenance; only "
        f"{', '.join(sorted(MAY_DIFFER))} may differ)\n")
    two = row | {"per_episode": row["per_episode"] + [{"episode": "e1", "area": 2.0}]}
    assert _verified(two, doc, row, tmp_path / "row.json", "s.ex2sub") is True
    assert capsys.readouterr().out == (
        f"verified: s.ex2sub is the submission of {tmp_path / 'row.json'} and its replay of 1 episode gives the "
        "row's scores of those episodes (the summary and Tables II and III need all 2)\n")


def test_submit_reads_the_runs_results_file_or_names_what_is_wrong_with_it(tmp_path, monkeypatch):
    """``ex2-bench submit`` reads the row's name and track from the run's ``results.json``: none
    yet gives the defaults; a damaged one is one message naming the file, the problem and the fix
    (the records are kept, so running the same command again rewrites it)."""
    import errno
    from pathlib import Path

    from ex2_gym.evaluation.scoring import _run_results
    from ex2_gym.evaluation.submission import SubmissionError

    path = tmp_path / "results.json"
    assert (_run_results(path).name, _run_results(path).track) == (None, "standard")
    path.write_text('{"name": "mine", "track": "noisy", "summary": {}}')
    assert (_run_results(path).name, _run_results(path).track) == ("mine", "noisy")
    fix = "; run the same ex2-bench command again to rewrite it (the records are kept)"
    for text, problem in (("not json", "not valid JSON (Expecting value: line 1 column 1 (char 0))"),
                          ("[1]", "holds a JSON array, not a run's results"),
                          ('{"name": 5}', "field 'name' is 5; expected a string"),
                          ('{"track": "fast"}', "field 'track' is 'fast'; expected 'standard', "
                                                "'privileged', 'noisy' or 'privileged-noisy'")):
        path.write_text(text)
        with pytest.raises(SubmissionError) as err:
            _run_results(path)
        assert str(err.value) == f"{path}: {problem}{fix}"

    def unreadable(self: Path) -> bytes:
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", unreadable)
    with pytest.raises(SubmissionError) as err:
        _run_results(path)
    assert str(err.value) == f"{path}: cannot read it (Permission denied)"


def test_submit_names_each_bad_argument_in_process(runs, tmp_path, capsys):
    """``ex2-bench submit``'s refusals, each one line with exit code 2 naming the argument, its
    value and the fix (the command-line sweep runs them as subprocesses, which mutation testing
    cannot see); and what it packs by default (the run's name, an empty description)."""
    from ex2_gym.evaluation.scoring import submit_main

    def refused(*argv: str) -> str:
        with pytest.raises(SystemExit) as exit_:
            submit_main([str(a) for a in argv])
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith("ex2-bench submit: error: ") and err.count("\n") == 1, err
        return err[len("ex2-bench submit: error: "):-1]

    run = runs["nav"]
    (tmp_path / "folder.ex2sub").mkdir()
    assert refused(run, "-o", tmp_path / "folder.ex2sub") == (
        f"-o {str(tmp_path / 'folder.ex2sub')!r} is a folder; name the file to write "
        f"(e.g. -o {tmp_path / 'folder.ex2sub' / 'out.ex2sub'})")
    assert refused(run, "-o", tmp_path / "s.zip") == (
        f"-o {str(tmp_path / 's.zip')!r}: a submission file ends in .ex2sub, e.g. -o my-agent.ex2sub")
    assert refused(tmp_path, "-o", tmp_path / "s.ex2sub") == (
        f"{tmp_path}: not an ex2-bench run folder (no run.json); pass the --out of a run")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "run.json").write_text("{")
    assert refused(tmp_path / "bad", "-o", tmp_path / "s.ex2sub").endswith("; run the benchmark again into a new --out")
    assert refused(run, "-o", tmp_path / "s.ex2sub", "--name", "a b", "--split", runs["split"]) == (
        "--name 'a b': use letters, digits, '.', '_', '-' and '+' only (it names files)")
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    (copy / "results.json").write_text("{")
    assert refused(copy, "-o", tmp_path / "s.ex2sub", "--split", runs["split"]).endswith(
        "; run the same ex2-bench command again to rewrite it (the records are kept)")
    (copy / "results.json").unlink()
    assert refused(copy, "-o", tmp_path / "s.ex2sub", "--split", runs["split"]) == (
        "the run has no results.json yet; pass --name for its row")
    meta = json.loads((copy / "run.json").read_text())
    checksum = meta["episode_set"]["checksum"]
    meta["episode_set"]["checksum"] = "0" * 64  # the run was of another version of the set
    (copy / "run.json").write_text(json.dumps(meta))
    assert refused(copy, "-o", tmp_path / "s.ex2sub", "--split", runs["split"], "--name", "x") == (
        f"{copy} ran set {meta['episode_set']['name']!r} with checksum 000000000000, the set now has "
        f"{checksum[:12]}; run the agent on the set again")
    meta["episode_set"]["checksum"] = checksum
    (copy / "run.json").write_text(json.dumps(meta))
    shutil.rmtree(copy / "records")
    assert refused(copy, "-o", tmp_path / "s.ex2sub", "--split", runs["split"], "--name", "x") == (
        f"{copy}: no episode records; run the benchmark first")
    out = tmp_path / "new" / "folder" / "s.ex2sub"  # its folders are made
    assert submit_main([str(run), "-o", str(out), "--split", str(runs["split"])]) == 0
    doc, _ = read_submission(out)
    results = json.loads((run / "results.json").read_text())
    assert doc["agent"]["name"] == results["name"] and doc["agent"]["description"] == ""
    n = len(doc["episodes"])
    assert capsys.readouterr().out == (
        f"wrote {out}: submission of {results['name']!r}, {n} of {n} episodes of set "
        f"{results['episode_set']['name']!r}; score it with: ex2-bench score {out}\n")
    assert all("claimed" in e for e in doc["episodes"])
    assert submit_main([str(run), "-o", str(out), "--split", str(runs["split"]), "--no-claims"]) == 0
    assert not any("claimed" in e for e in read_submission(out)[0]["episodes"])
    shutil.copytree(run, tmp_path / "some")
    next((tmp_path / "some" / "records").iterdir()).unlink()
    assert submit_main([str(tmp_path / "some"), "-o", str(out), "--split", str(runs["split"]), "--partial"]) == 0
    assert f"wrote {out}: partial submission of {results['name']!r}, {n - 1} of {n} episodes" in capsys.readouterr().out


def test_the_first_disagreement_of_a_claim_by_hand():
    """``first_disagreement`` walks the claimed fields in order (collisions, objects, poses, area,
    surprisal), skips a field the claims leave out, names a count's disagreement for the episode,
    a list of the wrong length or type by its length, and the first sample out of tolerance by its
    step (area is sampled every 50 steps and at the last); ``_close`` takes numbers only, within
    the tolerance inclusive."""
    from ex2_gym.evaluation.submission import _close, first_disagreement

    record = {"steps": 120, "collisions": 2, "objects_seen": 5,
              "poses": [[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.25, 0.25, 1.5]],
              "area_seen": [0.0, 2.0, 3.0], "surprisal": [0.0, 0.25, 0.125]}
    claim = {k: copy.deepcopy(v) for k, v in record.items() if k != "steps"}
    assert first_disagreement(claim, record) is None
    assert first_disagreement(None, record) is None and first_disagreement({}, record) is None

    def differs(**edit: object) -> dict | None:
        return first_disagreement(claim | edit, record)

    assert differs(collisions=3) == {"field": "collisions", "step": None, "submitted": 3, "replay": 2}
    assert differs(objects_seen=4) == {"field": "objects_seen", "step": None, "submitted": 4, "replay": 5}
    assert differs(collisions=3, surprisal=[9.0, 9.0, 9.0])["field"] == "collisions"  # the first field in order
    without_collisions = {k: v for k, v in claim.items() if k != "collisions"}
    assert first_disagreement(without_collisions | {"surprisal": [0.0, 0.25, 9.0]}, record) == \
        {"field": "surprisal", "step": 3, "submitted": 9.0, "replay": 0.125}
    assert differs(poses=record["poses"][:2]) == {"field": "poses", "step": None, "submitted": "list of 2",
                                                  "replay": "list of 3"}
    assert differs(area_seen=5.0) == {"field": "area_seen", "step": None, "submitted": "float of 0",
                                      "replay": "list of 3"}
    assert differs(poses=[[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.25, 0.5, 1.5]]) == \
        {"field": "poses", "step": 3, "submitted": [0.25, 0.5, 1.5], "replay": [0.25, 0.25, 1.5]}
    # area samples: the second is at step 100, the third at the episode's last step (120, not 150)
    assert differs(area_seen=[0.0, 2.5, 3.0])["step"] == 100
    assert differs(area_seen=[0.0, 2.0, 3.5])["step"] == 120
    assert differs(area_seen=[1.0, 2.0, 3.0])["step"] == 50
    assert differs(surprisal=[0.0, 0.5, 0.125])["step"] == 2
    # each field's tolerance is inclusive: poses 2e-3, area 0.0125 m², surprisal 0.05
    assert differs(area_seen=[0.0125, 2.0, 3.0], surprisal=[0.05, 0.25, 0.125],
                   poses=[[0.0, 0.002, 0.0], [0.25, 0.0, 0.0], [0.25, 0.25, 1.5]]) is None
    assert differs(area_seen=[0.0126, 2.0, 3.0]) == {"field": "area_seen", "step": 50, "submitted": 0.0126,
                                                     "replay": 0.0}
    assert differs(surprisal=[0.051, 0.25, 0.125])["field"] == "surprisal"
    assert _close(0.05, 0.0, 0.05) and _close(1, 1.0, 0.0) and _close(-0.05, 0.0, 0.05)
    assert not _close(0.0501, 0.0, 0.05) and not _close(-0.0501, 0.0, 0.05)
    for not_a_number in ("0", None, True, False, float("nan"), float("inf"), [0.0], {"x": 0.0}):
        assert not _close(not_a_number, 0.0, 1.0), not_a_number
    assert _close([1.0, [2.0, 3.0]], [1.0, [2.0, 3.0]], 0.0)
    assert not _close([1.0], [1.0, 2.0], 1.0) and not _close(1.0, [1.0], 1.0) and not _close("ab", ["a", "b"], 1.0)
    assert not _close([1.0, 2.5], [1.0, 2.0], 0.1) and not _close([2.5, 1.0], [2.0, 1.0], 0.1)


def test_the_episodes_a_replay_keeps():
    """``--episodes N`` keeps the first N of the submission's episodes, ``--episode ID`` those
    named (in the submission's order), both together the first N of those named; zero or fewer,
    and an unknown id, are one message each naming the argument and its value."""
    from types import SimpleNamespace

    from ex2_gym.evaluation.arguments import UsageError
    from ex2_gym.evaluation.scoring import _chosen

    eps = [SimpleNamespace(id=f"val/00#{k:02d}") for k in range(5)]
    assert _chosen(eps, None, [], "s.ex2sub") == eps
    assert _chosen(eps, 1, [], "s.ex2sub") == eps[:1]
    assert _chosen(eps, 3, [], "s.ex2sub") == eps[:3]
    assert _chosen(eps, 9, [], "s.ex2sub") == eps
    assert _chosen(eps, None, ["val/00#03", "val/00#01"], "s.ex2sub") == [eps[1], eps[3]]
    assert _chosen(eps, 1, ["val/00#03", "val/00#01"], "s.ex2sub") == [eps[1]]
    for bad in (0, -2):
        with pytest.raises(UsageError) as err:
            _chosen(eps, bad, [], "s.ex2sub")
        assert str(err.value) == f"--episodes {bad}: expected a positive number of episodes to replay"
    with pytest.raises(UsageError) as err:
        _chosen(eps, None, ["val/00#01", "val/09#00", "val/09#01"], "s.ex2sub")
    assert str(err.value) == ("--episode 'val/09#00': s.ex2sub holds no such episode (it holds 5, e.g. val/00#00, "
                              "val/00#01, val/00#02)")


def test_a_replay_folder_holds_the_replay_of_one_submission(tmp_path):
    """A new replay folder gets a ``run.json`` naming the submission; the same submission
    resumes there, and any other one (or a ``run.json`` that is not JSON) is refused naming the
    folder and the fix."""
    from ex2_gym.evaluation.arguments import UsageError
    from ex2_gym.evaluation.scoring import _check_replay_folder

    meta = {"submission_sha256": "ab" * 32, "agent": {"name": "mine", "spec": "my_agent", "options": {}},
            "episode_set": {"name": "val", "checksum": "c"}}
    out = tmp_path / "replay"
    out.mkdir()
    _check_replay_folder(out, meta)
    assert (out / "run.json").read_text() == json.dumps(meta, indent=1) + "\n"
    _check_replay_folder(out, meta)  # the same submission: resumes
    assert (out / "run.json").read_text() == json.dumps(meta, indent=1) + "\n"
    message = f"{out} holds the replay of another submission; pass another --out"
    for other in (meta | {"submission_sha256": "cd" * 32}, meta | {"agent": meta["agent"] | {"name": "yours"}}):
        with pytest.raises(UsageError) as err:
            _check_replay_folder(out, other)
        assert str(err.value) == message
    for damaged in (b"not json", b"\xff\xfe\x00", b"[]"):
        (out / "run.json").write_bytes(damaged)
        with pytest.raises(UsageError) as err:
            _check_replay_folder(out, meta)
        assert str(err.value) == message
        assert (out / "run.json").read_bytes() == damaged  # nothing already written is lost


def test_an_episodes_actions_and_captions_are_checked_by_hand():
    """``check_submission`` on a hand-built set of three 4-step episodes: each refusal is the one
    message naming the file, the episode or the field, its value and the fix."""
    from types import SimpleNamespace

    from ex2_gym.evaluation.submission import SubmissionError, check_submission

    set_doc = {"name": "s3", "checksum": "0123456789abcdef" * 4, "steps": 4}
    ids = ["val/00#00", "val/00#01", "val/01#00"]
    set_episodes = [SimpleNamespace(id=i) for i in ids]
    base = {"format": "ex2-submission", "version": 1, "package": {"name": "ex2-gym", "version": "1"},
            "agent": {"name": "mine", "spec": "my_agent", "options": {}, "track": "standard"},
            "episode_set": {"name": "s3", "checksum": set_doc["checksum"]}, "steps": 4, "speaker_period": 2,
            "episodes": [{"id": i, "actions": "0120"} for i in ids]}
    captioner = {"spec": "my.captioner", "options": {}, "resolution": [64, 64], "privileged": False}
    said = [{"step": 2, "text": "a bed"}, {"step": 4, "text": "a sofa"}]

    def refusal(doc: dict) -> str:
        with pytest.raises(SubmissionError) as err:
            check_submission(doc, "s.ex2sub", set_doc, set_episodes)
        return str(err.value)

    def edited(**episode: object) -> dict:
        doc = copy.deepcopy(base)
        doc["episodes"][1].update(episode)
        return doc

    check_submission(base, "s.ex2sub", set_doc, set_episodes)
    check_submission(base | {"captioner": captioner, "episodes": [e | {"captions": said} for e in base["episodes"]]},
                     "s.ex2sub", set_doc, set_episodes)
    at = "s.ex2sub: episode 'val/00#01'"
    must = f"{at}: field 'actions' must be 4 characters of 0 (forward), 1 (left) and 2 (right); got "
    assert refusal(edited(actions="012")) == must + "3 characters"
    assert refusal(edited(actions="01200")) == must + "5 characters"
    assert refusal(edited(actions="0193")) == must + "4 characters with ['3', '9']"
    assert refusal(edited(actions="abcde")) == must + "5 characters with ['a', 'b', 'c']"
    assert refusal(edited(actions="0X20")) == must + "4 characters with ['X']"
    assert refusal(edited(captions=said)) == f"{at}: has 'captions' but the submission names no 'captioner'"
    spoken = base | {"captioner": captioner, "episodes": [e | {"captions": said} for e in base["episodes"]]}
    spoken["episodes"][1] = {"id": ids[1], "actions": "0120"}
    assert refusal(spoken) == (f"{at}: field 'captions' is missing; a submission with a 'captioner' holds one "
                               "caption per speaker decision")
    spoken["episodes"][1]["captions"] = said[:1]
    assert refusal(spoken) == (f"{at}: captions must come one per speaker decision, at steps 2, 4, ... 4, in "
                               "order; got 1 of 2")
    spoken["episodes"][1]["captions"] = [said[0], {"step": 4, "text": 7}]
    assert refusal(spoken) == (f"captioner 'my.captioner' returned a int (7) at {at}; captions must be strings (an "
                               "empty string says nothing)")
    assert refusal(edited(id="val/07#00")) == "s.ex2sub: episode 'val/07#00' is not in set 's3'"
    twice = copy.deepcopy(base)
    twice["episodes"][2] = copy.deepcopy(twice["episodes"][0])
    assert refusal(twice) == "s.ex2sub: episode 'val/00#00' appears twice"
    assert refusal(base | {"episodes": base["episodes"][:1]}) == (
        "s.ex2sub: misses 2 episodes of set 's3' (val/00#01, val/01#00) but is not marked 'partial'; pack the whole "
        "run, or pack it with --partial")
    eight = [SimpleNamespace(id=f"val/00#{k:02d}") for k in range(8)]
    with pytest.raises(SubmissionError) as err:
        check_submission(base | {"episodes": base["episodes"][:1]}, "s.ex2sub", set_doc, eight)
    assert str(err.value) == ("s.ex2sub: misses 7 episodes of set 's3' (val/00#01, val/00#02, val/00#03, val/00#04, "
                              "val/00#05 and 2 more) but is not marked 'partial'; pack the whole run, or pack it with "
                              "--partial")
    for given, shown in ((3, "val/00#03, val/00#04, val/00#05, val/00#06, val/00#07"),
                         (2, "val/00#02, val/00#03, val/00#04, val/00#05, val/00#06 and 1 more")):
        with pytest.raises(SubmissionError) as err:  # five missing are all named, a sixth is counted
            check_submission(base | {"episodes": [{"id": e.id, "actions": "0120"} for e in eight[:given]]},
                             "s.ex2sub", set_doc, eight)
        assert str(err.value) == (f"s.ex2sub: misses {8 - given} episodes of set 's3' ({shown}) but is not marked "
                                  "'partial'; pack the whole run, or pack it with --partial")
    assert refusal({"format": "ex2-results"}) == (
        "s.ex2sub: holds a format 'ex2-results', not a submission (field 'format' must be 'ex2-submission'); pack a "
        "run with ex2-bench submit")
    assert refusal({k: v for k, v in base.items() if k != "agent"}) == "s.ex2sub: field 'agent' is missing"
    check_submission(base | {"episodes": base["episodes"][:2], "partial": True}, "s.ex2sub", set_doc, set_episodes)
    assert refusal(base | {"partial": True}) == ("s.ex2sub: is marked 'partial' but covers the whole set; pack it "
                                                 "again without --partial")
    assert refusal(base | {"episode_set": {"name": "val", "checksum": set_doc["checksum"]}}) == (
        "s.ex2sub: field 'episode_set.name' is 'val', the set given is 's3'")
    assert refusal(base | {"episode_set": {"name": "s3", "checksum": "fedcba9876543210" * 4}}) == (
        "s.ex2sub: field 'episode_set.checksum' fedcba9876543210... does not match the shipped set 's3' "
        "(0123456789abcdef...): the run used another version of the set; run the agent on the shipped set again")
    assert refusal(base | {"steps": 5}) == "s.ex2sub: field 'steps' is 5, set 's3' has 4"


def test_a_replay_runs_under_the_submissions_and_the_sets_settings():
    """``replay_spec``: the agent's names, each episode's actions and captions, the captioner's
    record block, the speaker period and noise from the submission; the steps and the scene
    loading from the set; the scenes' root and the device as given. Absent noise is "none",
    absent scene options are none."""
    from ex2_gym.evaluation.run import Replay, RunSpec
    from ex2_gym.evaluation.scoring import replay_spec

    captioner = {"spec": "my.captioner", "options": {"beam": 3}, "resolution": [64, 48], "privileged": False}
    doc = {"agent": {"name": "mine", "spec": "my_agent:Agent", "options": {"k": 2}, "track": "noisy"},
           "speaker_period": 15, "noise": "locobot", "captioner": captioner,
           "episodes": [{"id": "hm/0#0", "actions": "0120", "captions": [{"step": 15, "text": "a bed"}]},
                        {"id": "hm/0#1", "actions": "2210", "captions": []}]}
    set_doc = {"name": "hm", "checksum": "ab" * 32, "steps": 4, "scene_format": "obj", "scene_options": {"up": "y"}}
    spec = replay_spec(doc, set_doc, "/data/scenes", "cuda:1")
    assert spec == RunSpec("my_agent:Agent", {"k": 2}, {"name": "hm", "checksum": "ab" * 32}, 4,
                           scene_format="obj", scene_options={"up": "y"}, speaker_period=15,
                           scene_root="/data/scenes", device="cuda:1", noise="locobot",
                           replay=Replay({"hm/0#0": "0120", "hm/0#1": "2210"}, {"hm/0#0": ["a bed"], "hm/0#1": []},
                                         captioner))
    plain = replay_spec({**{k: v for k, v in doc.items() if k != "noise"}, "captioner": None,
                         "episodes": [{"id": "v/0#0", "actions": "00"}]},
                        {"name": "v", "checksum": "c", "steps": 2}, None, "cpu")
    assert (plain.noise, plain.scene_format, plain.scene_options, plain.scene_root, plain.device) == \
        ("none", None, {}, None, "cpu")
    assert plain.replay == Replay({"v/0#0": "00"}, {"v/0#0": []}, None)


def test_a_replay_resumes_only_records_of_its_own_actions_and_captions(runs, tmp_path, capsys, monkeypatch):
    """A replay folder whose ``run.json`` names this submission and whose records hold its own
    actions and captions resumes them all (said so, and nothing replayed); a record with
    another caption is refused naming the episode. Without ``--out`` the replay goes to
    ``bench-runs/score-<agent>-<set>``; an ``--out`` that is not a run folder is refused naming it."""
    import shutil

    sub = runs["cap"].with_suffix(".ex2sub")
    doc, sha = read_submission(sub)

    def folder(name: str) -> object:
        out = tmp_path / name
        shutil.copytree(runs["cap"] / "records", out / "records")
        (out / "run.json").write_text(json.dumps({"submission_sha256": sha, "agent": doc["agent"],
                                                  "episode_set": doc["episode_set"]}))
        return out

    capsys.readouterr()
    assert _score(runs, sub, folder("own")) == 0
    assert (f"resuming: 4 of 4 episodes already replayed in {tmp_path / 'own'} (records this command did not write: "
            "the results say so, and are never verified against a row or published; a new --out replays them all)\n"
            ) in capsys.readouterr().err
    results = json.loads((tmp_path / "own" / "results.json").read_text())
    assert results["verification"]["resumed_episodes"] == 4
    assert results["speech"] == json.loads((runs["cap"] / "results.json").read_text())["speech"]
    other = folder("other")
    victim = sorted((other / "records").glob("*.json"))[1]
    rec = json.loads(victim.read_text())
    rec["decisions"][0]["text"] = "a dragon"
    victim.write_text(json.dumps(rec))
    with pytest.raises(SystemExit):
        _score(runs, sub, other)
    assert (f"{victim}: recorded for another episode or run (not the replay of this submission: other actions or "
            "captions); pass another --out") in capsys.readouterr().err
    (tmp_path / "notes" / "mine.txt").parent.mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("x")
    with pytest.raises(SystemExit):
        _score(runs, sub, tmp_path / "notes")
    assert f"--out {str(tmp_path / 'notes')!r} holds files but no run.json or records/" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "notes").iterdir()] == ["mine.txt"]  # nothing in it was changed
    monkeypatch.chdir(tmp_path)
    nav = runs["nav"].with_suffix(".ex2sub")
    assert bench(["score", str(nav), "--split", str(runs["split"]), "--episodes", "1"]) == 0
    name = read_submission(nav)[0]["agent"]["name"]
    meta = json.loads((tmp_path / "bench-runs" / f"score-{name}-subset" / "run.json").read_text())
    assert meta["agent"]["name"] == name
