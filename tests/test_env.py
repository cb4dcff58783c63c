from __future__ import annotations

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ex2_gym
from ex2_gym.env import ExploreExplainEnv
from ex2_gym.wrappers import paper_preprocessing

SCENE = "test/03"


def make(**kwargs):
    return gym.make("ExploreExplain-v0", scene=SCENE, **kwargs)


def test_import_registers_and_stays_light():
    import subprocess
    import sys

    code = ("import sys, gymnasium, ex2_gym; "
            "assert 'ExploreExplain-v0' in gymnasium.registry; "
            "print(sorted(m for m in ('torch', 'open3d', 'stable_baselines3') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    env = gym.make("ex2_gym:ExploreExplain-v0", scene=SCENE, width=16, height=16)
    assert env.spec.max_episode_steps == 1000
    env.reset(seed=0)


def test_gymnasium_check_env_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    env = make(render_mode="rgb_array", sensors=("rgb", "depth", "semantic")).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


def test_sb3_check_env_on_the_wrapped_env():
    from stable_baselines3.common.env_checker import check_env

    env = paper_preprocessing(make())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    assert env.observation_space.shape == (8, 84, 84)


def test_reset_step_render_and_info_spec():
    env = make(render_mode="rgb_array", sensors=("rgb", "depth", "semantic", "instance"))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(0)
    assert reward == 0.0 and not terminated and not truncated
    assert info["scene"] == SCENE and info["step"] == 5
    assert info["pose"].shape == (3,) and info["pose"].dtype == np.float32
    assert isinstance(info["collision"], bool)
    assert info["area_seen"] > 0 and 0 <= info["mean_depth"] <= 1
    k = info["visible_ids"].shape[0]
    assert info["visible_fractions"].shape == (k,) and info["visible_categories"].shape == (k,)
    n = min(info["num_visible"], k)
    fr = info["visible_fractions"]
    assert np.all(np.diff(fr[:n]) <= 0) and np.all(fr[n:] == 0)
    # the fractions are the instance mask's
    mask = obs["instance"]
    np.testing.assert_allclose(fr[0], (mask == info["visible_ids"][0]).mean(), rtol=1e-6)
    np.testing.assert_allclose(info["category_fractions"].sum(), (mask > 0).mean(), rtol=1e-5)
    assert np.array_equal(obs["semantic"][mask == info["visible_ids"][0]],
                          np.full((mask == info["visible_ids"][0]).sum(), info["visible_categories"][0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (128, 4 * 128, 3)


def test_truncates_after_1000_steps():
    env = make(width=16, height=16)
    env.reset(seed=1)
    for t in range(1000):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 999)


def test_coverage_reward_is_new_area():
    env = make(reward="coverage")
    _, info = env.reset(seed=2)
    total = info["area_seen"]
    for _ in range(30):
        _, r, *_, info = env.step(1)
        total += r
        assert r == pytest.approx(info["new_area"])
    assert total == pytest.approx(info["area_seen"])


def test_same_seed_gives_identical_observations_and_infos():
    a, b = make(sensors=("rgb", "depth", "semantic")), make(sensors=("rgb", "depth", "semantic"))
    oa, ia = a.reset(seed=11)
    ob, ib = b.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(200):
        for key in oa:
            assert oa[key].tobytes() == ob[key].tobytes()
        for key in ia:
            assert np.array_equal(ia[key], ib[key]), key
        act = int(rng.integers(3))
        oa, _, _, _, ia = a.step(act)
        ob, _, _, _, ib = b.step(act)


def test_split_scene_draws_houses_and_options_fix_them():
    env = gym.make("ExploreExplain-v0", scene="val", width=16, height=16)
    names = {env.reset(seed=s)[1]["scene"] for s in range(6)}
    assert len(names) > 1 and all(n.startswith("val/") for n in names)
    unwrapped = env.unwrapped
    _, info = env.reset(seed=0, options={"scene": "val/02"})
    x, y, yaw = info["pose"]
    _, info = env.reset(options={"scene": "val/02", "start_pose": (float(x), float(y), 0.5)})
    assert info["scene"] == "val/02"
    np.testing.assert_allclose(info["pose"], [x, y, 0.5], atol=1e-6)
    assert isinstance(unwrapped, ExploreExplainEnv)


def test_pickling_keeps_the_state():
    env = make()
    env.reset(seed=4)
    env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(2)
    b = clone.step(2)
    assert a[0]["rgb"].tobytes() == b[0]["rgb"].tobytes()
    np.testing.assert_array_equal(a[4]["pose"], b[4]["pose"])


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_envs(vector):
    fns = [lambda: gym.make("ExploreExplain-v0", scene=SCENE, width=32, height=32)] * 2
    cls = gym.vector.SyncVectorEnv if vector == "sync" else gym.vector.AsyncVectorEnv
    envs = cls(fns)
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs["rgb"].shape == (2, 32, 32, 3)
        obs, r, term, trunc, info = envs.step(np.array([0, 1]))
        assert info["visible_fractions"].shape == (2, 32)
        assert info["pose"].shape == (2, 3)
        assert info["category_fractions"].shape == (2, 42)
    finally:
        envs.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scene": "test/99"}, "unknown procedural house 'test/99'"),
        ({"scene": "mansion"}, "expected one of train/00"),
        ({"width": 0}, "width=0: expected an integer number of pixels in 8..2048"),
        ({"height": 12.5}, "height=12.5"),
        ({"hfov": 180}, "hfov=180"),
        ({"hfov": float("nan")}, "hfov=nan"),
        ({"sensors": ("rgb", "lidar")}, "sensors="),
        ({"reward": "curiosity"}, "reward='curiosity'"),
        ({"render_mode": "human"}, "render_mode='human'"),
    ],
)
def test_bad_arguments_name_the_value_and_what_is_allowed(kwargs, match):
    args = {"scene": SCENE, **kwargs}
    with pytest.raises(ValueError, match=match):
        ExploreExplainEnv(**args)


def test_bad_actions_and_options():
    env = make()
    env.reset(seed=0)
    for bad in (3, -1, 1.5, "forward"):
        with pytest.raises(ValueError, match=r"not in Discrete\(3\)"):
            env.unwrapped.step(bad)
    with pytest.raises(ValueError, match="allowed keys are 'scene', 'start_pose'"):
        env.reset(options={"pose": (0, 0, 0)})
    with pytest.raises(ValueError, match="not navigable"):
        env.reset(options={"start_pose": (-50.0, -50.0, 0.0)})
    with pytest.raises(ValueError, match="start_pose"):
        env.reset(options={"start_pose": (1.0, float("nan"), 0.0)})


def test_corrupt_scene_file_is_a_clear_error(tmp_path):
    from ex2_gym.scenes import SceneFileError

    bad = tmp_path / "broken.ex2scene"
    bad.write_bytes(b"PK\x03\x04 garbage")
    env = gym.make("ExploreExplain-v0", scene=str(bad))
    with pytest.raises(SceneFileError, match=r"broken\.ex2scene"):
        env.reset(seed=0)


def test_wrapper_channels_are_gray_and_depth_oldest_first():
    env = paper_preprocessing(make())
    obs, _ = env.reset(seed=5)
    assert obs.dtype == np.uint8 and obs.shape == (8, 84, 84)
    for k in range(3):  # at reset, the first frame fills the stack
        np.testing.assert_array_equal(obs[2 * k:2 * k + 2], obs[6:8])
    raw = env.unwrapped._frame
    expected_depth = raw.depth[..., 0].mean() * 255
    assert abs(float(obs[7].mean()) - expected_depth) < 2.0
    gray = raw.rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    assert abs(float(obs[6].mean()) - gray.mean()) < 2.0
    obs2, *_ = env.step(1)
    np.testing.assert_array_equal(obs2[4:6], obs[6:8])


def test_wrapper_needs_rgb_and_depth():
    with pytest.raises(ValueError, match="sensors=\\('rgb', 'depth'\\)"):
        paper_preprocessing(make(sensors=("semantic",)))


def test_package_version():
    assert ex2_gym.__version__


def test_agent_frame_stack_matches_the_wrappers():
    from ex2_gym.wrappers import FrameStack

    wrapped = paper_preprocessing(make())
    raw = make()
    w_obs, _ = wrapped.reset(seed=9)
    r_obs, _ = raw.reset(seed=9)
    stack = FrameStack(128, 128)
    np.testing.assert_array_equal(stack.reset(r_obs), w_obs)
    for a in (0, 1, 0, 2, 0):
        w_obs, *_ = wrapped.step(a)
        r_obs, *_ = raw.step(a)
        np.testing.assert_array_equal(stack.step(r_obs), w_obs)


@pytest.mark.parametrize(("modality", "channels"), [("rgb", 4), ("depth", 4), ("rgbd", 8)])
def test_modalities_keep_the_right_channels(modality, channels):
    full, _ = paper_preprocessing(make()).reset(seed=3)
    obs, _ = paper_preprocessing(make(), modality=modality).reset(seed=3)
    assert obs.shape == (channels, 84, 84)
    keep = {"rgb": [0, 2, 4, 6], "depth": [1, 3, 5, 7], "rgbd": list(range(8))}[modality]
    np.testing.assert_array_equal(obs, full[keep])
    with pytest.raises(ValueError, match="modality='ir'"):
        paper_preprocessing(make(), modality="ir")


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"sensors": "rgb"}, "not one string"),
    ({"speaker_categories": "chair"}, "not one string"),
    ({"hfov": True}, "hfov=True"),
    ({"width": True}, "width=True: expected an integer number of pixels"),
    ({"max_visible": 2.5}, "max_visible=2.5"),
    ({"max_visible": 10**8}, "max_visible=100000000: expected a whole number of instances from 1 to 4096"),
    ({"sensors": []}, r"sensors=\[\]: expected a non-empty subset"),
    ({"speaker_categories": ["spaceship"]}, r"speaker_categories=\['spaceship'\]: unknown mpcat40 category"),
    ({"speaker_categories": [3]}, r"speaker_categories=\[3\]: expected a sequence of mpcat40 names"),
    ({"scene": ""}, "scene='': an empty name"),
    ({"scene": None}, "scene=None: expected a house name"),
    ({"scene": ["test/00", 3]}, "expected a house name"),
    ({"scene": "/no/such/house.glb"}, "no such file or folder"),
    ({"scene": "data/missing.ply"}, "no such file or folder"),
])
def test_unclear_env_arguments_get_named_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("ExploreExplain-v0", **({"scene": "test/00"} | kwargs))


