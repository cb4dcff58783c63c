"""Speaker policies, the captioner protocol, Table II from records, precision and F1."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ex2_gym.speaker import (
    SpeakerScaleError,
    SpeakerSignals,
    decision_steps,
    make_policy,
    signals_of,
    speaking_steps,
    table_policies,
    window_surprisal,
)


def _signals(objects=(), depth=(), surprisal=()):
    n = max(len(objects), len(depth), len(surprisal))
    pad = lambda xs, v: list(xs) + [v] * (n - len(xs))  # noqa: E731
    return [SpeakerSignals(20 * (i + 1), o, d, s)
            for i, (o, d, s) in enumerate(zip(pad(objects, 0), pad(depth, 0.0), pad(surprisal, 0.0)))]


def test_policies_speak_strictly_above_their_thresholds():
    sig = _signals(objects=[0, 1, 2, 3, 4, 5, 6], depth=[0.25, 0.2500001, 0.5, 0.75, 0.8],
                   surprisal=[0.7, 0.71, 1.0, 1.2])
    assert speaking_steps(make_policy("object", 1), sig) == [2, 3, 4, 5, 6]
    assert speaking_steps(make_policy("object", 5), sig) == [6]
    assert speaking_steps(make_policy("depth", 0.25), sig) == [1, 2, 3, 4]
    assert speaking_steps(make_policy("depth", 0.75), sig) == [4]
    assert speaking_steps(make_policy("curiosity", 0.7), sig) == [1, 2, 3]
    assert speaking_steps(make_policy("curiosity", 1.0), sig) == [3]
    assert [f"{p.name}>{p.threshold:g}" for p in table_policies()] == [
        "object>1", "object>3", "object>5", "depth>0.25", "depth>0.5", "depth>0.75",
        "curiosity>0.7", "curiosity>0.85", "curiosity>1"]
    with pytest.raises(ValueError, match="expected one of object, depth, curiosity"):
        make_policy("loud", 1)
    with pytest.raises(ValueError, match="finite number"):
        make_policy("depth", float("nan"))


def test_decisions_every_period_and_the_20_step_window():
    assert decision_steps(1000) == list(range(20, 1001, 20)) and len(decision_steps(1000)) == 50
    assert decision_steps(45, period=10) == [10, 20, 30, 40]
    with pytest.raises(ValueError, match="positive"):
        decision_steps(100, period=0)
    s = np.arange(1.0, 101.0)  # surprisal of steps 1..100
    assert window_surprisal(s, 20) == s[:20].sum()
    assert window_surprisal(s, 40) == s[20:40].sum()
    assert window_surprisal(s, 10) == s[:10].sum()  # fewer than 20 steps so far
    # summed in float64 whatever the input (float32 would lose the 1s next to 2^24)
    assert window_surprisal(np.array([2.0**24, 1.0, 1.0], dtype=np.float32), 3) == 2.0**24 + 2
    sig = signals_of(40, 3, 0.4, s, scale=0.5)
    assert (sig.objects, sig.depth, sig.surprisal) == (3, 0.4, 0.5 * s[20:40].sum())


def test_the_scale_factor_file_is_versioned_and_checksummed(tmp_path):
    from ex2_gym.speaker import SCALE_PATH, SpeakerScaleError, _scale_document, paper_scale

    doc = json.loads(SCALE_PATH.read_text())
    assert doc["version"] == "speaker-scale-v1" and doc["target"] == 0.333 and paper_scale() == doc["factor"] > 0
    assert doc["agent"]["spec"] == "baselines.random" and doc["episode_set"]["name"] == "val"
    assert doc["mean_reference_s"] * doc["factor"] == pytest.approx(0.333)
    doc["factor"] *= 2
    bad = tmp_path / "scale.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(SpeakerScaleError, match="SHA-256"):
        _scale_document(bad)


def test_precision_and_f1_by_hand():
    from ex2_gym.metrics.captions import f1_score, precision
    from ex2_gym.metrics.language import WordVectors

    v = WordVectors.glove()
    assert precision(["chair", "bed"], ["chair", "bed"], v) == pytest.approx(1.0)  # all nouns in view
    assert precision(["chair", "bed"], ["chair", "sofa", "toilet"], v, profit_threshold=0.99) == pytest.approx(0.5)
    assert precision(["banana"], ["toilet"], v, profit_threshold=0.99) == 0.0  # none
    assert precision([], ["chair"], v) is None  # no nouns, no precision
    assert f1_score(0.5, 1.0) == pytest.approx(2 * 0.5 / 1.5)
    assert f1_score(0.0, 0.0) == 0.0 and f1_score(None, 0.5) is None


def test_precision_and_f1_in_the_episode_scores():
    from ex2_gym.metrics.captions import Caption, CaptionScoring, EpisodeSpeech, score_episodes

    scoring = CaptionScoring(profit_threshold=0.99)
    ep = EpisodeSpeech("e", (Caption(20, "a chair and a banana", {"chair": 0.2, "bed": 0.2}),
                             Caption(40, "a wall", {}),  # a noun with nothing in view: P = 0
                             Caption(60, "", {"chair": 0.5})))  # no nouns: no precision
    (s,) = score_episodes([ep], scoring)
    assert s.precision["p>1%"] == pytest.approx((0.5 + 0.0) / 2)
    assert s.coverage["cov>1%"] == pytest.approx((0.5 + 0.0) / 2)  # chair of {chair, bed}; nothing of {chair}
    assert s.f1["f1>1%"] == pytest.approx(0.5)  # F1(0.5, 0.5); caption 2 has no Cov, caption 3 no P


def _write_set(tmp_path, steps=100, houses=1):
    from ex2_gym.evaluation.episodes import draw_episode_set

    path = tmp_path / "set.json"
    path.write_text(json.dumps(draw_episode_set("sp", "val", per_house=1, houses=houses, seed=5, steps=steps)))
    return path


def _bench(*args, cwd=None, env=None):
    """``ex2-bench`` through its ``main(argv)`` in this process (``tests/cli_run.py``)."""
    from cli_run import run_cli

    from ex2_gym.evaluation.cli import main

    return run_cli(main, *args, cwd=cwd, env=env)


def test_oracle_run_gives_table_two_and_speech_records_that_rescore(oracle_mini_run):
    from ex2_gym.evaluation.records import read_record
    from ex2_gym.metrics.captions import coverage
    from ex2_gym.metrics.language import WordVectors, extract_nouns
    from ex2_gym.metrics.speech import speech_of
    from ex2_gym.metrics.speech_records import load_speech_records
    from ex2_gym.speaker import make_policy

    out, res = oracle_mini_run
    assert "| captioner | speaker | Cov>1% |" in res.stdout and "| bump + oracle | object>1 |" in res.stdout
    results = json.loads((out / "results.json").read_text())
    assert results["name"] == "bump+oracle" and results["speech"]["oracle"] is True
    records = [read_record(p) for p in sorted((out / "records").glob("*.json"))]
    rec = records[0]
    assert rec["version"] == 4 and [d["step"] for d in rec["decisions"]] == list(range(20, 1001, 20))
    assert rec["house"]["instances"] and all(d["instances"] is not None for d in rec["decisions"])
    assert rec["captioner"]["resolution"] == [128, 128] and all(d["text"] for d in rec["decisions"])
    # re-applying a policy to the record gives exactly the speech the bench wrote
    policy = make_policy("object", 1)
    again = speech_of(rec, policy)
    written = {e.episode: e for e in load_speech_records(out / "speech" / "object-1.json")}
    assert again == written[rec["episode"]]
    # a hand check of one episode: loquacity and Cov>1% of the object>1 column
    chosen = [d for d in rec["decisions"] if d["objects"] > 1]
    assert [c.step for c in again.captions] == [d["step"] for d in chosen]
    vectors = WordVectors.glove()
    from ex2_gym.taxonomy import SPEAKER_CATEGORIES

    covs = []
    for d, nouns in zip(chosen, extract_nouns([d["text"] for d in chosen])):
        cats = [c for c in SPEAKER_CATEGORIES if d["category_fractions"].get(c, 0.0) > 0.01]
        if cats:
            covs.append(coverage(nouns, cats, vectors))
    per_episode = json.loads((out / "results.json").read_text())["speech"]["columns"]["object>1"]
    assert per_episode["loquacity"]["n"] == 4
    from ex2_gym.metrics.captions import score_episodes

    (mine,) = score_episodes([written[rec["episode"]]])
    assert mine.loquacity == len(chosen)
    assert (mine.coverage["cov>1%"] is None and not covs) or mine.coverage["cov>1%"] == pytest.approx(np.mean(covs))
    # ex2-score-captions reproduces the cell from the speech records
    cli = subprocess.run([sys.executable, "-m", "ex2_gym.metrics.cli", str(out / "speech" / "object-1.json")],
                         capture_output=True, text=True, timeout=600)
    assert cli.returncode == 0, cli.stderr
    cov = per_episode["cov>1%"]["mean"]
    assert f"| {cov * 100:.1f}" in cli.stdout
    # and Table III's cells: ex2-bench prints them, the speech records give them again
    assert "Table III, the house told about" in res.stdout
    f1 = per_episode["house_f1"]["mean"]
    assert f"| {f1 * 100:.1f} ± {per_episode['house_f1']['ci95'] * 100:.1f} |" in cli.stdout.split("Table III")[1]


def test_constant_captioner_has_no_diversity_and_noun_list_low_precision(tmp_path):
    path = _write_set(tmp_path, steps=100)
    rows = {}
    for cap in ("constant", "noun_list"):
        res = _bench("--agent", "baselines.random", "--captioner", f"baselines.captioners.{cap}",
                     "--split", str(path), "--out", str(tmp_path / cap))
        assert res.returncode == 0, res.stderr
        rows[cap] = json.loads((tmp_path / cap / "results.json").read_text())["speech"]["columns"]
    for col in rows["constant"].values():
        assert col["div"]["mean"] in (0.0, None)
    words = json.loads((tmp_path / "noun_list" / "records").glob("*.json").__next__().read_text())
    assert "," in words["decisions"][0]["text"] and words["captioner"]["privileged"] is False


def test_bad_captioners_get_clear_errors(tmp_path):
    (tmp_path / "bad_caps.py").write_text(textwrap.dedent("""
        class Cap:
            resolution = (32, 32)
            def __init__(self, mode):
                self.mode = mode
            def describe(self, views):
                if self.mode == "raise":
                    raise RuntimeError("model exploded")
                if self.mode == "count":
                    return ["a chair"]
                if self.mode == "type":
                    return [None] * len(views)
                return [""] * len(views)
        def raises(): return Cap("raise")
        def count(): return Cap("count")
        def types(): return Cap("type")
        def silent(): return Cap("silent")
        class NoRes:
            def describe(self, views): return []
        def nores(): return NoRes()
    """))
    path = _write_set(tmp_path, steps=40, houses=2)
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    for factory, message in (("raises", "raised RuntimeError at step 20"),
                             ("count", "returned 1 items for 2 views at step 20"),
                             ("types", "returned a NoneType"),
                             ("nores", "lacks resolution")):
        res = _bench("--agent", "baselines.random", "--captioner", f"bad_caps:{factory}", "--split", str(path),
                     "--out", str(tmp_path / factory), cwd=tmp_path, env=env)
        assert res.returncode != 0 and message in res.stderr, (factory, res.stderr[-2000:])
    res = _bench("--agent", "baselines.random", "--captioner", "bad_caps:silent", "--split", str(path),
                 "--out", str(tmp_path / "silent"), cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr  # empty strings are allowed: the agent said nothing
    cols = json.loads((tmp_path / "silent" / "results.json").read_text())["speech"]["columns"]
    assert all(c["loquacity"]["mean"] == 0 for c in cols.values())


def test_a_captioners_provenance_reaches_its_records_results_and_the_board(tmp_path):
    from ex2_gym.evaluation.board import write_leaderboard

    (tmp_path / "made_caps.py").write_text(textwrap.dedent("""
        class Cap:
            resolution = (32, 32)
            def __init__(self, provenance):
                self.provenance = provenance
            def describe(self, views):
                return ["a chair next to a table"] * len(views)
        def trained():
            return Cap({"layers": 3, "xe_steps": 4880, "scst_steps": 1220, "epochs": 5, "wall_s": 600.0,
                        "weights_sha256": "ab" * 32, "commands": ["ex2-captions train --layers 3"],
                        "lr": 5e-6})
        def unserialisable():
            return Cap({"layers": object()})
        def huge():
            return Cap({"notes": "x" * 5000})
    """))
    path = _write_set(tmp_path, steps=40)
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    res = _bench("--agent", "baselines.random", "--captioner", "made_caps:trained", "--split", str(path),
                 "--name", "rand+made-L3", "--out", str(tmp_path / "run"), cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    record = json.loads(next((tmp_path / "run" / "records").glob("*.json")).read_text())
    assert record["captioner"]["provenance"]["xe_steps"] == 4880
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert results["speech"]["captioner"]["provenance"]["weights_sha256"] == "ab" * 32
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "a.json").write_text(json.dumps(results))
    board = write_leaderboard(tmp_path / "results", tmp_path / "board.md").read_text()
    line = next(ln for ln in board.splitlines() if ln.startswith("- rand + made-L3: "))
    for part in ("3 layers", "4,880 cross-entropy steps + 1,220 SCST steps (5 epochs)", "10.0 min",
                 "SHA-256 abababababab", "`ex2-captions train --layers 3`", '"lr": 5e-06'):
        assert part in line, (part, line)
    # a declared text cannot break the board's Markdown
    results["speech"]["captioner"]["provenance"]["commands"] = ["ex2-captions train `x`\n| y |"]
    (tmp_path / "results" / "a.json").write_text(json.dumps(results))
    board = write_leaderboard(tmp_path / "results", tmp_path / "board.md").read_text()
    line = next(ln for ln in board.splitlines() if ln.startswith("- rand + made-L3: "))
    assert line.endswith("`ex2-captions train 'x' | y |`, {\"lr\": 5e-06}")
    for factory, message in (("unserialisable", "provenance is not plain JSON"),
                             ("huge", "provenance must be a dict of at most 4,096 characters")):
        res = _bench("--agent", "baselines.random", "--captioner", f"made_caps:{factory}", "--split", str(path),
                     "--out", str(tmp_path / factory), cwd=tmp_path, env=env)
        assert res.returncode != 0 and message in res.stderr, (factory, res.stderr[-2000:])


def test_navigation_only_records_still_read_and_refuse_table_two(tmp_path):
    from ex2_gym.evaluation.records import read_record
    from ex2_gym.metrics.speech import SpeechRecordError, check_captioned

    v1 = {"format": "ex2-episode-record", "version": 1, "episode": "a", "scene": "test/00", "start": [0, 0, 0],
          "seed": 1, "agent": {"spec": "x", "options": {}}, "episode_set": {"name": "s", "checksum": "c"},
          "reference": "surprisal-ref-v1", "steps": 2, "actions": "01", "poses": [[0, 0, 0], [0, 0, 0.2]],
          "collisions": 0, "area_seen": [1.0], "surprisal": [0.1, 0.2], "objects_seen": 0, "objects_total": 3}
    (tmp_path / "a.json").write_text(json.dumps(v1))
    rec = read_record(tmp_path / "a.json")
    assert "decisions" not in rec
    with pytest.raises(SpeechRecordError, match="rerun ex2-bench with --captioner"):
        check_captioned([rec], "run")


def test_a_speaker_column_of_a_hand_built_record():
    """What a column of Table II is made of: the captions a policy lets through keep their step,
    text, view fractions, instances and room (older decisions have neither), blank captions are
    dropped, the episode and its house stay with them; the column's measures are those of the
    scoring asked for; a record without captions is refused naming where it came from."""
    from ex2_gym.metrics.captions import Caption, CaptionScoring, EpisodeSpeech
    from ex2_gym.metrics.speech import SpeechRecordError, speech_of, table_two
    from ex2_gym.speaker import paper_scale

    house = {"rooms": [[1, "bedroom"]], "instances": [[7, "bed"]]}
    decisions = [{"step": 20, "objects": 0, "depth": 0.1, "text": "a wall", "category_fractions": {"wall": 0.9}},
                 {"step": 40, "objects": 2, "depth": 0.6, "text": "a bed in a bedroom",
                  "category_fractions": {"bed": 0.4}, "instances": [[7, "bed", 0.4]], "room": 1},
                 {"step": 60, "objects": 3, "depth": 0.7, "text": "  ", "category_fractions": {}}]
    record = {"version": 4, "episode": "e1", "captioner": {"spec": "hand"}, "house": house,
              "surprisal": [0.5] * 60, "decisions": decisions}
    bed = Caption(40, "a bed in a bedroom", {"bed": 0.4}, ((7, "bed", 0.4),), 1)
    assert speech_of(record, make_policy("object", 1)) == EpisodeSpeech("e1", (bed,), house)
    assert speech_of(record, make_policy("depth", 0.05)).captions == (Caption(20, "a wall", {"wall": 0.9}), bed)
    # S at a decision: the shipped scale times the 20-step window, unless a scale is given
    s = np.arange(1.0, 61.0)
    assert signals_of(40, 2, 0.6, s) == SpeakerSignals(40, 2, 0.6, paper_scale() * s[20:40].sum())

    (column,) = table_two([record], CaptionScoring(thresholds=(0.05,)), [make_policy("depth", 0.05)]).values()
    assert set(column.values) == {"cov>5%", "p>5%", "f1>5%", "div", "loquacity"}  # no Table III: "a wall" predates it
    assert column.values["loquacity"] == [2.0] and column.summary["loquacity"].mean == 2.0
    # by hand: "a wall" shows no speaker category (P 0, no Cov, no F1); "a bed in a bedroom" sees
    # the bed at 40 % > 5 %: I = 1, Cov 1/1, P 1/2 (nouns bed, bedroom), F1 2 (1/2)(1) / (3/2) = 2/3
    assert column.values["cov>5%"] == [1.0] and column.values["p>5%"] == [0.25]
    assert column.values["f1>5%"] == [pytest.approx(2 / 3)]
    # the speech-records file of the column: Table III's fields only where the caption has them
    from ex2_gym.metrics.speech_records import dump_speech_records, parse_speech_records

    doc = dump_speech_records(column.speech)
    assert doc["episodes"][0]["captions"] == [
        {"step": 20, "text": "a wall", "category_fractions": {"wall": 0.9}},
        {"step": 40, "text": "a bed in a bedroom", "category_fractions": {"bed": 0.4}, "instances": [[7, "bed", 0.4]],
         "room": 1}]
    assert parse_speech_records(json.loads(json.dumps(doc))) == column.speech

    # records with captions from version 2 on; a navigation-only one (version 1, or no version) is refused
    v2 = {k: v for k, v in record.items() if k != "house"} | {"version": 2}
    older = table_two([v2], policies=[make_policy("depth", 0.05)])["depth>0.05"]
    assert older.values["loquacity"] == [2.0] and "house" not in dump_speech_records(older.speech)["episodes"][0]
    refusal = (r"^records: episode 'e1' has no captions \(a navigation-only record\); rerun ex2-bench with "
               r"--captioner into a new --out folder$")
    for navigation_only in (record | {"captioner": None}, record | {"version": 1},
                            {k: v for k, v in record.items() if k != "version"}):
        with pytest.raises(SpeechRecordError, match=refusal):
            table_two([navigation_only])


def test_the_captions_figure_keeps_every_caption_clear_of_the_row_below(tmp_path, monkeypatch):
    """The paper's Fig. 4 for captions of any length: each caption sits in a text row as tall as
    its row's longest caption, so no caption's text overlaps a view or a title below it."""
    import matplotlib.pyplot as plt

    from ex2_gym.evaluation.report import CAPTION_LINE, _caption_lines, captioned_views_figure
    from ex2_gym.scenes import load_scene
    from ex2_gym.sim import Simulator

    lines = _caption_lines("a bedroom with a bed " + "x" * 90 + " and a chair", {"bed", "chair"})
    assert all(len(line.replace(r"$\underline{\mathrm{", "").replace("}}$", "")) <= CAPTION_LINE for line in lines)
    assert r"$\underline{\mathrm{bed}}$" in lines[0] and len(lines) >= 4
    records = []
    for k, house in enumerate(["test/00", "test/01", "test/02", "test/03"]):
        sim = Simulator(load_scene(house))
        pose = list(sim.sample_start(np.random.default_rng(k)))
        text = "a room with a table and a chair " * (12 if k == 0 else 1)  # one very long caption
        records.append({"scene": house, "episode": f"{house}#00", "poses": [pose], "captioner": {
            "spec": "my_captioner", "resolution": [64, 64]}, "decisions": [{"step": 1, "objects": 2, "text": text}]})
    figures = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    captioned_views_figure(records, tmp_path / "captions.png", n=4)
    (fig,) = figures
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes = fig.get_axes()
    views = [ax for ax in axes if ax.images]
    texts = [t for ax in axes if not ax.images for t in ax.texts]
    assert len(views) == 4 and len(texts) == 4
    below = [ax for ax in views if ax.get_position().y0 < views[0].get_position().y0]  # the second row
    top_of_row_two = max(ax.title.get_window_extent(renderer).y1 for ax in below)
    first_row_texts = texts[:3]
    assert min(t.get_window_extent(renderer).y0 for t in first_row_texts) > top_of_row_two


def test_decision_steps_at_their_edges():
    """A period of one step asks at every step; a run that stops short of the next multiple of
    the period is not asked there (steps 39 with the 20-step period: only step 20)."""
    assert decision_steps(3, period=1) == [1, 2, 3]
    assert decision_steps(39) == [20] and decision_steps(40) == [20, 40] and decision_steps(19) == []


def test_the_scale_is_calibrated_from_random_records_by_hand(tmp_path):
    """``calibrate``: the factor is the target over the mean 20-step reference surprisal at the
    decisions of the random agent's records (two records, three decisions, by hand), and
    ``write_scale`` writes a file that reads back checked, with its checksum."""
    from ex2_gym.speaker import _scale_document, calibrate, write_scale

    meta = {"reference": "surprisal-ref-v1", "episode_set": {"name": "val", "checksum": "c"},
            "agent": {"spec": "baselines.random", "options": {}}}
    first = dict(meta, steps=40, surprisal=[0.5] * 20 + [1.0] * 20)  # windows: 10.0 at step 20, 20.0 at 40
    second = dict(meta, steps=30, surprisal=[0.1] * 30)  # one decision (step 20): 2.0
    doc = calibrate([first, second], target=0.5)
    mean = (10.0 + 20.0 + 2.0) / 3
    assert doc["factor"] == pytest.approx(0.5 / mean) and doc["mean_reference_s"] == pytest.approx(mean)
    assert (doc["decisions"], doc["episodes"], doc["target"], doc["version"]) == (3, 2, 0.5, "speaker-scale-v1")
    assert (doc["reference"], doc["episode_set"], doc["agent"]) == (meta["reference"], meta["episode_set"],
                                                                     meta["agent"])
    assert doc["recipe"] == ("random agent (baselines.random) on the val set, S = reference surprisal summed over "
                             "the 20 steps before each decision; factor = 0.5 / mean S")
    assert doc["command"] == ("ex2-bench --agent baselines.random --split val --out bench-runs/random-val && "
                              "python benchmark/speaker_scale.py bench-runs/random-val")
    assert calibrate([first, second])["factor"] == pytest.approx(0.333 / mean)  # the paper's random S by default
    for key, other in (("reference", "surprisal-ref-v0"), ("episode_set", {"name": "test"}), ("agent", {"spec": "x"})):
        with pytest.raises(ValueError) as err:
            calibrate([first, second | {"episode": "val/02#01", key: other}])
        assert str(err.value) == (f"episode 'val/02#01': its {key} {other!r} is not the first record's {meta[key]!r}; "
                                  "calibrate from the records of one run")

    path = tmp_path / "scale.json"
    write_scale(doc, path)
    text = path.read_text()
    assert text.endswith("}\n") and text.startswith('{\n "agent": {')  # sorted keys, one-space indent
    back = _scale_document(path)
    assert {k: v for k, v in back.items() if k != "sha256"} == doc and len(back["sha256"]) == 64
    write_scale(back, path)  # a document read back (checksum and all) writes the same file
    assert path.read_text() == text and _scale_document(path) == back
    write_scale(doc | {"factor": 2.0}, path)  # a rewrite is read again, not served from the cache
    assert _scale_document(path)["factor"] == 2.0
    with pytest.raises(SpeakerScaleError, match="not found"):
        _scale_document(tmp_path / "missing.json")
    path.write_text(json.dumps(json.loads(path.read_text()) | {"version": "speaker-scale-v0"}))
    _scale_document.cache_clear()  # read once per process: an edit by hand is seen by the next one
    with pytest.raises(SpeakerScaleError, match="not an unmodified speaker-scale-v1 file"):
        _scale_document(path)
