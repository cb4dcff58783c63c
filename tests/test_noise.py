"""The noisy setting (``ex2_gym.sim.noise``, issue 46): actuation, depth and pose noise, seeded
from the episode, so noisy runs are deterministic and their submissions replay exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest


def _walk(noise: str | None, seed: int = 3, steps: int = 120):
    import gymnasium as gym

    import ex2_gym  # noqa: F401

    env = gym.make("ExploreExplain-v0", scene="test/00", noise=noise, width=32, height=32)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(int(rng.choice(3, p=[0.6, 0.2, 0.2])))
        out.append((info["pose"].copy(), info["true_pose"].copy(), obs["depth"].copy(), info["noise"]))
    return out


def test_noise_is_off_by_default_and_seeded_from_the_episode():
    plain, off = _walk(None), _walk("none")
    assert all(np.array_equal(a[0], a[1]) and a[3] == "none" for a in plain)  # the agent's pose is the true one
    assert all(np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2]) for a, b in zip(plain, off))
    noisy, again, other = _walk("locobot"), _walk("locobot"), _walk("locobot", seed=4)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
               for a, b in zip(noisy, again))
    assert not all(np.array_equal(a[1], b[1]) for a, b in zip(noisy, other))
    assert noisy[-1][3] == "locobot"
    drift = [float(np.linalg.norm(p[:2] - t[:2])) for p, t, *_ in noisy]
    assert drift[-1] > 0.1 and drift[-1] > drift[5]  # dead reckoning drifts from the true pose
    assert not np.array_equal(noisy[-1][1], plain[-1][1])  # the actuation moved the body otherwise
    import gymnasium as gym

    with pytest.raises(ValueError, match="noise='gaussian': expected one of none, locobot"):
        gym.make("ExploreExplain-v0", noise="gaussian")


def test_the_actuation_model_is_pyrobots_locobot_ilqr():
    """Sample means of many draws sit on PyRobot's means (forward: 0.014 m along, 0.009 m across,
    0.008 rad; a left turn: 0.023 rad more turn, a right turn as much more to the right), every
    draw within 3 standard deviations, and a step never shrinks below 5 % of itself."""
    from ex2_gym.sim.noise import FORWARD_ERROR, PRESETS, TURN_ERROR

    model, rng = PRESETS["locobot"], np.random.default_rng(0)
    forward = np.array([model.motion_error(rng, True, 0.25, 0.0) for _ in range(4000)])
    left = np.array([model.motion_error(rng, False, 0.25, math.radians(15)) for _ in range(4000)])
    right = np.array([model.motion_error(rng, False, 0.25, -math.radians(15)) for _ in range(4000)])
    for draws, table in ((forward, FORWARD_ERROR), (left, TURN_ERROR)):
        for k, (mean, var) in enumerate(table):
            std = math.sqrt(var)
            assert abs(draws[:, k].mean() - mean) < 0.1 * std + 4 * std / math.sqrt(len(draws)), (k, mean)
            assert draws[:, k].min() >= mean - 3 * std - 1e-12 and draws[:, k].max() <= mean + 3 * std + 1e-12
    assert right[:, 2].mean() == pytest.approx(-left[:, 2].mean(), abs=0.01)
    assert (0.25 + forward[:, 0]).min() >= 0.05 * 0.25
    assert model.motion_error(rng, True, 0.25, 0.0) != (0.0, 0.0, 0.0)
    assert PRESETS["none"].motion_error(rng, True, 0.25, 0.0) == (0.0, 0.0, 0.0)


def test_depth_noise_grows_with_distance_and_keeps_the_range_end():
    """σ_z = 0.0012 + 0.0019 (z − 0.4)² m: about 1.4 cm at 3 m, 7 cm at 6.5 m; pixels at the
    10 m end of the range stay there."""
    from ex2_gym.sim.noise import PRESETS

    rng = np.random.default_rng(1)
    for z in (3.0, 6.5):
        depth = np.full((200, 200, 1), z / 10, dtype=np.float32)
        noisy = PRESETS["locobot"].noisy_depth(rng, depth) * 10
        assert noisy.std() == pytest.approx(0.0012 + 0.0019 * (z - 0.4) ** 2, rel=0.1)
        assert abs(noisy.mean() - z) < 0.01
    far = np.ones((10, 10, 1), dtype=np.float32)
    assert np.array_equal(PRESETS["locobot"].noisy_depth(rng, far), far)


def test_a_noisy_run_is_its_own_track_and_replays_to_its_records(tmp_path):
    from ex2_gym.evaluation.cli import main as bench

    common = ["--agent", "baselines.frontier", "--split", "mini", "--episodes", "1", "--noise", "locobot"]
    assert bench([*common, "--out", str(tmp_path / "a")]) == 0
    assert bench([*common, "--out", str(tmp_path / "b")]) == 0
    a = {p.name: p.read_bytes() for p in (tmp_path / "a" / "records").glob("*.json")}
    assert a == {p.name: p.read_bytes() for p in (tmp_path / "b" / "records").glob("*.json")}
    import json

    results = json.loads((tmp_path / "a" / "results.json").read_text())
    assert (results["track"], results["name"], results["noise"]) == ("noisy", "frontier-noisy", "locobot")
    assert bench(["submit", str(tmp_path / "a"), "-o", str(tmp_path / "a.ex2sub"), "--partial"]) == 0
    assert bench(["score", str(tmp_path / "a.ex2sub"), "--out", str(tmp_path / "replay")]) == 0
    assert a == {p.name: p.read_bytes() for p in (tmp_path / "replay" / "records").glob("*.json")}
    with pytest.raises(SystemExit):  # a run folder of the noise-free setting does not resume under noise
        bench(["--agent", "baselines.frontier", "--split", "mini", "--episodes", "1", "--out", str(tmp_path / "a")])
