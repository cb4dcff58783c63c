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
Version 4 adds what Table III (the house told about) and the coverage ratio need: ``house``,
what the episode can reach from its start (``reachable_area``: the m² of floor it can see by
exploring, the floor regions that hold the start's navigable component, the coverage ratio's
denominator; ``rooms``: ``[id, type]`` of the rooms with a navigable cell in it;
``instances``: ``[id, mpcat40 name]`` of the speaker-category instances in them); each
decision's ``room`` (the id of the room the agent stands in, or ``null``) and, for a captioned
run, its ``instances``: ``[id, mpcat40 name, fraction]`` of the speaker-category instances in
the caption's view covering at least 0.1 % of it; and ``seen_instances``, the ids
``objects_seen`` counts. Older records still read; they have no Table III or coverage ratio.
Records are written atomically, so a record on disk is complete or absent.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import AfterValidator, BeforeValidator, Field, model_validator

from ex2_gym.metrics.house import House
from ex2_gym.schema import (
    Count,
    Document,
    Finite,
    Fraction,
    NonEmptyStr,
    NonNegative,
    Positive,
    Text,
    as_tuple,
    parse_json,
    validate,
)

RECORD_FORMAT: Final[str] = "ex2-episode-record"
RECORD_VERSION: Final[int] = 4
#: What one step can add to ``new_area`` at most (m²): far beyond any view.
MAX_NEW_AREA: Final[float] = 1e6
_FIX: Final[str] = "; delete the file to run that episode again"

#: The farthest a recorded position may lie from the scene's origin (m): an episode set's start
#: bound, far beyond any navigable map (at most 200 m across).
MAX_COORDINATE: Final[float] = 1e4


def _in_scene(pose: list[float]) -> list[float]:
    if max(abs(pose[0]), abs(pose[1])) > MAX_COORDINATE:
        raise ValueError(f"expected a position within {MAX_COORDINATE:g} m of the scene's origin")
    if abs(pose[2]) > 4 * math.pi:  # the simulator wraps its heading into [-pi, pi]; a start may be given unwrapped
        raise ValueError("expected a heading within 4 pi rad")
    return pose


Pose = Annotated[list[Finite], Field(min_length=3, max_length=3), AfterValidator(_in_scene)]  # [x, y, yaw]


class Decision(Document):
    """One speaker decision (``decisions[k]``): the step, O and D of the view, and for a run
    with a captioner the caption and the category fractions of its view."""

    step: Positive
    objects: Count  # at most the episode's objects_total
    depth: Fraction  # D: the mean depth over the 10 m clip
    text: Text | None = None
    category_fractions: dict[str, Fraction] | None = None
    room: Count | None = None  # version 4: the room the agent stands in
    #: version 4, captioned: ``[id, mpcat40 name, fraction]`` of the speaker-category instances in view
    instances: list[Annotated[tuple[Positive, NonEmptyStr, Fraction], BeforeValidator(as_tuple)]] | None = None




