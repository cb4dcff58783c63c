"""Table I's yardstick: exploration and novel-view surprisal, what agents see, the control agents' order."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ex2_gym.agents import AGENT_INFO_KEYS, agent_info
from ex2_gym.metrics.surprisal import (
    FRESH_VIEW_AREA,
    ReferenceModelError,
    exploration_score,
    exploration_weights,
    navigation_score,
    novel_view_mask,
    novel_view_score,
)

D15 = math.radians(15)


def test_novel_view_mask_by_hand():
    start = (0.1, 0.1, 0.3)
    poses = [
        (0.1, 0.1, 0.3 + D15),  # turn left: a new heading -> novel
        (0.1, 0.1, 0.3),  # back: the start pose -> not novel
        (0.1, 0.1, 0.3 + D15),  # left again: visited at step 0 -> not novel
        (0.35, 0.1, 0.3 + D15),  # forward into the next 0.25 m cell -> novel
        (0.40, 0.12, 0.3 + D15),  # a slide inside the same cell and heading -> not novel
        (0.1, 0.1, 0.3 + D15 - 2 * math.pi),  # the same heading one turn round -> not novel
    ]
    assert novel_view_mask(start, poses).tolist() == [True, False, False, True, False, False]


def test_a_full_spin_is_novel_once():
    yaw0 = 1.234
    poses = [(2.0, 3.0, yaw0 + k * D15) for k in range(1, 49)]  # two full circles
    mask = novel_view_mask((2.0, 3.0, yaw0), poses)
    assert mask[:23].all() and not mask[23:].any()  # step 24 is back at the start heading


def test_novel_view_score_counts_only_novel_steps():
    s = np.arange(1.0, 41.0)
    poses = [(0.1, 0.1, 0.0)] * 40  # never leaves the start pose
    assert novel_view_score(s, (0.1, 0.1, 0.0), poses) == 0.0
    walk = [(0.1 + 0.25 * (t + 1), 0.1, 0.0) for t in range(40)]  # a new cell every step
    assert novel_view_score(s, (0.1, 0.1, 0.0), walk) == navigation_score(s)


def test_exploration_score_counts_a_step_by_the_floor_it_shows_first():
    s = np.full(40, 0.5)
    assert exploration_score(s, np.zeros(40)) == 0.0  # new poses or not, nothing new in view: nothing
    assert exploration_score(s, np.full(40, 2 * FRESH_VIEW_AREA)) == navigation_score(s)  # capped at a fresh view
    half = exploration_score(s, np.full(40, FRESH_VIEW_AREA / 2))
    assert half == pytest.approx(navigation_score(s) / 2)
    assert exploration_weights([0.0, FRESH_VIEW_AREA / 4, 5.0]).tolist() == [0.0, 0.25, 1.0]
    assert FRESH_VIEW_AREA == pytest.approx(1.136, abs=1e-3)


def test_agents_see_only_the_non_privileged_info():
    import gymnasium as gym

    import ex2_gym  # noqa: F401

    env = gym.make("ExploreExplain-v0", scene="test/00", width=32, height=32)
    _, info = env.reset(seed=0)
    seen = agent_info(info)
    assert set(seen) == set(AGENT_INFO_KEYS) == {"step", "pose", "collision"}
    assert "area_seen" not in seen and "visible_ids" not in seen and "scene" not in seen
    seen["pose"][0] = 1e6  # a copy: the bench's record is not affected
    assert info["pose"][0] != 1e6
    assert set(agent_info(info, privileged=True)) == set(info)


def _episodes(tmp_path, name, houses, seed, steps):
    from ex2_gym.evaluation.episodes import draw_episode_set, load_episode_set

    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(draw_episode_set(name, "val", per_house=1, houses=houses, seed=seed, steps=steps)))
    return load_episode_set(str(path))[1]


def _records(spec, episodes, steps, out):
    """Run ``spec`` on ``episodes`` in this process, as an ex2-bench worker does; the records."""
    from ex2_gym.evaluation import run as bench_run
    from ex2_gym.evaluation.records import read_record, record_path

    bench_run._init_worker(bench_run.RunSpec(spec, steps=steps))
    for ep in episodes:
        bench_run.run_episode(ep, out)
    return [read_record(record_path(out, ep.id)) for ep in episodes]


@pytest.mark.slow
def test_control_agents_keep_their_order_on_area_and_exploration_surprisal(tmp_path):
    """bump > random > spin > alternate, on area seen and on exploration surprisal (and on the
    results-v2 novel-view surprisal)."""
    from ex2_gym.evaluation.report import score_records

    episodes = _episodes(tmp_path, "controls", houses=6, seed=7, steps=400)
    order = ["baselines.controls:bump", "baselines.random", "baselines.controls:spin",
             "baselines.controls:alternate"]
    summary = {a: score_records(a, _records(a, episodes, 400, tmp_path / a))["summary"] for a in order}
    for measure in ("area", "explore_surprisal", "novel_surprisal"):
        means = [summary[a][measure]["mean"] for a in order]
        assert means == sorted(means, reverse=True) and len(set(means)) == 4, (measure, means)


@pytest.mark.slow
def test_circling_in_one_spot_wins_novel_poses_but_not_exploration_surprisal(tmp_path):
    """The circle control enters a new pose bin at almost every step and stays within 2 m: it
    beats random on novel-view surprisal (the results-v2 column it games) and ranks below it on
    area seen and on exploration surprisal, in full 1,000-step episodes as the board runs them."""
    from ex2_gym.evaluation.report import score_records

    episodes = _episodes(tmp_path, "circling", houses=6, seed=11, steps=1000)
    summary = {a: score_records(a, _records(a, episodes, 1000, tmp_path / a))["summary"]
               for a in ("baselines.controls:circle", "baselines.random")}
    circle, rnd = summary["baselines.controls:circle"], summary["baselines.random"]
    assert circle["novel_surprisal"]["mean"] > rnd["novel_surprisal"]["mean"]
    assert circle["area"]["mean"] < rnd["area"]["mean"]
    assert circle["explore_surprisal"]["mean"] < rnd["explore_surprisal"]["mean"]


def test_the_circle_control_stays_near_its_start_on_new_poses(tmp_path):
    (ep,) = episodes = _episodes(tmp_path, "circle", houses=1, seed=5, steps=300)
    (rec,) = _records("baselines.controls:circle", episodes, 300, tmp_path / "c")
    xy = np.asarray(rec["poses"])[:, :2]
    assert np.hypot(*(xy - np.asarray(ep.start[:2])).T).max() <= 2.0 + 0.25 + 0.2  # a step and a body beyond
    assert novel_view_mask(rec["start"], rec["poses"]).mean() > 0.6
    assert len(rec["new_area"]) == 300  # what each step added; the start's view is not a step's
    assert 0 < sum(rec["new_area"]) < rec["area_seen"][-1]


def test_edge_jitter_never_moves_and_wins_only_the_papers_measure(tmp_path):
    (ep,) = episodes = _episodes(tmp_path, "jitter", houses=1, seed=3, steps=120)
    rows = {spec: _records(spec, episodes, 120, tmp_path / spec)[0]
            for spec in ("baselines.controls:edge_jitter", "baselines.controls:bump")}
    jitter = rows["baselines.controls:edge_jitter"]
    xy = np.asarray(jitter["poses"])[:, :2]
    assert np.abs(xy - np.asarray(ep.start[:2])).max() < 2e-3  # it never leaves the start
    assert jitter["actions"][:24] == "1" * 24 and set(jitter["actions"][-40:]) == {"1", "2"}
    s_jit = np.asarray(jitter["surprisal"])
    s_bump = np.asarray(rows["baselines.controls:bump"]["surprisal"])
    assert navigation_score(s_jit) > navigation_score(s_bump)
    assert novel_view_score(s_jit, jitter["start"], jitter["poses"]) < novel_view_score(
        s_bump, ep.start, rows["baselines.controls:bump"]["poses"])


def test_a_privileged_agent_runs_in_its_own_track(tmp_path):
    (tmp_path / "peek_agent.py").write_text(textwrap.dedent("""
        class Peek:
            privileged = True
            def reset(self, seed):
                self.keys = None
            def act(self, observation, info):
                assert "area_seen" in info and "visible_ids" in info
                return 0 if info["step"] % 7 else 1
        def make_agent():
            return Peek()
    """))
    _episodes(tmp_path, "tiny", houses=1, seed=1, steps=40)
    res = subprocess.run([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "peek_agent", "--split",
                          str(tmp_path / "tiny.json"), "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600,
                         env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)})
    assert res.returncode == 0, res.stderr
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert results["track"] == "privileged" and results["name"] == "peek_agent-privileged"
    assert results["version"] == 4
    assert set(results["spearman"]) == {"surprisal", "novel_surprisal", "explore_surprisal"}

    from ex2_gym.evaluation.board import write_leaderboard

    std = json.loads(json.dumps(results)) | {"track": "standard", "name": "plain"}
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "a.json").write_text(json.dumps(results))
    (tmp_path / "results" / "b.json").write_text(json.dumps(std))
    board = write_leaderboard(tmp_path / "results", tmp_path / "board.md").read_text()
    assert "privileged track" in board and board.index("| plain |") < board.index("privileged track")
    assert "exploration surprisal" in board and "Spearman correlation with area seen over the episodes" in board
    assert "against the random agent" not in board  # no random row here
    assert "scored v2" not in board  # the legend names v2 rows only when the board has one
    assert "scored v3" not in board
    (tmp_path / "results" / "b.json").write_text(json.dumps(std | {"version": 2}))
    assert "Rows marked *scored v2*" in write_leaderboard(tmp_path / "results", tmp_path / "board.md").read_text()
    (tmp_path / "results" / "b.json").write_text(json.dumps(std | {"version": 3}))
    board = write_leaderboard(tmp_path / "results", tmp_path / "board.md").read_text()
    assert "Rows marked *scored v3*" in board and "scored v2" not in board


def test_the_board_says_which_runs_see_more_or_less_than_random(tmp_path):
    from ex2_gym.evaluation.board import against_random

    def run(name: str, spec: str, mean: float, ci: float) -> dict:
        return {"name": name, "agent": {"spec": spec, "options": {}},
                "summary": {"area": {"mean": mean, "ci95": ci, "n": 216}}}

    rows = [run("random", "baselines.random", 47.1, 2.6), run("bump", "baselines.controls:bump", 58.8, 2.9),
            run("ex2", "baselines.ex2", 42.2, 2.4), run("slow", "my_agent", 40.0, 2.0),
            run("spin", "baselines.controls:spin", 14.4, 0.6)]
    line = against_random(rows)
    assert "(47.1 ± 2.6 m²" in line
    assert "above: bump; overlapping: ex2; below: slow, spin." in line  # 44.6 reaches 44.5
    assert against_random(rows[1:]) is None


def test_how_a_run_moved_counts_forward_steps_reversals_and_collisions():
    from ex2_gym.evaluation.report import motion_line
    from ex2_gym.metrics.navigation import motion

    dither = {"actions": "0012121100", "collisions": 2}
    m = motion(dither)
    assert m == {"forward": 0.4, "reversals": 0.4, "collisions": 2.0}  # 1-2, 2-1, 1-2, 2-1
    line = motion_line([dither, {"actions": "0000", "collisions": 0}])
    assert "70 % forward steps, 20 % turns that undo the turn before, 1 collisions per episode" in line
    assert "(25 % of all its forward steps)" in line  # 2 collisions in 8 forward steps
    assert motion({"actions": "", "collisions": 0}) == {"forward": 0.0, "reversals": 0.0, "collisions": 0.0}


def test_runs_compare_episode_by_episode(tmp_path, capsys):
    from ex2_gym.evaluation.compare import CompareError, main, paired_difference

    def results(name: str, areas: list[float], version: int = 3) -> dict:
        per = [{"episode": f"e{k}", "area": a, "objects": None, "explore_surprisal": a / 10, "surprisal": 1.0}
               for k, a in enumerate(areas)]
        return {"format": "ex2-nav-results", "version": version, "name": name, "agent": {"spec": name},
                "episode_set": {"name": "s", "checksum": "c"}, "steps": 1000, "reference": "r", "per_episode": per}

    run, base = results("a", [10.0, 12.0, 14.0, 9.0]), results("b", [8.0, 12.0, 11.0, 9.5])
    d = paired_difference(run, base, "area")
    # by hand: differences 2, 0, 3, -0.5; mean 1.125; squared deviations 0.765625 + 1.265625 +
    # 3.515625 + 2.640625 = 8.1875; sd = sqrt(8.1875 / 3); half-width t(0.975, 3) sd / sqrt(4)
    assert d["mean"] == pytest.approx(1.125) and d["n"] == 4 and d["wins"] == 2
    assert d["ci95"] == pytest.approx(3.182446305 * math.sqrt(8.1875 / 3) / 2)
    assert paired_difference(run, base, "objects") is None  # no object counts in these houses
    assert paired_difference(run, results("old", [1, 2, 3, 4], version=2), "explore_surprisal") is None
    assert paired_difference(run, base, "explore_surprisal")["n"] == 4  # version 3 on both sides has the column
    with pytest.raises(CompareError, match="differ in 'episode_set'"):
        paired_difference(run, base | {"episode_set": {"name": "t", "checksum": "d"}}, "area")
    for name, doc in (("a.json", run), ("b.json", base)):
        (tmp_path / name).write_text(json.dumps(doc))
    assert main([str(tmp_path / "a.json"), "--against", str(tmp_path / "b.json")]) == 0
    assert "| a | b | +1.12 ± " in capsys.readouterr().out
    (tmp_path / "bad.json").write_text("[1]")
    with pytest.raises(SystemExit) as bad:
        main([str(tmp_path / "bad.json"), "--against", str(tmp_path / "b.json")])
    assert bad.value.code == 2 and "bad.json: not an 'ex2-nav-results' file" in capsys.readouterr().err


def test_mean_and_interval_by_hand():
    """Every cell of every table is :func:`mean_ci95`: the mean of the defined values and the
    half-width of Student's 95 % interval, t(0.975, n − 1) s / √n, computed here by hand."""
    from ex2_gym.metrics.stats import Summary, mean_ci95

    # 1, 2, 4 (None left out): mean 7/3; squared deviations 16/9 + 1/9 + 25/9 = 42/9; s² = 42/18
    s = mean_ci95([1, 2, None, 4])
    assert s.n == 3 and isinstance(s.mean, float) and s.mean == pytest.approx(7 / 3)
    assert s.ci95 == pytest.approx(4.302652730 * math.sqrt(42 / 18) / math.sqrt(3))
    assert mean_ci95(iter([5])) == Summary(5.0, None, 1)  # one value: no interval
    assert mean_ci95([None, None]) == Summary(None, None, 0) and mean_ci95([]) == Summary(None, None, 0)
    assert mean_ci95([2.0, 2.0]) == Summary(2.0, 0.0, 2)


