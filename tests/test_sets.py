"""Episode sets: the shipped sets, their checksums, and how subsets are drawn."""

from __future__ import annotations

import json

import pytest

from ex2_gym.evaluation.episodes import SETS_DIR, EpisodeSetError, load_episode_set


def test_standard_episode_sets_have_the_papers_counts_and_checksums():
    doc, episodes = load_episode_set("test")
    assert len(episodes) == 1008 and doc["steps"] == 1000
    assert {e.scene for e in episodes} == {f"test/{i:02d}" for i in range(18)}
    assert len(load_episode_set("val")[1]) == 88
    assert 1 <= len(load_episode_set("mini")[1]) <= 10


def test_an_edited_episode_set_is_refused(tmp_path):
    from ex2_gym.evaluation.episodes import SETS_DIR

    doc = json.loads((SETS_DIR / "mini.json").read_text())
    doc["episodes"][0]["start"][0] += 0.5
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(EpisodeSetError, match="checksum mismatch"):
        load_episode_set(str(path))
    with pytest.raises(EpisodeSetError, match="shipped sets are test, val, mini, test-216"):
        load_episode_set("huge")


def test_the_set_checksum_covers_every_field_that_changes_results(tmp_path):
    doc = json.loads((SETS_DIR / "mini.json").read_text())
    for edit in ({"steps": 500}, {"name": "mini2"}, {"generator": "procedural-v9"}, {"seed": 1},
                 {"scene_format": "obj"}, {"scene_options": {"up": "y"}}):
        path = tmp_path / "set.json"
        path.write_text(json.dumps(doc | edit))
        with pytest.raises(EpisodeSetError, match="checksum mismatch"):
            load_episode_set(str(path))


def test_episode_subsets_are_spread_over_houses():
    from ex2_gym.evaluation.cli import round_robin

    _, episodes = load_episode_set("test")
    first = round_robin(episodes)[:36]
    scenes = [e.scene for e in first]
    assert all(scenes.count(f"test/{i:02d}") == 2 for i in range(18))
