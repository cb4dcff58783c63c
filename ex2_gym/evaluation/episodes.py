"""Fixed episode sets: start poses drawn once from a seed, stored with a version and a checksum.

The shipped sets are package data (``ex2_gym/evaluation/sets/<name>.json``, read through
``importlib.resources``, so they are found after a plain ``pip install .``). A set file
(``"format": "ex2-episode-set"``, ``"version": 2``)::

    {"format": "ex2-episode-set", "version": 2, "name": "test", "seed": 2020,
     "generator": "procedural-v1", "steps": 1000, "checksum": "<sha256>",
     "episodes": [{"id": "test/07#03", "scene": "test/07", "start": [x, y, yaw], "seed": 123}]}

``start`` is metres and radians; ``seed`` seeds the agent's ``reset``. The checksum is the
SHA-256 of the canonical JSON (sorted keys, no spaces) of the whole document without its
``checksum`` field: the episodes, and also the name (it names output folders), the steps, the
generator and how the scenes load, so no field can be edited unnoticed. Version 1 files
(checksum over the episodes only) still read.

Sets drawn on dataset scenes (``ex2-scene episodes``) have ``"generator": "datasets-v<loader
version>"`` and record ``scene_format`` and ``scene_options`` (how the scenes were loaded).
Their ``scene`` fields are paths relative to a *scene root* (``"scene_paths": "relative"``),
given at run time (``ex2-bench --scene-root DIR`` or ``EX2_SCENE_ROOT``), so a set drawn on one
machine runs on another (:func:`scene_root`, :func:`scene_location`). (Version 1 dataset sets hold
the paths as they were given.)

``test-216`` is ``test`` cut to its first 12 episodes in each house (the same ids, starts and
seeds), the smallest set Table I is published on.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
from pydantic import Field, field_validator

from ex2_gym.interrupts import MAX_EPISODE_STEPS
from ex2_gym.schema import Document, Finite, NonEmptyStr, Positive, parse_json, validate

EPISODE_SET_FORMAT: Final[str] = "ex2-episode-set"
EPISODE_SET_VERSION: Final[int] = 2
#: What a set's name may be: it names output folders (``bench-runs/<agent>-<set>``).
SET_NAME: Final[re.Pattern[str]] = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}")
#: The shipped sets (the package's own folder; ``benchmark/shipped_sets.py`` regenerates them).
SETS_DIR: Final[Path] = Path(__file__).resolve().parent / "sets"
SCENE_ROOT_ENV: Final[str] = "EX2_SCENE_ROOT"

#: name -> (split, episodes per house, houses (None = all), seed); ``test`` is the paper's
#: 1,008 episodes: 56 start poses in each of the 18 test houses.
STANDARD_SETS: Final[dict[str, tuple[str, int, int | None, int]]] = {
    "test": ("test", 56, None, 2020),
    "val": ("val", 8, None, 2021),
    "mini": ("test", 1, 4, 2022),
}
#: name -> (the standard set it is cut from, episodes kept per house: the first ones).
DERIVED_SETS: Final[dict[str, tuple[str, int]]] = {"test-216": ("test", 12)}
SHIPPED_SETS: Final[tuple[str, ...]] = (*STANDARD_SETS, *DERIVED_SETS)


class EpisodeSetError(ValueError):
    """An episode set that is missing, malformed or edited."""


@dataclass(frozen=True)
class Episode:
    id: str
    scene: str
    start: tuple[float, float, float]
    seed: int


def set_checksum(doc: dict[str, Any]) -> str:
    """The checksum of a version-2 set: SHA-256 of the canonical JSON of ``doc`` without
    ``checksum``."""
    body = {k: v for k, v in doc.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _checksum_v1(episodes: list[dict[str, Any]]) -> str:
    return hashlib.sha256(json.dumps(episodes, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def finish_set(doc: dict[str, Any]) -> dict[str, Any]:
    """``doc`` with its checksum, the keys in file order; its name is checked as readers check it."""
    name = doc.get("name")
    if not isinstance(name, str) or not SET_NAME.fullmatch(name):
        raise EpisodeSetError(f"set name {name!r:.60}: it names output folders, so it must be at most 100 "
                              "letters, digits, '.', '_' and '-'")
    doc = {"format": EPISODE_SET_FORMAT, "version": EPISODE_SET_VERSION, **doc}
    doc["checksum"] = set_checksum(doc)
    episodes = doc.pop("episodes")
    return doc | {"episodes": episodes}


def draw_episode_set(name: str, split: str, per_house: int, houses: int | None, seed: int,
                     steps: int = 1000) -> dict[str, Any]:
    """Draw start poses uniformly from each procedural house's largest navigable region."""
    from ex2_gym.scenes import house_names
    from ex2_gym.scenes.procedural import GENERATOR_VERSION

    return draw_scene_episodes(name, house_names(split)[:houses], per_house, seed, steps,
                               generator=f"procedural-v{GENERATOR_VERSION}")