def test_compare_refuses_runs_of_other_settings_and_bad_files(tmp_path, capsys):
    """Runs pair up only on one episode set, step count and reference model, each refusal
    naming both runs, the key and both values; each kind of bad file is one line naming it."""
    from ex2_gym.evaluation.compare import CompareError, compare_table, main, paired_difference

    def results(name: str, areas: list[float | None], **extra: object) -> dict:
        per = [{"episode": f"e{k}", "area": a, "objects": None, "explore_surprisal": None, "surprisal": 1.0}
               for k, a in enumerate(areas)]
        return {"format": "ex2-nav-results", "version": 3, "name": name, "agent": {"spec": name},
                "episode_set": {"name": "s", "checksum": "c"}, "steps": 1000, "reference": "r",
                "per_episode": per} | extra

    run, base = results("a", [3.0, None]), results("b", [1.0, 5.0])
    for key, value in (("steps", 500), ("reference", "other"), ("episode_set", {"name": "t"})):
        with pytest.raises(CompareError) as err:
            paired_difference(run, base | {key: value}, "area")
        assert str(err.value).startswith(f"'a' and 'b' differ in '{key}' ({run[key]!r} against {value!r})")
    one = paired_difference(run, base, "area")  # one episode both scored: no interval
    assert one == {"mean": 2.0, "ci95": None, "n": 1, "wins": 1}
    table = compare_table([run, base], [base])
    assert table.splitlines() == [
        "| run | against | Δ area seen (m²) | Δ objects seen (%) | Δ exploration surprisal | Δ surprisal (paper's) |",
        "|---|---|---|---|---|---|",
        "| a | b | +2.00 (1/1) | – | – | +0.00 ± 0.00 (0/2) |"]  # b against itself is left out
    import copy

    again = compare_table([run], [copy.deepcopy(run), base])  # a copy of itself first: left out, b still paired
    assert [line.split(" | ")[:2] for line in again.splitlines()[2:]] == [["| a", "b"]]
    unversioned = {k: v for k, v in run.items() if k != "version"}  # a file before versions: no exploration column
    assert paired_difference(unversioned, base, "explore_surprisal") is None
    assert paired_difference(base, unversioned, "explore_surprisal") is None
    good = tmp_path / "good.json"
    good.write_text(json.dumps(base))
    bad_files = {"missing.json": None, "text.json": "not json", "list.json": "[1]",
                 "format.json": json.dumps(base | {"format": "ex2-speech-records"}),
                 "name.json": json.dumps(base | {"name": 7}), "version.json": json.dumps(base | {"version": True}),
                 "item.json": json.dumps(base | {"per_episode": [7]}),
                 "nan.json": json.dumps(base | {"per_episode": [{"episode": "e0", "area": float("nan")}]}),
                 "flag.json": json.dumps(base | {"per_episode": [{"episode": "e0", "surprisal": True}]})}
    said = {"missing.json": "cannot read it", "text.json": "not valid JSON (JSONDecodeError)",
            "list.json": "not an 'ex2-nav-results'", "format.json": "not an 'ex2-nav-results' file",
            "name.json": "field 'name' must be a string", "version.json": "'version' an integer",
            "item.json": "per_episode[0] is 7, not an episode's scores",
            "nan.json": "per_episode[0].area is nan; expected a finite number or null",
            "flag.json": "per_episode[0].surprisal is True"}
    for name, text in bad_files.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(SystemExit) as stop:
            main([str(tmp_path / name), "--against", str(good)])
        err = capsys.readouterr().err
        assert stop.value.code == 2 and f"{name}: " in err and said[name] in err, (name, err)


