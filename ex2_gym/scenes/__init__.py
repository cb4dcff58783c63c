"""Scene sources and the on-disk scene cache.

``load_scene(name)`` accepts a procedural house name (``"test/07"``), the path of an
``.ex2scene`` file, or a dataset scene (a file or folder of Matterport3D, HM3D, Replica,
ScanNet, ProcTHOR, OBJ or glTF: see ``ex2_gym.scenes.loaders``). Procedural houses are built on
first use and cached under :func:`cache_dir` (``$EX2_GYM_CACHE``, else ``$XDG_CACHE_HOME/ex2_gym``, else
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


def _is_path(scene: str) -> bool:
    return (scene.endswith(SCENE_SUFFIX) or Path(scene).exists()
            or ("#" in scene and Path(scene.rpartition("#")[0]).is_file()))


def resolve_scene_names(scene: str, format: str | None = None) -> tuple[str, ...]:
    """A split name expands to its houses, a dataset folder or ProcTHOR ``.jsonl`` to the scenes
    in it (``ex2_gym.scenes.loaders.find_scenes``); a house name or scene file stands for itself."""
    if scene in SPLITS:
        return house_names(scene)
    if scene.endswith(SCENE_SUFFIX):
        return (scene,)
    if _is_path(scene):
        from ex2_gym.scenes.loaders import SceneLoadError, detect_format, find_scenes, loose_files_hint

        try:
            fmt, _, index = detect_format(scene, format)
            if not (fmt == "procthor" and index is None and ".jsonl" in scene):
                return (scene,)
        except SceneLoadError:
            if not Path(scene).is_dir():
                raise
        names = tuple(find_scenes(scene, format))
        if not names:
            hint = loose_files_hint(scene) or " Or pass format=."
            raise SceneLoadError(f"{scene}: no scenes found below this folder; expected dataset files "
                                 f"(see ex2_gym.scenes.loaders).{hint}")
        return names
    if Path(scene).suffix or scene.startswith(("/", ".", "~")) or "\\" in scene:
        raise SceneFileError(f"scene {scene!r}: no such file or folder (a path, not a procedural house name); check "
                             "the path")
    parse_house_name(scene)  # raises a ValueError listing what is allowed
    return (scene,)


def _cache_path(name: str) -> Path:
    split, index = parse_house_name(name)
    return cache_dir() / "scenes" / f"procedural-v{GENERATOR_VERSION}" / split / f"{index:02d}{SCENE_SUFFIX}"


def load_scene(name: str, format: str | None = None, options: tuple[tuple[str, object], ...] = ()) -> Scene:
    """Load a scene by procedural house name, ``.ex2scene`` path or dataset path (building and
    caching procedural houses and dataset scenes on first use). ``format`` and ``options``
    (items of ``ex2_gym.scenes.loaders.LoadOptions``) apply to dataset scenes. Scenes are kept
    in memory (16 at most); a path's scene is loaded again when a file in its folder changed
    (name, size or modification time), so an edited mesh or ``.mtl`` is not served stale."""
    return _load_scene(name, format, options, _files_stamp(name))


def _files_stamp(name: str) -> tuple[tuple[str, int, int], ...]:
    """Name, size and mtime of the files beside (or in) a path scene; ``()`` for a house name."""
    if not (name.endswith(SCENE_SUFFIX) or _is_path(name)):
        return ()
    path = Path(name.split("#")[0])
    folder = path if path.is_dir() else path.parent
    if not folder.is_dir():
        return ()
    stamp = []
    for f in sorted(folder.rglob("*") if path.is_dir() else folder.iterdir()):
        if f.is_file():
            st = f.stat()
            stamp.append((str(f), st.st_size, st.st_mtime_ns))
    return tuple(stamp)


@lru_cache(maxsize=16)
def _load_scene(name: str, format: str | None, options: tuple[tuple[str, object], ...],
                stamp: tuple[tuple[str, int, int], ...]) -> Scene:
    if name.endswith(SCENE_SUFFIX):
        return Scene.load(name)
    if _is_path(name):
        from ex2_gym.scenes.loaders import LoadOptions, load_dataset_scene

        return load_dataset_scene(name, format, LoadOptions(**dict(options)))[0]  # type: ignore[arg-type]
    path = _cache_path(name)
    if path.exists():
        return Scene.load(path)
    scene = generate_house(*parse_house_name(name))
    scene.save(path)
    return scene


load_scene.cache_clear = _load_scene.cache_clear  # type: ignore[attr-defined]
