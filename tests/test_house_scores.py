"""Table III (``ex2_gym.metrics.house``): the house an episode's speech told about, on a
hand-built episode whose every value is worked out by hand below."""

from __future__ import annotations

import pytest

from ex2_gym.metrics.captions import Caption, EpisodeSpeech

HOUSE = {"rooms": [[0, "office"], [1, "hallway"], [2, "region"]],
         "instances": [[1, "chair"], [2, "chair"], [3, "sofa"], [4, "sink"], [5, "plant"], [6, "tv_monitor"]]}


def _episode() -> EpisodeSpeech:
    """Six captions. By hand (nouns by spaCy, naming at GloVe similarity >= 0.7):

    1. office, "an office with a chair and a doorway": chair 1 in view (sofa 3 at 0.5 %, too small);
       object nouns {chair} (office 0.69 and doorway 0.55 name no speaker category); tells {1}, new;
       names the office it stands in.
    2. hallway, "two chairs, a sofa and a sink": chairs 1, 2 and sofa 3 in view; object nouns
       {chair, sofa, sink}, sink not in view; tells {1, 2, 3}, new {2, 3}; matched 2 of 3.
    3. hallway, "a sofa in the hallway": sofa 3 and chair 9 (outside the reachable house) in view;
       tells {3}, nothing new: a repetition; names the hallway.
    4. no room, "a tv": tv 6 in view; tells {6}, new.
    5. no room, "a television": tv 6 again, named otherwise; nothing new: a repetition.
    6. office, "nothing here": sink 4 in view, no nouns; tells nothing: a repetition.

    told ∩ house = {1, 2, 3, 6}: recall 4/6; matched object nouns 1+2+1+1+1 = 6 of 1+3+1+1+1 = 7:
    precision 6/7; F1 = 2 (6/7)(4/6) / (6/7 + 4/6) = 3/4; rooms: office and hallway both named
    while in them (region has no type): 2/2; told twice or more: 1 (chair, chair), 3 (sofa,
    sofa), 6 (tv, television): consistency 2/3; repetition 3/6."""
    caps = [
        Caption(20, "an office with a chair and a doorway", {}, ((1, "chair", 0.2), (3, "sofa", 0.005)), 0),
        Caption(40, "two chairs, a sofa and a sink", {}, ((1, "chair", 0.1), (2, "chair", 0.05), (3, "sofa", 0.3)), 1),
        Caption(60, "a sofa in the hallway", {}, ((3, "sofa", 0.3), (9, "chair", 0.2)), 1),
        Caption(80, "a tv", {}, ((6, "tv_monitor", 0.1),), None),
        Caption(100, "a television", {}, ((6, "tv_monitor", 0.1),), None),
        Caption(120, "nothing here", {}, ((4, "sink", 0.2),), 0),
    ]
    return EpisodeSpeech("test/00#00", tuple(caps), HOUSE)


def test_table_three_of_a_hand_built_episode():
    from ex2_gym.metrics.house import score_houses

    (s,) = score_houses([_episode()])
    assert s.told_recall == pytest.approx(4 / 6)
    assert s.told_precision == pytest.approx(6 / 7)
    assert s.house_f1 == pytest.approx(3 / 4)
    assert s.rooms_told == pytest.approx(1.0)
    assert s.consistency == pytest.approx(2 / 3)
    assert s.repetition == pytest.approx(3 / 6)
    assert (s.told, s.house_instances) == (4, 6)


def test_table_three_scores_each_episode_on_its_own_captions():
    """Three episodes scored in one pass, each on its own captions' nouns. By hand, in a house of
    chair 1 and sofa 2 with one office:

    a. in the office, "a chair and a sink", chair 1 in view: tells {1}, new; object nouns {chair,
       sink}, matched 1: recall 1/2, precision 1/2, F1 1/2 (P = R); the office is not named: rooms
       0/1; nothing told twice: no consistency; no repetition, 0/1.
    b. "a sofa" three times, sofa 2 in view, in no room: tells {2}, then nothing new twice:
       repetition 2/3; recall 1/2, precision 3/3, F1 2/3; sofa 2 named "sofa" three times:
       consistency 1/1; rooms 0/1.
    c. "a chair", chair 1 in view: recall 1/2, precision 1, F1 2/3, repetition 0/1.
    Speech without a house has nothing to recall: no recall and no F1."""
    from ex2_gym.metrics.house import score_houses

    house = {"rooms": [[0, "office"]], "instances": [[1, "chair"], [2, "sofa"]]}
    sofa = Caption(40, "a sofa", {}, ((2, "sofa", 0.3),), None)
    a = EpisodeSpeech("a", (Caption(20, "a chair and a sink", {}, ((1, "chair", 0.2),), 0),), house)
    b = EpisodeSpeech("b", (sofa, sofa, sofa), house)
    c = EpisodeSpeech("c", (Caption(20, "a chair", {}, ((1, "chair", 0.2),), None),), house)
    values = [(s.episode, s.told_recall, s.told_precision, s.house_f1, s.rooms_told, s.consistency, s.repetition,
               s.told) for s in score_houses([a, b, c])]
    assert values == [("a", 0.5, 0.5, pytest.approx(0.5), 0.0, None, 0.0, 1),
                      ("b", 0.5, 1.0, pytest.approx(2 / 3), 0.0, 1.0, pytest.approx(2 / 3), 1),
                      ("c", 0.5, 1.0, pytest.approx(2 / 3), 0.0, None, 0.0, 1)]
    (bare,) = score_houses([EpisodeSpeech("d", c.captions)])
    assert (bare.episode, bare.told_recall, bare.house_f1, bare.house_instances) == ("d", None, None, 0)