def test_coverage_ratio_and_budgets_by_hand():
    """Area seen after 100, 250 and 500 steps is the record's area at those steps (one entry
    every 50 steps); the coverage ratio divides by the explorable floor; the curve is the
    mean and 95 % interval over episodes at every 50 steps (issue 46)."""
    from scipy.stats import t

    from ex2_gym.metrics.navigation import area_at, area_curve, coverage_ratio, episode_scores

    def record(areas: list[float], reachable: float | None) -> dict:
        return {"episode": "e", "steps": 50 * len(areas), "area_seen": areas, "surprisal": [0.0] * 50 * len(areas),
                "start": [0.0, 0.0, 0.0], "poses": [[0.0, 0.0, 0.0]] * 50 * len(areas), "objects_seen": 1,
                "objects_total": 2, "new_area": [0.0] * 50 * len(areas),
                **({} if reachable is None else {"house": {"reachable_area": reachable}})}

    a = record([1.0 * (k + 1) for k in range(20)], 40.0)  # 1 m² more every 50 steps, 40 m² explorable
    assert (area_at(a, 100), area_at(a, 250), area_at(a, 500), area_at(a, 1000)) == (2.0, 5.0, 10.0, 20.0)
    assert area_at(a, 120) is None and area_at(a, 2000) is None
    assert coverage_ratio(a) == 0.5 and coverage_ratio(a, 250) == 5.0 / 40.0
    scores = episode_scores(a)
    assert (scores["area_100"], scores["coverage_500"], scores["coverage"]) == (2.0, 0.25, 0.5)
    assert scores["objects"] == 0.5  # 1 of the house's 2 objects
    assert scores["explore_surprisal"] == 0.0  # no surprisal and nothing new: 0, not "not recorded"
    assert episode_scores({k: v for k, v in a.items() if k != "new_area"})["explore_surprisal"] is None  # older records
    assert episode_scores(a | {"objects_seen": 0, "objects_total": 0})["objects"] is None  # a house with none
    old = record([1.0] * 20, None)  # a record before version 4: no explorable floor, no ratio
    assert coverage_ratio(old) is None and episode_scores(old)["area_250"] == 1.0
    b = record([3.0 * (k + 1) for k in range(20)], 60.0)
    curve = area_curve([a, b])
    assert curve["steps"] == list(range(50, 1001, 50))
    assert curve["mean"][1] == (2.0 + 6.0) / 2
    assert curve["ci95"][1] == pytest.approx(t.ppf(0.975, 1) * abs(6.0 - 2.0) / 2 ** 0.5 / 2 ** 0.5)