def test_numpy_numbers_are_numbers_to_the_env():
    env = ExploreExplainEnv(scene="test/00", width=np.int64(16), height=np.int32(24), hfov=np.float32(60),
                            max_visible=np.int16(8))
    assert (env.camera.width, env.camera.height, env.max_visible) == (16, 24, 8)
    assert env.camera.hfov == pytest.approx(math.radians(60))


@pytest.mark.parametrize("kwargs", [{"camera_height": 50}, {"forward_step": -1}, {"body_radius": 5},
                                    {"turn_angle": float("nan")}, {"camera_height": 1.6, "body_height": 1.5}])
def test_agent_config_is_validated(kwargs):
    from ex2_gym.sim import AgentConfig

    with pytest.raises(ValueError, match="AgentConfig"):
        AgentConfig(**kwargs)


def test_a_path_object_names_a_scene_like_its_string():
    from pathlib import Path

    env = gym.make("ExploreExplain-v0", scene=Path("test/00"), width=16, height=16)
    _, info = env.reset(seed=0)
    assert info["scene"] == "test/00"
    _, info = env.reset(seed=0, options={"scene": Path("test/01")})
    assert info["scene"] == "test/01"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({}, optional={
    "scene": st.one_of(st.sampled_from(["test/00", "val/01", "", "test/99", "nope", "x.glb", "test"]), st.none(),
                       st.integers(), st.lists(st.sampled_from(["test/00", "train/03", ""]), max_size=2)),
    "width": st.one_of(st.integers(-5, 3000), st.floats(allow_nan=True), st.booleans(), st.none()),
    "height": st.one_of(st.integers(-5, 3000), st.text(max_size=3)),
    "hfov": st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 400), st.booleans()),
    "sensors": st.one_of(st.lists(st.sampled_from(["rgb", "depth", "semantic", "instance", "lidar"]), max_size=5),
                         st.text(max_size=6), st.none()),
    "max_visible": st.one_of(st.integers(-3, 100), st.floats(allow_nan=True)),
    "reward": st.one_of(st.none(), st.sampled_from(["coverage", "curiosity", ""])),
    "speaker_categories": st.one_of(st.lists(st.sampled_from(["chair", "bed", "spaceship"]), max_size=3),
                                    st.text(max_size=5)),
}))
def test_env_arguments_only_raise_documented_errors(kwargs):
    """Whatever the arguments, the env either works or raises a ValueError naming the argument."""
    kwargs.setdefault("width", 16)
    kwargs.setdefault("height", 16)
    try:
        env = ExploreExplainEnv(**kwargs)
    except ValueError as exc:
        assert str(exc)  # a message (each names its argument: see the tests above)
        return
    obs, info = env.reset(seed=0)
    env.step(0)
    assert set(obs) == set(env.observation_space.spaces)


def test_start_pose_and_action_types_are_checked():
    env = gym.make("ExploreExplain-v0", scene="test/00", width=16, height=16)
    env.reset(seed=0)
    for bad in ("123", (1.0, 2.0), ("a", "b", "c")):
        with pytest.raises(ValueError, match="start_pose"):
            env.reset(options={"start_pose": bad})
    with pytest.raises(ValueError, match="is not in Discrete"):
        env.step(True)