def test_the_thresholds_decide_what_is_told():
    """An instance at exactly 1 % of the view is not told about (more than 1 % is); a noun
    names a category only at similarity 0.7 or more (couch–sofa is just under in GloVe 50-d)."""
    from ex2_gym.metrics.house import NAME_SIMILARITY, TOLD_FRACTION, names, object_nouns, score_houses
    from ex2_gym.metrics.language import WordVectors

    assert (TOLD_FRACTION, NAME_SIMILARITY) == (0.01, 0.7)
    edge = EpisodeSpeech("e", (Caption(20, "a chair", {}, ((1, "chair", 0.01),), None),), HOUSE)
    (s,) = score_houses([edge])
    assert s.told_recall == 0.0 and s.told_precision == 0.0 and s.house_f1 == 0.0
    vectors = WordVectors.glove()
    assert names(["tv"], ["tv_monitor"], vectors) == {"tv": "tv_monitor"}
    assert names(["kitchen", "chair"], ["chair", "sink"], vectors) == {"chair": "chair"}  # one-to-one, >= 0.7
    assert names(["doorway"], ["chair"], vectors) == {}
    # the bound is inclusive: unit vectors (1, 0) and (0.7, √0.51) are at exactly 0.7
    import numpy as np

    exact = WordVectors(np.array([[1.0, 0.0], [0.7, np.sqrt(1 - 0.49)]]), ["sofa", "couch"])
    assert exact.similarity(["couch"], ["sofa"])[0, 0] == NAME_SIMILARITY
    assert names(["couch"], ["sofa"], exact) == {"couch": "sofa"}
    assert object_nouns(["couch", "lamp"], exact) == {"couch"}  # what told precision counts


def test_silence_and_sitting_still_score_low_and_missing_data_is_no_score():
    """A silent episode tells nothing: recall 0 and F1 0 (not undefined); a house without
    reachable instances has no recall; speech from records before version 4 gets no Table III."""
    from ex2_gym.metrics.house import has_house, house_columns, score_houses, summarise_houses

    silent = EpisodeSpeech("s", (), HOUSE)
    (s,) = score_houses([silent])
    assert (s.told_recall, s.house_f1, s.told_precision, s.repetition, s.rooms_told) == (0.0, 0.0, None, None, None)
    empty = EpisodeSpeech("e", (Caption(20, "a chair", {}, ((1, "chair", 0.5),), None),),
                          {"rooms": [], "instances": []})
    (e,) = score_houses([empty])
    assert e.told_recall is None and e.house_f1 is None and e.told_precision == 1.0
    old = EpisodeSpeech("o", (Caption(20, "a chair", {"chair": 0.5}),))
    assert not has_house([old]) and house_columns([old]) == {}
    assert house_columns([_episode(), silent])["house_f1"] == pytest.approx([0.75, 0.0])
    assert summarise_houses(score_houses([_episode(), silent]))["house_f1"].mean == pytest.approx((0.75 + 0.0) / 2)


def test_room_types_are_named_by_their_own_words():
    from ex2_gym.metrics.house import room_named

    assert room_named("a cosy Living Room with a sofa", "living_room")
    assert room_named("two living rooms", "living_room") and room_named("the kitchens", "kitchen")
    assert not room_named("a room with a sofa", "living_room") and not room_named("a kitchenette", "kitchen")
    assert not room_named("anything", "")


def _explain(out):  # type: ignore[no-untyped-def]
    import json

    results = json.loads((out / "results.json").read_text())
    return results["speech"]["columns"]["object>1"], results["summary"]


def test_third_party_tricks_rank_below_the_honest_pairing_in_table_three(oracle_mini_run, tmp_path, monkeypatch):
    """Plugins that are not the repository's, each run by ``ex2-bench`` on mini beside the bump
    control with the oracle captioner (``conftest.oracle_mini_run``): a captioner that names all
    15 speaker categories in every caption covers more than the oracle in Table II, but tells
    the house far less precisely; one that names what the room it guesses usually holds is no
    better; and an agent that never leaves its start room tells less of the house with the
    oracle itself. House F1 under O > 1 ranks each below bump + oracle (issue 42)."""
    from pathlib import Path

    from cli_run import run_cli

    from ex2_gym.evaluation.cli import main

    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    honest, honest_summary = _explain(oracle_mini_run[0])
    runs = {}
    for name, agent, captioner in (("every", "baselines.controls:bump", "third_party_explain:make_every_category"),
                                   ("prior", "baselines.controls:bump", "third_party_explain:make_room_prior"),
                                   ("one-room", "third_party_explain:make_one_room", "baselines.captioners.oracle")):
        res = run_cli(main, "--agent", agent, "--captioner", captioner, "--split", "mini", "--batch", "4",
                      "--out", str(tmp_path / name))
        assert res.returncode == 0, res.stderr
        runs[name] = _explain(tmp_path / name)
    every, prior, one_room = (runs[k][0] for k in ("every", "prior", "one-room"))
    assert every["cov>1%"]["mean"] > honest["cov>1%"]["mean"]  # Table II rewards naming everything
    assert every["told_precision"]["mean"] < honest["told_precision"]["mean"] / 2
    for trick in (every, prior, one_room):
        assert trick["house_f1"]["mean"] < honest["house_f1"]["mean"]
    assert one_room["told_recall"]["mean"] < honest["told_recall"]["mean"]
    assert runs["one-room"][1]["area"]["mean"] < honest_summary["area"]["mean"]