def draw_scene_episodes(name: str, scenes: Sequence[str], per_scene: int, seed: int, steps: int = 1000,
                        format: str | None = None, scene_options: dict[str, Any] | None = None,
                        generator: str | None = None, scene_root: str | Path | None = None) -> dict[str, Any]:
    """Draw ``per_scene`` start poses in each of ``scenes`` (procedural houses or dataset scenes),
    uniformly over each scene's largest navigable region, from ``seed``.

    Sets of dataset scenes record ``scene_format`` and ``scene_options`` so that ``ex2-bench``
    loads the scenes the same way, and name each scene by its path relative to ``scene_root``
    (default: the deepest folder that holds them all)."""
    from ex2_gym.scenes import load_scene
    from ex2_gym.scenes.loaders.common import LOADER_VERSION
    from ex2_gym.sim import Simulator

    if per_scene < 1 or not scenes:
        raise EpisodeSetError(f"episode set {name!r}: need at least one scene and one episode per scene")
    from ex2_gym.scenes import _is_path

    options = tuple(sorted((scene_options or {}).items()))
    names = list(scenes)
    paths = [_is_path(s) for s in scenes]
    relative = generator is None and all(paths)
    if generator is None and any(paths) and not relative:
        raise EpisodeSetError(f"episode set {name!r}: mixes scene files with house names; draw dataset scenes and "
                              "procedural houses into separate sets")
    if relative:
        names = _relative_names(scenes, scene_root)
    rng = np.random.default_rng(seed)
    episodes = []
    for scene_name, location in zip(names, scenes):
        sim = Simulator(load_scene(str(location), format, options))
        for k in range(per_scene):
            x, y, yaw = sim.sample_start(rng)
            episodes.append({"id": f"{scene_name}#{k:02d}", "scene": scene_name,
                             "start": [round(x, 4), round(y, 4), round(yaw, 6)],
                             "seed": int(rng.integers(2**31 - 1))})
    doc: dict[str, Any] = {"name": name, "seed": seed, "generator": generator or f"datasets-v{LOADER_VERSION}",
                           "steps": steps}
    if generator is None:
        doc |= {"scene_format": format, "scene_options": dict(options)}
    if relative:
        doc["scene_paths"] = "relative"
    return finish_set(doc | {"episodes": episodes})


def _relative_names(scenes: Sequence[str], scene_root: str | Path | None) -> list[str]:
    """Each scene path (``file`` or ``file#k``) relative to ``scene_root`` (default: the
    deepest common folder), with ``/`` separators."""
    parts = [split_index(s) for s in scenes]
    files = [os.path.abspath(f) for f, _ in parts]
    root = os.path.abspath(scene_root) if scene_root is not None else os.path.commonpath(
        [os.path.dirname(f) for f in files])
    out = []
    for scene, file, (_, index) in zip(scenes, files, parts):
        rel = os.path.relpath(file, root)
        if rel == ".." or rel.startswith(".." + os.sep):
            raise EpisodeSetError(f"scene {scene!r} is not inside the scene root {root!r}; pass a --scene-root "
                                  "that holds every scene")
        out.append(Path(rel).as_posix() + index)
    return out


def split_index(scene: str) -> tuple[str, str]:
    """``file#k`` -> (``file``, ``#k``) when ``file`` exists; otherwise (``scene``, "")."""
    head, sep, tail = scene.rpartition("#")
    return (head, sep + tail) if sep and Path(head).is_file() else (scene, "")


def scene_root(doc: dict[str, Any], episodes: Sequence[Episode], given: str | Path | None = None) -> str | None:
    """The absolute scene root of set ``doc`` when its scenes are relative (``given``, else
    ``$EX2_SCENE_ROOT``), checked to hold the set's first scene; ``None`` for other sets."""
    if doc.get("scene_paths") != "relative":
        return None
    root = given if given is not None else os.environ.get(SCENE_ROOT_ENV)
    if not root:
        raise EpisodeSetError(f"episode set {doc.get('name')!r} names its scenes relative to a scene root "
                              f"(e.g. {episodes[0].scene!r}); pass --scene-root DIR (the folder the set was drawn "
                              f"from) or set {SCENE_ROOT_ENV}")
    root = os.path.abspath(root)
    if not Path(root).is_dir():
        raise EpisodeSetError(f"scene root {root!r} is not a folder; pass the folder the set's scenes are in "
                              f"(--scene-root or {SCENE_ROOT_ENV})")
    first = split_index(scene_location(episodes[0].scene, root))[0]
    if not Path(first).exists():
        raise EpisodeSetError(f"scene {episodes[0].scene!r} of set {doc.get('name')!r} is not under the scene root "
                              f"{root} ({first} not found); pass the folder the set was drawn from as --scene-root "
                              f"or {SCENE_ROOT_ENV}")
    return root


