"""Episode records: what ``ex2-bench`` writes for each finished episode.

File ``<out>/records/<episode id with / and # replaced>.json`` (``"format":
"ex2-episode-record"``, ``"version": 1``): ``episode``, ``scene``, ``start`` [x, y, yaw],
``seed``, ``agent`` (the ``--agent`` spec and options), ``episode_set`` (name and checksum),
``reference`` (the surprisal model's version), ``steps``, ``actions`` (a string of digits
0/1/2, one per step), ``poses`` ([x, y, yaw] after each step, mm / mrad precision),
``collisions`` (count), ``area_seen`` (m² after each 50 steps and at the end),
``surprisal`` (reference surprisal per step), ``objects_seen`` / ``objects_total``
(speaker-category instances of the house seen at ≥ 1 % of the image at least once / present).

Version 2 adds the speaker's decisions (``ex2_gym.speaker``): ``speaker_period`` (steps between
decisions) and ``decisions``, one entry per decision ``{"step", "objects", "depth"}`` (O and D
of the agent's view; S comes from ``surprisal``), and, for a run with ``--captioner``,
``captioner`` (``spec``, ``options``, ``resolution`` [width, height], ``privileged``, and the
captioner's declared ``provenance`` when it has one) with each
decision's ``text`` and ``category_fractions`` (mpcat40 name -> fraction of the caption view's
pixels, at the captioner's resolution; absent categories cover 0). Version 1 records still
read, as navigation-only records (no ``decisions``).

Version 3 adds ``new_area``: the floor area first seen at each step, m² (``info["new_area"]``,
4 decimals), which exploration surprisal weighs each step by. Version 1 and 2 records still
read; they have no exploration-surprisal score.
Records are written atomically, so a record on disk is complete or absent.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any, Final

RECORD_FORMAT: Final[str] = "ex2-episode-record"
RECORD_VERSION: Final[int] = 3
READABLE_VERSIONS: Final[tuple[int, ...]] = (1, 2, 3)
_REQUIRED: Final[dict[str, type | tuple[type, ...]]] = {
    "episode": str, "scene": str, "start": list, "seed": int, "agent": dict, "episode_set": dict,
    "reference": str, "steps": int, "actions": str, "poses": list, "collisions": int,
    "area_seen": list, "surprisal": list, "objects_seen": int, "objects_total": int,
}


def first_view_max_area() -> float:
    """The most floor one view can add to ``area_seen`` (m²): what lies within the simulator's
    seen range of the agent (``ex2_gym.sim.topdown.SEEN_RANGE``), a disc, widened by a map
    cell. ``area_seen`` ends at the first view's area plus every step's ``new_area``."""
    from ex2_gym.sim.topdown import SEEN_RANGE

    return math.pi * (SEEN_RANGE + 0.1) ** 2


class EpisodeRecordError(ValueError):
    """A record file that cannot be used: names the file, the field and the fix."""


def record_path(out: Path, episode_id: str) -> Path:
    """``<out>/records/<id>.json`` with every character outside ``A-Za-z0-9._#-`` %-escaped, so
    that distinct ids get distinct files (``a/b`` -> ``a%2Fb``, ``a-b`` stays) and no id
    leaves the folder."""
    from urllib.parse import quote

    return out / "records" / (quote(episode_id, safe="-_.#") + ".json")


def matches_episode(doc: dict[str, Any], episode: Any, spec: dict[str, Any]) -> str | None:
    """Why a record on disk does not stand for ``episode`` of this run (``None`` if it does):
    its episode id, scene, start, seed, steps and agent must all match."""
    expected = {"episode": episode.id, "scene": episode.scene, "start": list(episode.start), "seed": episode.seed,
                "steps": spec["steps"], "agent": spec["agent"], "episode_set": spec["episode_set"]}
    for key, value in expected.items():
        if doc.get(key) != value:
            return f"its {key!r} is {doc.get(key)!r}, this run has {value!r}"
    return None


def read_record(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise EpisodeRecordError(
            f"{path}: corrupt episode record ({type(exc).__name__}: {exc}); delete the file to run that episode again"
        ) from None
    except OSError as exc:
        raise EpisodeRecordError(f"{path}: cannot read the episode record ({exc.strerror}); rerun the same command "
                                 "to record that episode again") from None
    if not isinstance(doc, dict) or doc.get("format") != RECORD_FORMAT:
        raise EpisodeRecordError(f"{path}: field 'format' must be {RECORD_FORMAT!r}; delete the file to rerun it")
    if doc.get("version") not in READABLE_VERSIONS:
        raise EpisodeRecordError(f"{path}: field 'version' is {doc.get('version')!r}, this ex2_gym reads "
                                 f"{' and '.join(map(str, READABLE_VERSIONS))}; rerun into a new --out folder")
    for key, typ in _REQUIRED.items():
        if not isinstance(doc.get(key), typ):
            raise EpisodeRecordError(f"{path}: field {key!r} missing or not {getattr(typ, '__name__', typ)}; "
                                     "delete the file to run that episode again")
    if len(doc["actions"]) != doc["steps"] or len(doc["surprisal"]) != doc["steps"] or \
            len(doc["poses"]) != doc["steps"] or set(doc["actions"]) - set("012"):
        raise EpisodeRecordError(f"{path}: 'actions', 'poses' and 'surprisal' must each hold 'steps' "
                                 f"({doc['steps']}) entries; delete the file to run that episode again")
    _check_values(path, doc)
    if doc["version"] >= 2:
        _check_decisions(path, doc)
    if doc["version"] >= 3:
        new = doc.get("new_area")
        if not isinstance(new, list) or len(new) != doc["steps"] or not all(
                isinstance(a, (int, float)) and not isinstance(a, bool) and 0.0 <= a < 1e6 for a in new):
            raise EpisodeRecordError(f"{path}: a version-3 record needs 'new_area', one area in m² (≥ 0) per step "
                                     f"({doc['steps']}); delete the file to run that episode again")
        first_view, most = (doc["area_seen"][-1] if doc["area_seen"] else 0.0) - sum(new), first_view_max_area()
        if not -1e-3 <= first_view <= most:
            raise EpisodeRecordError(
                f"{path}: 'area_seen' ends at {doc['area_seen'][-1] if doc['area_seen'] else 0.0!r} m² but the "
                f"steps' 'new_area' add up to {sum(new):.2f} m² (the first view can add at most "
                f"{most:.1f} m²); delete the file to run that episode again")
    return doc


def _finite(v: Any, low: float = -math.inf) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= low


def _check_values(path: Path, doc: dict[str, Any]) -> None:
    """What a record's numbers can be: what the runner writes, so that a record edited by hand
    (or damaged) is refused on resume instead of reported as it is."""
    fix = "; delete the file to run that episode again"
    if not all(_finite(v, 0.0) for v in doc["surprisal"]):
        bad = next(v for v in doc["surprisal"] if not _finite(v, 0.0))
        raise EpisodeRecordError(f"{path}: field 'surprisal' holds {bad!r}; expected finite values >= 0{fix}")
    if not all(isinstance(p, list) and len(p) == 3 and all(_finite(v) for v in p) for p in doc["poses"]):
        raise EpisodeRecordError(f"{path}: field 'poses' must hold [x, y, yaw] of finite numbers per step{fix}")
    area = doc["area_seen"]
    if not all(_finite(a, 0.0) for a in area) or any(b < a for a, b in itertools.pairwise(area)):
        raise EpisodeRecordError(f"{path}: field 'area_seen' must be finite areas (m² >= 0) that never shrink{fix}")
    seen, total = doc["objects_seen"], doc["objects_total"]
    if isinstance(seen, bool) or isinstance(total, bool) or not 0 <= seen <= total:
        raise EpisodeRecordError(f"{path}: 'objects_seen' {seen!r} must be between 0 and 'objects_total' "
                                 f"{total!r}{fix}")
    if isinstance(doc["collisions"], bool) or not 0 <= doc["collisions"] <= doc["steps"]:
        raise EpisodeRecordError(f"{path}: 'collisions' {doc['collisions']!r} must be between 0 and the "
                                 f"{doc['steps']} steps{fix}")


def _check_decisions(path: Path, doc: dict[str, Any]) -> None:
    decisions = doc.get("decisions")
    if not isinstance(decisions, list) or not isinstance(doc.get("speaker_period"), int):
        raise EpisodeRecordError(f"{path}: a version-2 record needs 'speaker_period' and a 'decisions' list; "
                                 "delete the file to run that episode again")
    captioned = doc.get("captioner") is not None
    for k, d in enumerate(decisions):
        ok = (isinstance(d, dict) and isinstance(d.get("step"), int) and 0 < d["step"] <= doc["steps"]
              and isinstance(d.get("objects"), int) and isinstance(d.get("depth"), (int, float)))
        if ok and captioned:
            fr = d.get("category_fractions")
            ok = isinstance(d.get("text"), str) and isinstance(fr, dict) and all(
                _finite(v, 0.0) and v <= 1.0 for v in fr.values()) and sum(fr.values()) <= 1.0 + 1e-3
        if not ok:
            raise EpisodeRecordError(f"{path}: decision {k} ({d!r:.80}) must have an integer 'step' in "
                                     f"1..{doc['steps']}, 'objects' and 'depth'"
                                     + (", 'text' and 'category_fractions' (shares of the view in [0, 1], "
                                        "adding up to at most 1)" if captioned else "")
                                     + "; delete the file to run that episode again")


def write_record(path: Path, doc: dict[str, Any]) -> None:
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    os.replace(tmp, path)