def test_the_explorable_floor_holds_what_the_agent_sees(tmp_path):
    """On a shipped house, the floor explorable from a start is the connected visible floor
    around its navigable component: larger than that component, and no smaller than what the
    frontier planner sees there in an episode."""
    import json

    from ex2_gym.evaluation.cli import main
    from ex2_gym.scenes import load_scene

    assert main(["--agent", "baselines.frontier", "--split", "mini", "--episodes", "1",
                 "--out", str(tmp_path / "f")]) == 0
    rec = json.loads(next((tmp_path / "f" / "records").rglob("*.json")).read_text())
    scene = load_scene(rec["scene"])
    x, y = rec["start"][:2]
    cell = scene.navmap.cell ** 2
    assert scene.reachable(x, y).sum() * cell < scene.explorable_floor(x, y).sum() * cell
    assert rec["area_seen"][-1] <= rec["house"]["reachable_area"] + 1e-6
    results = json.loads((tmp_path / "f" / "results.json").read_text())
    p = results["per_episode"][0]
    assert p["coverage"] == pytest.approx(p["area"] / rec["house"]["reachable_area"])
    assert results["version"] == 4 and len(results["area_curve"]["steps"]) == 20


def test_spearman_by_hand():
    """Ranks of y = 5, 6, 7, 8, 7 are 1, 2, 3.5, 5, 3.5 (ties share their mean rank); against
    x's 1..5 the rank correlation is 8 / sqrt(10 * 9.5). Undefined pairs are left out, and under
    three pairs there is none."""
    from ex2_gym.evaluation.report import spearman

    assert spearman([1, 2, 3, 4, 5], [5, 6, 7, 8, 7]) == pytest.approx(8 / math.sqrt(95))
    assert spearman([1, 2, None, 4, 5, 6], [5, 6, 1, 8, 7, None]) == pytest.approx(
        spearman([1, 2, 4, 5], [5, 6, 8, 7]))
    assert spearman([1, 2], [2, 1]) is None and spearman([1, 1, 1], [1, 2, 3]) is None



