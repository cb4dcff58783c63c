"""House captions: what they say is in view, they vary, they are deterministic."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import ex2_gym  # noqa: F401
from baselines.captioners.house_captions import (
    GENERATOR_VERSION,
    KIND_WORDS,
    ROOM_WORDS,
    colour_word,
    kind_of,
    mentioned_kinds,
    references,
    view_facts,
)


@pytest.fixture(scope="module")
def env():
    return gym.make("ExploreExplain-v0", scene="train", width=96, height=96,
                    sensors=("rgb", "depth", "semantic", "instance"), max_episode_steps=None)


def _view(env, house, seed, steps):
    obs, _ = env.reset(seed=seed, options={"scene": house})
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, *_ = env.step(int(rng.integers(3)))
    return obs, env.unwrapped.sim.scene


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(house=st.integers(0, 60), seed=st.integers(0, 10_000), steps=st.integers(0, 60), ref_seed=st.integers(0, 99))
@example(house=38, seed=148, steps=0, ref_seed=10)  # "kitchen cabinet" in a living room
def test_every_object_a_reference_names_is_in_view(env, house, seed, steps, ref_seed):
    obs, scene = _view(env, f"train/{house:02d}", seed, steps)
    facts = view_facts(obs["rgb"], obs["depth"], obs["semantic"], obs["instance"], scene)
    in_view = {t.kind for t in facts.things}
    refs = references(facts, ref_seed)
    assert len(refs) >= 5 and len(set(refs)) == len(refs)
    assert refs == references(facts, ref_seed)  # deterministic in the seed
    for ref in refs:
        for kinds in mentioned_kinds(ref):
            assert kinds & in_view, (ref, kinds, in_view)
        # a room word inside an object's name ("kitchen cabinet") names the object, not the room
        text = f" {ref}"
        for name in sorted({w for ws in KIND_WORDS.values() for w in ws}, key=len, reverse=True):
            text = text.replace(f" {name}", " ")
        rooms = [w for ws in ROOM_WORDS.values() for w in ws if f" {w}" in text]
        assert not rooms or (facts.room is not None and any(w in ROOM_WORDS[facts.room] for w in rooms)), ref
    # the facts come from the pixels: each kind covers at least 0.5 % of the view
    for thing in facts.things:
        assert thing.fraction >= 0.005 and thing.kind in KIND_WORDS


def test_the_room_is_the_one_most_pixels_belong_to(env):
    obs, scene = _view(env, "train/05", 3, 10)
    rooms = {r.id: r.type for r in scene.rooms}
    owner = {i.id: rooms.get(i.room) for i in scene.instances}
    pixels: dict[str, int] = {}
    for iid, n in zip(*np.unique(obs["instance"], return_counts=True)):
        room = owner.get(int(iid))
        if room in ROOM_WORDS:
            pixels[room] = pixels.get(room, 0) + int(n)
    facts = view_facts(obs["rgb"], obs["depth"], obs["semantic"], obs["instance"], scene)
    assert facts.room == max(pixels, key=pixels.get)


def test_words_come_from_raw_labels_and_colours_from_pixels():
    assert kind_of("chest_of_drawers", "Nightstand") == "chest_of_drawers/nightstand"
    assert kind_of("sofa", "sectional") == "sofa" and kind_of("wall", "wall") is None
    assert "couch" in KIND_WORDS["sofa"] and "tv" in KIND_WORDS["tv_monitor"]
    assert colour_word(np.array([250, 250, 248])) == "white" and colour_word(np.array([20, 20, 22])) == "black"
    assert colour_word(np.array([200, 30, 30])) == "red" and colour_word(np.array([40, 70, 160])) == "blue"


def test_a_stored_view_renders_again_to_the_same_pixels(env):
    from baselines.captioners.dataset import render_view

    env96 = gym.make("ExploreExplain-v0", scene="train/07", width=96, height=96,
                     sensors=("rgb", "depth", "semantic", "instance"))
    obs, info = env96.reset(seed=4)
    for a in (0, 0, 1, 0):
        obs, _, _, _, info = env96.step(a)
    frame = render_view(env96.unwrapped.sim.scene, list(info["pose"]), (96, 96))
    np.testing.assert_array_equal(frame.rgb, obs["rgb"])
    np.testing.assert_array_equal(frame.instance, obs["instance"])


def test_the_dataset_file_is_checked(tmp_path):
    import gzip
    import json

    from baselines.captioners.dataset import DatasetError, build, load, write

    doc = build(("val",), houses=1, progress=False, agents=("baselines.random", "baselines.controls:bump"))
    assert len(doc["splits"]["val"]) == 2 * 40 and {v["agent"] for v in doc["splits"]["val"]} == {"random", "bump"}
    path = tmp_path / "d.json.gz"
    write(doc, path)
    assert load(path)["checksum"] == doc["checksum"]
    again = build(("val",), houses=1, progress=False, agents=("baselines.random", "baselines.controls:bump"))
    assert again["checksum"] == doc["checksum"]  # deterministic
    edited = json.loads(gzip.decompress(path.read_bytes()))
    edited["splits"]["val"][0]["references"][0] = "a cat"
    path.write_bytes(gzip.compress(json.dumps(edited).encode()))
    with pytest.raises(DatasetError, match=r"checksum mismatch.*ex2-captions build"):
        load(path)
    edited["generator"] = 0
    path.write_bytes(gzip.compress(json.dumps(edited).encode()))
    with pytest.raises(DatasetError, match="generator version 0"):
        load(path)


@pytest.mark.parametrize("edit, message", [
    (lambda v: v.update(pose=[0.0, float("nan"), 0.0]), r"'splits\.val\[0\]\.pose\[1\]' is nan; expected a finite"),
    (lambda v: v.update(house="test/99"), r"'splits\.val\[0\]\.house' is 'test/99': expected a procedural house"),
    (lambda v: v.update(references=[]), r"'splits\.val\[0\]\.references' .*expected a non-empty list"),
    (lambda v: v["references"].append("a chair \ud800"), r"'splits\.val\[0\]\.references\[1\]' .*lone surrogate"),
    (lambda v: v.update(room="a \udfff"), r"'splits\.val\[0\]' holds a lone surrogate"),
])
def test_a_dataset_with_a_valid_checksum_is_still_checked(tmp_path, edit, message):
    """A file whose checksum was recomputed after an edit is read field by field like any input."""
    import gzip
    import json

    from baselines.captioners.dataset import DatasetError, checksum, load

    view = {"house": "val/00", "pose": [1.0, 2.0, 0.5], "agent": "random", "room": "kitchen", "kinds": ["chair"],
            "references": ["a kitchen with a chair"]}
    doc = {"format": "ex2-house-captions", "version": 1, "generator": GENERATOR_VERSION, "splits": {"val": [view]}}
    edit(view)
    doc["checksum"] = checksum(doc)
    path = tmp_path / "d.json.gz"
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(DatasetError, match=message) as info:
        load(path)
    assert str(path) in str(info.value) and "ex2-captions build" in str(info.value)


def test_a_damaged_or_deep_dataset_file_is_one_line(tmp_path):
    import gzip

    from baselines.captioners.dataset import DatasetError, load

    path = tmp_path / "d.json.gz"
    data = bytearray(gzip.compress(b'{"format": "ex2-house-captions", "splits": {}}' * 50))
    data[30] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="not a readable gzip file"):
        load(path)
    path.write_bytes(gzip.compress(b"[" * 100_000 + b"]" * 100_000))
    with pytest.raises(DatasetError, match="nested too deeply"):
        load(path)


def test_a_reference_list_names_each_of_its_objects():
    """The reference check reads every object of a list, the one before a comma too (the
    first object of "a chair, a sofa and a bed" was never checked: issue 43)."""
    from baselines.captioners.house_captions import mentioned_kinds

    kinds = mentioned_kinds("A chair, a sofa and a bed.")
    assert len(kinds) == 3 and "chair" in kinds[0] and kinds[1] == {"sofa"} and kinds[2] == {"bed"}
