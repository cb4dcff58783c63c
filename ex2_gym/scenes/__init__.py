"""Scene sources and the on-disk scene cache.

``load_scene(name)`` accepts a procedural house name (``"test/07"``) or the path of an
``.ex2scene`` file. Procedural houses are built on first use and cached under
:func:`cache_dir` (``$EX2_GYM_CACHE``, else ``$XDG_CACHE_HOME/ex2_gym``, else
``~/.cache/ex2_gym``), in a folder named after the generator version so that a new generator
never reads stale houses.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from ex2_gym.scenes.procedural import (
    GENERATOR_VERSION,
    SPLITS,
    generate_house,
    house_name,
    parse_house_name,
)
from ex2_gym.scenes.scene import Instance, NavigableMap, Room, Scene, SceneFileError

__all__ = ["SPLITS", "Instance", "NavigableMap", "Room", "Scene", "SceneFileError",
           "cache_dir", "house_names", "load_scene", "resolve_scene_names"]

SCENE_SUFFIX = ".ex2scene"


def cache_dir() -> Path:
    """The scene cache folder (see the module docstring)."""
    if os.environ.get("EX2_GYM_CACHE"):
        return Path(os.environ["EX2_GYM_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ex2_gym"


def house_names(split: str) -> tuple[str, ...]:
    """The procedural houses of a split, e.g. ``("test/00", ..., "test/17")``."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    return tuple(house_name(split, i) for i in range(SPLITS[split]))


def resolve_scene_names(scene: str) -> tuple[str, ...]:
    """A split name expands to its houses; a house name or a scene file stands for itself."""
    if scene in SPLITS:
        return house_names(scene)
    if scene.endswith(SCENE_SUFFIX) or (os.sep in scene and Path(scene).exists()):
        return (scene,)
    parse_house_name(scene)  # raises a ValueError listing what is allowed
    return (scene,)


def _cache_path(name: str) -> Path:
    split, index = parse_house_name(name)
    return cache_dir() / "scenes" / f"procedural-v{GENERATOR_VERSION}" / split / f"{index:02d}{SCENE_SUFFIX}"


@lru_cache(maxsize=16)
def load_scene(name: str) -> Scene:
    """Load a scene by procedural house name or ``.ex2scene`` path (building and caching
    procedural houses on first use)."""
    if name.endswith(SCENE_SUFFIX):
        return Scene.load(name)
    path = _cache_path(name)
    if path.exists():
        return Scene.load(path)
    scene = generate_house(*parse_house_name(name))
    scene.save(path)
    return scene