def test_the_reference_recipe_is_seeded_and_writes_what_the_scorer_loads(tmp_path, capsys):
    """``train_reference`` (the recipe of the frozen reference model, shortened here to two
    episodes of 130 steps, so that an epoch has a full minibatch of 256 and a short one): the
    same seed gives the same weights, another seed others; the scorer loads them with the
    returned SHA-256; the manifest names the recipe as run."""
    from ex2_gym.metrics.surprisal import ReferenceSurprisal, train_reference

    digest = train_reference(tmp_path / "a.pt", episodes=2, steps=130, epochs=3, seed=3)
    assert digest == hashlib.sha256((tmp_path / "a.pt").read_bytes()).hexdigest()
    log = capsys.readouterr().err.splitlines()
    assert log[:2] == ["collected 1/2 episodes", "collected 2/2 episodes"]
    losses = [float(line.rsplit(" ", 1)[1]) for line in log[2:]]
    assert [line.split(":")[0] for line in log[2:]] == ["epoch 1/3", "epoch 2/3", "epoch 3/3"]
    assert 0 < losses[2] < losses[1] < losses[0]  # each pass over the transitions lowers the forward loss
    # pinned (torch 2.13): any change of what the recipe renders, which houses or seeds it draws, or
    # how it trains (the batch, the loss it logs) moves these by more than 1e-4
    assert losses == pytest.approx([84.7333, 45.8926, 28.2697], rel=1e-4)
    # (torch.save names its records after the file, so each run writes a file of the same name)
    assert train_reference(tmp_path / "b" / "c" / "a.pt", episodes=2, steps=130, epochs=3, seed=3) == digest
    assert train_reference(tmp_path / "c" / "a.pt", episodes=2, steps=130, epochs=3, seed=4) != digest
    text = (tmp_path / "a.json").read_text()
    assert text.startswith('{\n "version": "surprisal-ref-v1",\n') and text.endswith("}\n")
    manifest = json.loads(text)
    assert manifest == {"version": "surprisal-ref-v1", "sha256": digest, "features_seed": 1234,
                        "recipe": {"episodes": 2, "steps": 130, "epochs": 3, "seed": 3, "agent": "uniform random",
                                   "houses": "train/00..train/01", "resolution": 84,
                                   "optimizer": "Adam lr 1e-3 batch 256"},
                        "command": "python benchmark/reference_surprisal.py"}
    import inspect

    from ex2_gym.metrics.surprisal import REFERENCE_PATH, REFERENCE_RECIPE

    shipped = json.loads(REFERENCE_PATH.with_suffix(".json").read_text())["recipe"]  # the recipe is the shipped one
    assert REFERENCE_RECIPE == {k: shipped[k] for k in ("episodes", "steps", "epochs", "seed")}
    assert set(inspect.signature(train_reference).parameters) == {"out", *REFERENCE_RECIPE}
    model = ReferenceSurprisal(tmp_path / "a.pt", digest)
    frames = np.random.default_rng(0).integers(0, 256, (4, 8, 84, 84), dtype=np.uint8)
    assert model.score(frames, np.array([0, 1, 2])).shape == (3,)
    with pytest.raises(ReferenceModelError, match="does not match"):
        ReferenceSurprisal(tmp_path / "c" / "a.pt", digest)