def scene_location(scene: str, root: str | None) -> str:
    """Where a set's ``scene`` loads from: joined to ``root`` (:func:`scene_root`) when the
    set's scenes are relative, as it is otherwise."""
    return os.path.join(root, *scene.split("/")) if root else scene


def _shipped_text(name: str) -> str | None:
    node = resources.files("ex2_gym.evaluation").joinpath("sets", f"{name}.json")
    return node.read_text() if node.is_file() else None


def shipped_set(name: str) -> dict[str, Any] | None:
    """The shipped set ``name`` as a document (``None`` if there is none of that name)."""
    text = _shipped_text(name) if name in SHIPPED_SETS else None
    return None if text is None else json.loads(text)


def load_episode_set(name_or_path: str) -> tuple[dict[str, Any], list[Episode]]:
    """Load a shipped set by name (``test``, ``test-216``, ``val``, ``mini``) or a set file by path."""
    if not Path(name_or_path).suffix and name_or_path in SHIPPED_SETS:
        where, text = f"shipped set {name_or_path!r}", _shipped_text(name_or_path)
        if text is None:
            raise EpisodeSetError(f"{where}: missing from the installed package; reinstall ex2-gym")
    else:
        path = Path(name_or_path)
        if path.is_dir():
            raise EpisodeSetError(f"episode set {name_or_path!r} is a folder; pass a set file (.json), e.g. one "
                                  "written by ex2-scene episodes, or a shipped set: " + ", ".join(SHIPPED_SETS))
        if not path.suffix or not path.is_file():
            raise EpisodeSetError(f"episode set {name_or_path!r}: {path} not found; shipped sets are "
                                  f"{', '.join(SHIPPED_SETS)}, or pass a set file (.json)")
        where = str(path)
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise EpisodeSetError(f"{path}: cannot read the episode set ({exc})") from None
    doc = parse_json(text, where, EpisodeSetError)
    return doc, check_episode_set(doc, where)


#: The largest start coordinate (m) and heading (rad) a set may hold: far beyond any house.
MAX_START_COORDINATE: Final[float] = 1e4
MAX_START_YAW: Final[float] = 4 * math.pi


class SetEpisode(Document):
    """One episode of a set file (``episodes[k]``)."""

    id: NonEmptyStr
    scene: NonEmptyStr
    start: Annotated[list[Finite], Field(min_length=3, max_length=3)]  # [x, y, yaw]: m, m, rad
    seed: Annotated[int, Field(ge=0, lt=2**32)]  # seeds the agent's reset

    @field_validator("id")
    @classmethod
    def _file_name(cls, episode_id: str) -> str:
        from urllib.parse import quote

        escaped = len(quote(episode_id, safe="-_.#")) + len(".json")
        if escaped > 255:
            raise ValueError(f"too long: it names the episode's record file, which would be {escaped} characters "
                             "(at most 255)")
        return episode_id

    @field_validator("start", mode="before")
    @classmethod
    def _three(cls, start: Any) -> Any:
        if not isinstance(start, list) or len(start) != 3:
            raise ValueError("expected [x, y, yaw], three finite numbers")
        return start

    @field_validator("start")
    @classmethod
    def _in_range(cls, start: list[float]) -> list[float]:
        if max(abs(start[0]), abs(start[1])) > MAX_START_COORDINATE or abs(start[2]) > MAX_START_YAW:
            raise ValueError(f"out of range (|x|, |y| <= {MAX_START_COORDINATE:g} m, |yaw| <= 4 pi rad)")
        return start


