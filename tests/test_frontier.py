"""The frontier planner (``baselines.frontier``): its map from depth, its plan, its recovery
from collisions, and that it explores."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.frontier import CELL, FORWARD, FREE, LEFT, OCCUPIED, RIGHT, SCAN_STEPS, UNKNOWN, FrontierAgent


def _wall_depth(distance: float, h: int = 64, w: int = 64, hfov: float = 90.0) -> np.ndarray:
    """Planar depth (normalised by 10 m) of a camera 1.25 m high facing a wall ``distance`` ahead
    on an endless floor: the rows that look down hit the floor first."""
    fx = (w / 2) / math.tan(math.radians(hfov) / 2)
    up = (h / 2 - np.arange(h) - 0.5) / fx
    z_floor = np.where(up < 0, 1.25 / np.maximum(-up, 1e-9), np.inf)
    z = np.minimum(z_floor, distance)
    return (np.minimum(z, 10.0) / 10.0)[:, None].repeat(w, 1)[..., None].astype(np.float32)


def test_depth_back_projects_to_the_wall_ahead_with_free_floor_before_it():
    agent = FrontierAgent()
    agent.reset(0)
    pose = np.array([2.0, -1.0, math.pi / 2])  # facing +y
    agent.observe(_wall_depth(3.0), pose)
    g = agent.grid

    def at(x: float, y: float) -> int:
        i, j = int((x - agent.origin[0]) / CELL), int((y - agent.origin[1]) / CELL)
        return int(g[i, j])

    assert at(2.0, -1.0 + 3.05) == OCCUPIED  # the wall, 3 m ahead
    assert at(2.0, -1.0 + 1.5) == FREE and at(2.5, -1.0 + 2.0) == FREE  # floor in the frustum
    assert at(2.0, -1.0 - 1.0) == UNKNOWN  # behind the camera
    assert at(2.0, -1.0 + 4.0) == UNKNOWN  # beyond the wall
    assert at(2.0 + 2.9, -1.0 + 1.0) == UNKNOWN  # outside the 90° field of view


def test_after_its_scan_it_plans_to_the_edge_of_what_it_saw_and_marks_what_it_bumps_into():
    agent = FrontierAgent()
    agent.reset(0)
    obs = {"depth": _wall_depth(8.0), "rgb": np.zeros((64, 64, 3), np.uint8)}  # open floor all round
    actions = []
    for k in range(SCAN_STEPS):
        actions.append(agent.act(obs, {"pose": np.array([0.0, 0.0, k * math.radians(15)]), "collision": False}))
    assert actions == [LEFT] * SCAN_STEPS  # the first 360° scan
    pose = np.array([0.0, 0.0, 0.0])
    path = agent.plan(pose)
    end = agent.origin + (path[-1] + 0.5) * CELL
    assert 4.0 < float(np.hypot(*end)) < 5.2  # the frontier: where the mapped floor ends (5 m range)
    before = int((agent.grid == OCCUPIED).sum())
    agent._previous = FORWARD
    agent.act(obs, {"pose": pose, "collision": True})
    assert int((agent.grid == OCCUPIED).sum()) == before + 1  # the cell the body ran into


def test_a_path_turns_toward_its_waypoint():
    agent = FrontierAgent()
    path_left = np.array([[50, 50], [50, 51], [50, 52], [50, 53], [50, 54]])
    agent.origin = np.zeros(2)
    pose = np.array([5.05, 5.05, 0.0])  # facing +x; the path runs along +y (to the left)
    assert agent._toward(pose, path_left) == LEFT
    assert agent._toward(pose, path_left[:, ::-1]) == FORWARD
    assert agent._toward(np.array([5.05, 5.05, math.pi / 2]), path_left[:, ::-1]) == RIGHT


def _boxed_in(recovery: str) -> tuple[FrontierAgent, dict, dict]:
    """An agent after its scan inside a 1 m box (walls 0.5 m away all round): no frontier."""
    agent = FrontierAgent(recovery=recovery)
    agent.reset(0)
    obs = {"depth": _wall_depth(0.5), "rgb": np.zeros((64, 64, 3), np.uint8)}
    for k in range(SCAN_STEPS):
        agent.act(obs, {"pose": np.array([0.0, 0.0, k * math.radians(15)]), "collision": False})
    info = {"pose": np.array([0.0, 0.0, 0.0]), "collision": False}
    assert len(agent.plan(info["pose"])) == 0
    return agent, obs, info


def test_with_no_frontier_left_it_recovers_by_the_bump_rule_or_by_forgetting_its_map():
    agent, obs, info = _boxed_in("bump")
    assert agent.act(obs, info) == FORWARD  # the bump rule: forward until a collision
    assert (agent.grid == OCCUPIED).any()  # the map is kept

    agent, obs, info = _boxed_in("reset")
    assert agent.act(obs, info) == LEFT and agent.grid.size == 0  # the map forgotten ...
    actions = [agent.act(obs, info) for _ in range(SCAN_STEPS - 1)]
    assert actions == [LEFT] * (SCAN_STEPS - 1)  # ... and a new 360° scan
    assert (agent.grid == OCCUPIED).any()  # a fresh map, of what that scan saw


def test_bad_camera_arguments_are_refused():
    with pytest.raises(ValueError, match="hfov=0"):
        FrontierAgent(hfov=0)
    with pytest.raises(ValueError, match="body_radius"):
        FrontierAgent(body_radius=-1)
    with pytest.raises(ValueError, match=r"recovery='rest'.*bump, reset"):
        FrontierAgent(recovery="rest")


@pytest.mark.slow
def test_it_explores_more_than_random_and_is_deterministic(tmp_path):
    """Two full val episodes in the bench: the planner sees more floor than the random agent in
    each, and the same seed gives the same actions."""
    import json

    from ex2_gym.evaluation import run as bench_run
    from ex2_gym.evaluation.episodes import draw_episode_set, load_episode_set
    from ex2_gym.evaluation.records import read_record, record_path

    path = tmp_path / "two.json"
    path.write_text(json.dumps(draw_episode_set("two", "val", per_house=1, houses=2, seed=4, steps=1000)))
    episodes = load_episode_set(str(path))[1]
    records = {}
    for spec in ("baselines.frontier", "baselines.random", "baselines.frontier"):
        out = tmp_path / f"{spec}-{len(records)}"
        bench_run._init_worker(bench_run.RunSpec(spec, steps=1000))
        for ep in episodes:
            bench_run.run_episode(ep, out)
        records[len(records)] = [read_record(record_path(out, ep.id)) for ep in episodes]
    frontier, rnd, again = records[0], records[1], records[2]
    for f, r in zip(frontier, rnd):
        assert f["area_seen"][-1] > r["area_seen"][-1]
    assert [r["actions"] for r in frontier] == [r["actions"] for r in again]