class EpisodeRecord(Document):
    """An episode record, versions 1 to 3 (the module docstring gives the fields)."""

    format: Literal["ex2-episode-record"]
    version: Literal[1, 2, 3, 4]
    episode: NonEmptyStr
    scene: NonEmptyStr
    start: Pose
    seed: Count
    agent: dict[str, Any]
    episode_set: dict[str, Any]
    reference: str
    steps: Positive
    actions: Annotated[str, Field(pattern=r"^[012]*$")]
    poses: list[Pose]
    collisions: Count
    area_seen: list[NonNegative]
    surprisal: list[NonNegative]
    objects_seen: Count
    objects_total: Count
    speaker_period: Positive | None = None
    decisions: list[Decision] | None = None
    captioner: dict[str, Any] | None = None
    new_area: list[Annotated[float, Field(ge=0, lt=MAX_NEW_AREA, allow_inf_nan=False)]] | None = None
    house: House | None = None
    seen_instances: list[Positive] | None = None  # version 4: the instances objects_seen counts
    noise: Literal["locobot"] | None = None  # the noise preset the episode ran under (absent: none)

    @model_validator(mode="after")
    def _consistent(self) -> EpisodeRecord:
        """What the runner writes: one action, pose and surprisal per step, an area that never
        shrinks, no more objects seen than the house holds, and per version what it adds."""
        n = self.steps
        if not len(self.actions) == len(self.poses) == len(self.surprisal) == n:
            raise ValueError(f"'actions', 'poses' and 'surprisal' must each hold 'steps' ({n}) entries, not "
                             f"{len(self.actions)}, {len(self.poses)} and {len(self.surprisal)}")
        if any(b < a for a, b in itertools.pairwise(self.area_seen)):
            raise ValueError("'area_seen' must be areas (m² >= 0) that never shrink")
        if self.objects_seen > self.objects_total:
            raise ValueError(f"'objects_seen' {self.objects_seen} must be between 0 and 'objects_total' "
                             f"{self.objects_total}")
        if self.collisions > n:
            raise ValueError(f"'collisions' {self.collisions} must be between 0 and the {n} steps")
        if self.version >= 2:
            self._check_decisions()
        if self.version >= 3:
            self._check_new_area()
        if self.version >= 4:
            self._check_house()
        return self

    def _check_house(self) -> None:
        house = self.house
        if house is None or self.seen_instances is None:
            raise ValueError("a version-4 record needs 'house' (its reachable 'rooms' and 'instances') and "
                             "'seen_instances'")
        if len(set(self.seen_instances)) != self.objects_seen:
            raise ValueError(f"'seen_instances' names {len(set(self.seen_instances))} instances; 'objects_seen' is "
                             f"{self.objects_seen}")
        if len({i for i, _ in house.instances}) != len(house.instances):
            raise ValueError("'house.instances' names an instance twice")
        if len(house.instances) > self.objects_total:
            raise ValueError(f"'house.instances' holds {len(house.instances)} instances; the house holds "
                             f"{self.objects_total} of the speaker's categories ('objects_total')")
        captioned = self.captioner is not None
        for k, d in enumerate(self.decisions or []):
            if captioned and d.instances is None:
                raise ValueError(f"decisions[{k}] needs 'instances' (a version-4 record of a run with a captioner)")
            if d.instances is not None and sum(f for _, _, f in d.instances) > 1.0 + 1e-3:
                raise ValueError(f"decisions[{k}].instances cover {sum(f for *_, f in d.instances):.3f} of the view; "
                                 "shares of one view add up to at most 1")

    def _check_decisions(self) -> None:
        if self.decisions is None or self.speaker_period is None:
            raise ValueError("a version-2 record needs 'speaker_period' and a 'decisions' list")
        captioned = self.captioner is not None
        for k, d in enumerate(self.decisions):
            if d.step > self.steps:
                raise ValueError(f"decisions[{k}].step is {d.step}; expected a step in 1..{self.steps}")
            if d.objects > self.objects_total:
                raise ValueError(f"decisions[{k}].objects is {d.objects}; the house holds {self.objects_total} "
                                 "objects of the speaker's categories ('objects_total')")
            if captioned and (d.text is None or d.category_fractions is None):
                raise ValueError(f"decisions[{k}] needs 'text' and 'category_fractions' (the run has a captioner)")
            if d.category_fractions is not None and sum(d.category_fractions.values()) > 1.0 + 1e-3:
                raise ValueError(f"decisions[{k}].category_fractions add up to "
                                 f"{sum(d.category_fractions.values()):.3f}; shares of one view add up to at most 1")

    def _check_new_area(self) -> None:
        new = self.new_area
        if new is None or len(new) != self.steps:
            raise ValueError(f"a version-3 record needs 'new_area', one area in m² (>= 0) per step ({self.steps})")
        end = self.area_seen[-1] if self.area_seen else 0.0
        first_view, most = end - sum(new), first_view_max_area()
        if not -1e-3 <= first_view <= most:
            raise ValueError(f"'area_seen' ends at {end!r} m² but the steps' 'new_area' add up to {sum(new):.2f} m² "
                             f"(the first view can add at most {most:.1f} m²)")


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
    its episode id, scene, start, seed, steps and agent must all match, and so must the
    captioner (spec and options; ``None`` for none) and the speaker's period where ``spec``
    names them (``ex2-bench`` does; a replay checks the captions themselves)."""
    expected = {"episode": episode.id, "scene": episode.scene, "start": list(episode.start), "seed": episode.seed,
                "steps": spec["steps"], "agent": spec["agent"], "episode_set": spec["episode_set"]}
    for key, value in expected.items():
        if doc.get(key) != value:
            return f"its {key!r} is {doc.get(key)!r}, this run has {value!r}"
    if "captioner" in spec:
        cap = doc.get("captioner")
        theirs = None if cap is None else {"spec": cap.get("spec"), "options": cap.get("options")}
        if theirs != spec["captioner"]:
            return f"its captioner is {theirs!r}, this run has {spec['captioner']!r}"
    if doc.get("noise", "none") != spec.get("noise", "none"):
        return f"its noise is {doc.get('noise', 'none')!r}, this run has {spec.get('noise', 'none')!r}"
    if "speaker_period" in spec and doc.get("version", 1) >= 2 and doc.get("speaker_period") != spec["speaker_period"]:
        return f"its speaker_period is {doc.get('speaker_period')!r}, this run has {spec['speaker_period']!r}"
    return None


def read_record(path: Path) -> dict[str, Any]:
    """A record file, checked against :class:`EpisodeRecord`; raises
    :class:`EpisodeRecordError` naming the file, the field and the fix."""
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise EpisodeRecordError(f"{path}: corrupt episode record (not UTF-8: {exc}){_FIX}") from None
    except OSError as exc:
        raise EpisodeRecordError(f"{path}: cannot read the episode record ({exc.strerror}); rerun the same command "
                                 "to record that episode again") from None
    doc = parse_json(text, f"{path}: corrupt episode record", EpisodeRecordError, _FIX)
    if isinstance(doc, dict) and doc.get("format") == RECORD_FORMAT and doc.get("version") not in (1, 2, 3, 4):
        raise EpisodeRecordError(f"{path}: field 'version' is {doc.get('version')!r}, this ex2_gym reads 1 to 4; "
                                 "rerun into a new --out folder")
    validate(EpisodeRecord, doc, str(path), EpisodeRecordError, _FIX, what="an episode record")
    return doc


def split_recorded(out: Path, episodes: list[Any], run: dict[str, Any],
                   why_not: Callable[[dict[str, Any], Any], str | None] = lambda rec, ep: None,
                   fix: str = "pass another --out or delete the file to rerun that episode") -> tuple[int, list[Any]]:
    """How many of ``episodes`` are recorded in the run folder ``out`` already, and the ones
    still to run. Each record found is read (:func:`read_record`) and must stand for its
    episode of this ``run`` (:func:`matches_episode`, then ``why_not``, the caller's own
    check); otherwise :class:`EpisodeRecordError` names the file, why, and ``fix``."""
    done, todo = 0, []
    for ep in episodes:
        path = record_path(out, ep.id)
        if not path.exists():
            todo.append(ep)
            continue
        rec = read_record(path)
        why = matches_episode(rec, ep, run) or why_not(rec, ep)
        if why:
            raise EpisodeRecordError(f"{path}: recorded for another episode or run ({why}); {fix}")
        done += 1
    return done, todo


def read_run_records(out: Path, episode_ids: list[str], command: str) -> list[dict[str, Any]]:
    """The records of ``episode_ids`` in the run folder ``out`` after a run, in order; a record
    that went missing while the run went on (``records/`` deleted or moved) is an
    :class:`EpisodeRecordError` that says how many, and that rerunning ``command`` records
    those episodes again."""
    paths = [record_path(out, e) for e in episode_ids]
    gone = [p for p in paths if not p.is_file()]
    if gone:
        raise EpisodeRecordError(f"{out}: {len(gone)} of the run's {len(paths)} records are gone ({gone[0].name}"
                                 f"{', ...' if len(gone) > 1 else ''}): deleted or moved while the run went on; "
                                 f"rerun the same {command} command to record those episodes again (the others "
                                 "are kept)")
    return [read_record(p) for p in paths]


class SetRef(Document):
    """The episode set a run ran: its name and checksum."""

    name: NonEmptyStr
    checksum: NonEmptyStr


class RunMetadata(Document):
    """``<out>/run.json``: what ``ex2-bench`` ran into a folder (the agent and its options, the
    set, the steps and resolution, the captioner and speaker period when given). A run resumes
    only into a folder whose metadata equals its own."""

    agent: NonEmptyStr
    agent_options: dict[str, Any]
    episode_set: SetRef
    steps: Positive
    resolution: Positive


def read_run_metadata(path: Path, error: type[Exception], fix: str) -> dict[str, Any]:
    """``path`` (a run's ``run.json``) read and checked as :class:`RunMetadata`; a missing,
    unreadable or malformed file is ``error`` naming it, with ``fix``."""
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read it ({exc.strerror}){fix}") from None
    doc = parse_json(text, str(path), error, fix)
    validate(RunMetadata, doc, str(path), error, fix, what="ex2-bench run metadata")
    return dict(doc)


def write_record(path: Path, doc: dict[str, Any]) -> None:
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    try:
        tmp.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)  # only left when the write or the rename failed