class EpisodeSetDocument(Document):
    """An episode set file (the module docstring gives the format)."""

    format: Literal["ex2-episode-set"]
    version: Literal[1, 2]
    name: str
    #: steps per episode (the standard sets use 1000); at most MAX_EPISODE_STEPS, so that a typo cannot run forever
    steps: Annotated[Positive, Field(le=MAX_EPISODE_STEPS)]
    episodes: Annotated[list[SetEpisode], Field(min_length=1)]
    checksum: str
    seed: int | None = None  # what the starts were drawn from
    generator: NonEmptyStr | None = None  # procedural-v<N> or datasets-v<N>
    scene_format: NonEmptyStr | None = None  # how a dataset set's scenes load
    scene_options: dict[str, Any] | None = None
    scene_paths: Literal["relative"] | None = None

    @field_validator("name")
    @classmethod
    def _safe_name(cls, name: str) -> str:
        if not SET_NAME.fullmatch(name):
            raise ValueError("it names output folders, so it must be at most 100 letters, digits, '.', '_' and '-' "
                             "(draw the set again with such a name)")
        return name


def check_episode_set(doc: Any, where: str) -> list[Episode]:
    """The episodes of set document ``doc`` after every check (:class:`EpisodeSetDocument`, then
    its checksum, unique ids and scene paths); ``where`` names it in errors."""
    checked = validate(EpisodeSetDocument, doc, where, EpisodeSetError, what="an episode set")
    expected = set_checksum(doc) if checked.version >= 2 else _checksum_v1(doc["episodes"])
    if expected != checked.checksum:
        raise EpisodeSetError(f"{where}: checksum mismatch: the set was edited; restore the file "
                              "or draw a new set with a new name")
    _check_provenance(checked, where)
    episodes = [Episode(e.id, e.scene, (e.start[0], e.start[1], e.start[2]), e.seed) for e in checked.episodes]
    if len({e.id for e in episodes}) != len(episodes):
        raise EpisodeSetError(f"{where}: two episodes share an id; draw the set again")
    if doc.get("scene_paths") == "relative":
        bad = next((e.scene for e in episodes if Path(e.scene).is_absolute() or "\\" in e.scene), None)
        if bad is not None:
            raise EpisodeSetError(f"{where}: scene {bad!r} must be a path relative to the scene root")
    if str(doc.get("generator", "")).startswith("procedural-"):
        from ex2_gym.scenes import SPLITS, house_names

        houses = {h for split in SPLITS for h in house_names(split)}
        at = next((i for i, e in enumerate(episodes) if e.scene not in houses), None)
        if at is not None:
            raise EpisodeSetError(f"{where}: field 'episodes[{at}].scene' is {episodes[at].scene!r:.60}: not a "
                                  f"procedural house ({', '.join(f'{s}/00..{n - 1:02d}' for s, n in SPLITS.items())}"
                                  "); restore the file or draw a new set")
    return episodes


def _check_provenance(checked: EpisodeSetDocument, where: str) -> None:
    """A version-2 set names the seed its starts were drawn from and what made its scenes:
    ``procedural-v<N>`` for this ex2-gym's generator (a house name is another house under
    another generator version, so a set drawn for one is refused by the others) or
    ``datasets-v<N>`` for dataset scenes."""
    from ex2_gym.scenes.procedural import GENERATOR_VERSION

    if checked.version < 2:
        return
    for field in ("seed", "generator"):
        if getattr(checked, field) is None:
            raise EpisodeSetError(f"{where}: field {field!r} is missing or null; a set records the seed its starts "
                                  "were drawn from and what made its scenes: restore the file or draw the set again")
    generator = str(checked.generator)
    made = re.fullmatch(r"(procedural|datasets)-v(\d+)", generator)
    if made is None:
        raise EpisodeSetError(f"{where}: field 'generator' is {generator!r:.60}; expected procedural-v<N> or "
                              "datasets-v<N>: restore the file or draw the set again")
    if made[1] == "procedural" and int(made[2]) != GENERATOR_VERSION:
        raise EpisodeSetError(f"{where}: the set was drawn on {generator} houses, and this ex2-gym builds "
                              f"procedural-v{GENERATOR_VERSION}, whose houses of the same names differ; draw the set "
                              "again with this version (ex2-scene episodes, or a shipped set)")


def derive_set(name: str, parent: dict[str, Any], per_house: int) -> dict[str, Any]:
    """The first ``per_house`` episodes of each scene of ``parent`` (same ids, starts, seeds)."""
    kept: dict[str, int] = {}
    episodes = []
    for e in parent["episodes"]:
        if kept.get(e["scene"], 0) < per_house:
            kept[e["scene"]] = kept.get(e["scene"], 0) + 1
            episodes.append(e)
    body = {k: v for k, v in parent.items() if k not in ("format", "version", "checksum", "episodes")}
    return finish_set(body | {"name": name, "derived_from": {"name": parent["name"], "checksum": parent["checksum"],
                                                          "per_scene": per_house}, "episodes": episodes})