def test_compare_shows_objects_in_percent_and_whole_messages(tmp_path, capsys):
    """The objects column is a share shown in % (a paired difference of 0.05 and its interval
    read 5.00); a bad file's message is one whole line naming the file, the problem and the fix."""
    from ex2_gym.evaluation.compare import compare_table, main

    def results(name: str, objects: list[float]) -> dict:
        per = [{"episode": f"e{k}", "area": 1.0, "objects": o, "explore_surprisal": None, "surprisal": None}
               for k, o in enumerate(objects)]
        return {"format": "ex2-nav-results", "version": 4, "name": name, "agent": {"spec": name},
                "episode_set": {"name": "s", "checksum": "c"}, "steps": 1000, "reference": "r", "per_episode": per}

    # differences 0.1 and 0.0: mean 0.05, s = 0.1 / √2, half-width t(0.975, 1) s / √2 = 12.706 · 0.05
    row = compare_table([results("a", [0.6, 0.5])], [results("b", [0.5, 0.5])]).splitlines()[2]
    assert row == f"| a | b | +0.00 ± 0.00 (0/2) | +5.00 ± {100 * 12.7062047 * 0.05:.2f} (1/2) | – | – |"
    good = tmp_path / "good.json"
    good.write_text(json.dumps(results("b", [0.5])))
    fix = "; pass a results.json that ex2-bench wrote, or a file of benchmark/results/"
    for name, doc, said in (
            ("name.json", results("b", [0.5]) | {"name": 7}, "field 'name' must be a string and 'version' an integer "
             f"(they are 7 and 4){fix}"),
            ("list.json", [1], "not an 'ex2-nav-results' file with 'per_episode'; pass a results.json of ex2-bench or "
             "a file of benchmark/results/")):
        (tmp_path / name).write_text(json.dumps(doc))
        with pytest.raises(SystemExit):
            main([str(tmp_path / name), "--against", str(good)])
        assert capsys.readouterr().err == f"ex2-bench compare: error: {tmp_path / name}: {said}\n"


def test_compare_command_line(tmp_path, capsys, monkeypatch):
    """``ex2-bench compare``'s interface: its usage and help name both arguments and the
    module's summary; --against is required; with no argv it reads the command line; its output
    opens with the line that says what a cell is."""
    from ex2_gym.evaluation import compare

    with pytest.raises(SystemExit) as stop:
        compare.main(["--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert stop.value.code == 0
    assert help_text.startswith("usage: ex2-bench compare [-h] --against RESULTS.json RESULTS.json [RESULTS.json ...]")
    assert " ".join(compare.__doc__.split("\n\n")[0].split()) in help_text
    assert "RESULTS.json results files of the runs to compare" in help_text
    assert "--against RESULTS.json a run to compare each with (repeatable), e.g. the random agent's" in help_text
    with pytest.raises(SystemExit) as stop:
        compare.main(["a.json"])
    assert stop.value.code == 2 and "the following arguments are required: --against" in capsys.readouterr().err
    doc = {"format": "ex2-nav-results", "version": 4, "name": "a", "agent": {"spec": "a"}, "steps": 10,
           "episode_set": {"name": "s"}, "reference": "r", "per_episode": [{"episode": "e0", "area": 1.0}]}
    (tmp_path / "a.json").write_text(json.dumps(doc))
    (tmp_path / "b.json").write_text(json.dumps(doc | {"name": "b"}))
    monkeypatch.setattr(sys, "argv", ["ex2-bench-compare", str(tmp_path / "a.json"), "--against",
                                      str(tmp_path / "b.json")])
    assert compare.main() == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ("Paired by episode: mean difference ± 95 % interval (episodes where the run scored higher / "
                      "episodes paired).")
    assert out[1] == "" and out[4] == "| a | b | +0.00 (0/1) | – | – | – |"
