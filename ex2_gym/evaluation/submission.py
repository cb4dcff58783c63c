"""Leaderboard submissions: a finished run packed into one file, checked, and replayed.

File ``NAME.ex2sub``: gzip-compressed JSON (plain JSON is read too), ``"format":
"ex2-submission"``, ``"version": 1``::

    {"format": "ex2-submission", "version": 1, "package": {"name": "ex2-gym", "version": "0.1.0"},
     "agent": {"name": "random", "description": "...", "spec": "baselines.random", "options": {},
               "track": "standard"},
     "episode_set": {"name": "mini", "checksum": "<the set's checksum>"}, "steps": 1000,
     "partial": false, "speaker_period": 20,
     "captioner": null | {"spec", "options", "resolution": [w, h], "privileged", "provenance"?},
     "episodes": [{"id": "test/00#00", "actions": "0120...",
                   "captions": [{"step": 20, "text": "a bedroom with a bed"}, ...],
                   "claimed": {"poses": [[x, y, yaw], ...], "collisions": 3, "area_seen": [...],
                               "surprisal": [...], "objects_seen": 4}}]}

What is trusted: the action string of every episode and, for a run with a captioner, the
text of each caption (one per speaker decision, every ``speaker_period`` steps). Everything
that is scored is recomputed by replaying the actions in the deterministic environment
(``ex2-bench score``, through :class:`ex2_gym.evaluation.run.Replay`): reference surprisal, area seen, objects
seen, collisions, and the category fractions of each caption's view. ``claimed`` (what the
submitter's run recorded) is optional and never trusted: it is compared with the replay
(:func:`first_disagreement`) and a disagreement rejects the submission, or with ``--rescore``
is reported and the replay's scores are used. The agent's name, description and track, and
the captioner's ``provenance``, are the submitter's declarations (a privileged agent declares
the privileged track; the replay cannot see what an agent read).
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import zlib
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import Field, ValidationInfo, field_validator

from ex2_gym.evaluation.episodes import Episode
from ex2_gym.schema import Document, Positive, Text, json_type, validate

SUBMISSION_FORMAT: Final[str] = "ex2-submission"
SUBMISSION_VERSION: Final[int] = 1
#: Replay tolerances for what a submission claims: poses in metres / radians (records keep
#: mm / mrad), surprisal per window (records keep 5 decimals), area in m². A run replayed on
#: another CPU is not bit-identical (Embree's and torch's kernels differ by instruction set):
#: the 216 episodes of a Table II row made on one machine and replayed on an Ice Lake Xeon
#: kept every object count, but area differed by one or two 5 cm cells in 12
#: episodes and surprisal by up to 3.6e-4 of an episode's sum (docs/reproducing.md). The
#: tolerances admit that and still refuse any material change (a pose moved 2 mm, a window's
#: surprisal by 0.05, the area by five cells).
TOLERANCE: Final[dict[str, float]] = {"poses": 2e-3, "surprisal": 0.05, "area_seen": 0.0125}
_CLAIMED: Final[tuple[str, ...]] = ("collisions", "objects_seen", "poses", "area_seen", "surprisal")


class SubmissionError(ValueError):
    """A submission that cannot be scored: names the file, the episode and the field."""


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ex2-gym")
    except PackageNotFoundError:  # running from a checkout without an install
        return "0+unknown"


def pack(records: list[dict[str, Any]], set_doc: dict[str, Any], set_episodes: list[Episode], name: str,
         description: str, track: str, partial: bool = False, claims: bool = True) -> dict[str, Any]:
    """The submission of a run's ``records`` on the set ``set_doc``; refuses a run that misses
    episodes of the set unless ``partial``."""
    by_id = {r["episode"]: r for r in records}
    missing = [e.id for e in set_episodes if e.id not in by_id]
    if missing and not partial:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise SubmissionError(f"the run misses {len(missing)} of the {len(set_episodes)} episodes of set "
                              f"{set_doc['name']!r} ({shown}); finish the run (rerun the same ex2-bench command) or "
                              "pass --partial to submit it marked as partial")
    first = records[0]
    for other in records:  # one run: one agent, step count, speaker, captioner and noise setting
        differs = next((k for k in ("agent", "steps", "speaker_period", "captioner", "noise")
                        if other.get(k) != first.get(k)), None)
        if differs is not None:
            raise SubmissionError(f"episode {other['episode']!r}: its {differs} {other.get(differs)!r:.80} is not that "
                                  f"of episode {first['episode']!r} ({first.get(differs)!r:.80}); a submission packs "
                                  "the records of one run")
    episodes = []
    for e in set_episodes:
        r = by_id.get(e.id)
        if r is None:
            continue
        entry: dict[str, Any] = {"id": e.id, "actions": r["actions"]}
        if r.get("captioner"):
            entry["captions"] = [{"step": d["step"], "text": d["text"]} for d in r["decisions"]]
        if claims:
            entry["claimed"] = {k: r[k] for k in _CLAIMED}
        episodes.append(entry)
    return {"format": SUBMISSION_FORMAT, "version": SUBMISSION_VERSION,
            "package": {"name": "ex2-gym", "version": package_version()},
            "agent": {"name": name, "description": description, "spec": first["agent"]["spec"],
                      "options": first["agent"]["options"], "track": track},
            "episode_set": {"name": set_doc["name"], "checksum": set_doc["checksum"]}, "steps": first["steps"],
            "partial": len(episodes) < len(set_episodes), "speaker_period": first.get("speaker_period", 20),
            "captioner": first.get("captioner"), "episodes": episodes} | (
                {"noise": first["noise"]} if first.get("noise") else {})


def content_sha256(doc: dict[str, Any]) -> str:
    """SHA-256 of what a replay trusts and what its row declares: the submission less the
    episodes' ``claimed`` (which the replay recomputes), as canonical JSON. Unlike the file's
    checksum it is the same for the gzip and plain forms and with or without claims, so the
    board's copy of a submission (:func:`without_claims`) is checked against the replayed one."""
    kept = {k: v for k, v in doc.items() if k != "episodes"}
    kept["episodes"] = [{k: v for k, v in e.items() if k != "claimed"} for e in doc["episodes"]]
    return hashlib.sha256(json.dumps(kept, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def without_claims(doc: dict[str, Any]) -> dict[str, Any]:
    """The submission with the actions and captions only (the board's copy in
    ``benchmark/submissions/``); its :func:`content_sha256` is the original's."""
    return {**doc, "episodes": [{k: v for k, v in e.items() if k != "claimed"} for e in doc["episodes"]]}


def write_submission(doc: dict[str, Any], path: Path) -> None:
    """Write ``doc`` gzip-compressed, atomically (a file on disk is complete or absent)."""
    import os

    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    data = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    # no name and no time in the gzip header: the same submission gives the same bytes
    try:
        tmp.write_bytes(gzip.compress(data, compresslevel=9, mtime=0))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)  # only left when the write or the rename failed


def read_submission(path: Path) -> tuple[dict[str, Any], str]:
    """The parsed submission and the SHA-256 of the file (gzip or plain JSON)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SubmissionError(f"{path}: cannot read the submission ({exc.strerror})") from None
    try:
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        doc = json.loads(text)
    except (OSError, EOFError, zlib.error, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise SubmissionError(f"{path}: not a readable submission (truncated, or not JSON: {exc}); pack the run "
                              "again with ex2-bench submit") from None
    return doc, hashlib.sha256(raw).hexdigest()


class SubmittedAgent(Document):
    """``agent``: the submitter's declarations, and the spec and options the run used."""

    name: str
    spec: Text
    options: dict[str, Any]
    description: Text = ""
    track: Literal["standard", "privileged", "noisy", "privileged-noisy"]

    @field_validator("name")
    @classmethod
    def _safe(cls, name: str) -> str:
        from ex2_gym.evaluation.arguments import SAFE_NAME

        if not SAFE_NAME.fullmatch(name):
            raise ValueError("use letters, digits, '.', '_', '-' and '+' only (it names files)")
        return name


class SubmittedCaptioner(Document):
    """``captioner``: what described the views, at which resolution, and its provenance."""

    spec: str
    options: dict[str, Any]
    resolution: Annotated[list[Annotated[int, Field(ge=8, le=1024)]], Field(min_length=2, max_length=2)]
    privileged: bool
    provenance: dict[str, Any] | None = None

    @field_validator("provenance", mode="before")
    @classmethod
    def _small(cls, prov: Any) -> Any:
        from ex2_gym.captioning import MAX_PROVENANCE_CHARS

        if not isinstance(prov, dict) or len(json.dumps(prov)) > MAX_PROVENANCE_CHARS:
            raise ValueError(f"expected an object of at most {MAX_PROVENANCE_CHARS:,} characters as JSON; declare "
                             "the weights' checksum, steps, wall time and command only")
        return prov


class SubmittedCaption(Document):
    step: Positive
    text: Any  # checked with the captioner's own rules (ex2_gym.captioning.check_captions)


class SubmittedEpisode(Document):
    """``episodes[k]``: the actions, one caption per speaker decision, and optional claims."""

    id: str
    actions: str
    captions: list[SubmittedCaption] | None = None
    claimed: dict[str, Any] | None = None

    @field_validator("captions", "claimed", mode="before")
    @classmethod
    def _given_is_not_null(cls, value: Any, info: ValidationInfo) -> Any:
        """An optional field is left out when it has nothing: one given as null is damage (a
        claim that no replay could check, yet read as a claim)."""
        if value is None:
            what = "a list of captions" if info.field_name == "captions" else "an object of claims"
            raise ValueError(f"{what}, not null (leave the field out when there is none)")
        return value


class SubmittedSet(Document):
    name: str
    checksum: str


class SubmittedPackage(Document):
    """``package``: the ex2-gym that packed the run."""

    name: Text
    version: Text


class Submission(Document):
    """A submission file (the module docstring gives the format)."""

    format: Literal["ex2-submission"]
    version: Positive
    package: SubmittedPackage  # the ex2-gym that packed the run (ex2-bench submit writes it)
    agent: SubmittedAgent
    episode_set: SubmittedSet
    steps: Positive
    partial: bool = False
    speaker_period: Positive
    captioner: SubmittedCaptioner | None = None
    noise: Literal["locobot"] | None = None  # the noise preset the run used (ex2_gym.sim.noise); absent: none
    episodes: Annotated[list[SubmittedEpisode], Field(min_length=1)]


def check_header(doc: Any, where: str) -> None:
    """``doc`` is a submission of a format version this ex2-gym reads."""
    if isinstance(doc, dict) and doc.get("format") == SUBMISSION_FORMAT and \
            isinstance(doc.get("version"), int) and doc["version"] > SUBMISSION_VERSION:
        raise SubmissionError(f"{where}: submission format version {doc['version']} is newer than this ex2-gym reads "
                              f"({SUBMISSION_VERSION}); upgrade ex2-gym to score it")
    if not isinstance(doc, dict) or doc.get("format") != SUBMISSION_FORMAT:
        what = f"JSON {json_type(doc)}" if not isinstance(doc, dict) else f"format {doc.get('format')!r:.40}"
        raise SubmissionError(f"{where}: holds a {what}, not a submission (field 'format' must be "
                              f"{SUBMISSION_FORMAT!r}); pack a run with ex2-bench submit")


def check_submission(doc: Any, where: str, set_doc: dict[str, Any], set_episodes: list[Episode]) -> None:
    """Every check that needs no replay (:func:`check_header`, :class:`Submission`, then the
    set it names, its episodes and captions); raises :class:`SubmissionError` naming the field."""
    check_header(doc, where)
    sub = validate(Submission, doc, where, SubmissionError, what="a submission")
    _check_set(sub, where, set_doc)
    in_set = {e.id for e in set_episodes}
    seen: set[str] = set()
    for e in sub.episodes:
        at = f"{where}: episode {e.id!r}"
        if e.id not in in_set:
            raise SubmissionError(f"{at} is not in set {set_doc['name']!r}")
        if e.id in seen:
            raise SubmissionError(f"{at} appears twice")
        seen.add(e.id)
        _check_episode(e, at, sub)
    missing = [e.id for e in set_episodes if e.id not in seen]
    if missing and not sub.partial:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise SubmissionError(f"{where}: misses {len(missing)} episodes of set {set_doc['name']!r} ({shown}) but "
                              "is not marked 'partial'; pack the whole run, or pack it with --partial")
    if not missing and sub.partial:
        raise SubmissionError(f"{where}: is marked 'partial' but covers the whole set; pack it again without --partial")


def _check_set(sub: Submission, where: str, set_doc: dict[str, Any]) -> None:
    if sub.episode_set.name != set_doc["name"]:
        raise SubmissionError(f"{where}: field 'episode_set.name' is {sub.episode_set.name!r}, the set given is "
                              f"{set_doc['name']!r}")
    if sub.episode_set.checksum != set_doc["checksum"]:
        raise SubmissionError(f"{where}: field 'episode_set.checksum' {sub.episode_set.checksum[:16]}... does not "
                              f"match the shipped set {set_doc['name']!r} ({set_doc['checksum'][:16]}...): the run "
                              "used another version of the set; run the agent on the shipped set again")
    if sub.steps != set_doc["steps"]:
        raise SubmissionError(f"{where}: field 'steps' is {sub.steps!r}, set {set_doc['name']!r} has "
                              f"{set_doc['steps']}")


def _check_episode(e: SubmittedEpisode, at: str, sub: Submission) -> None:
    """One episode's actions and captions (one per speaker decision)."""
    steps = sub.steps
    if len(e.actions) != steps or set(e.actions) - set("012"):
        bad = sorted(set(e.actions) - set("012"))[:3]
        raise SubmissionError(f"{at}: field 'actions' must be {steps} characters of 0 (forward), 1 (left) and "
                              f"2 (right); got {len(e.actions)} characters" + (f" with {bad}" if bad else ""))
    if sub.captioner is None:
        if e.captions is not None:
            raise SubmissionError(f"{at}: has 'captions' but the submission names no 'captioner'")
        return
    if e.captions is None:
        raise SubmissionError(f"{at}: field 'captions' is missing; a submission with a 'captioner' holds one caption "
                              "per speaker decision")
    _check_captions(e.captions, at, steps, sub.speaker_period, sub.captioner.spec)


def _check_captions(captions: list[SubmittedCaption], at: str, steps: int, period: int, spec: str) -> None:
    from ex2_gym.captioning import CaptionerError, check_captions
    from ex2_gym.speaker import decision_steps

    asked = decision_steps(steps, period)
    got_steps = [c.step for c in captions]
    if got_steps != asked:
        wrong = next((s for s, d in zip(got_steps, asked) if s != d),
                     got_steps[len(asked)] if len(got_steps) > len(asked) else None)
        last = asked[-1] if asked else period
        raise SubmissionError(f"{at}: captions must come one per speaker decision, at steps {period}, "
                              f"{2 * period}, ... {last}, in order; "
                              + (f"step {wrong} is out of place" if wrong is not None else
                                 f"got {len(got_steps)} of {len(asked)}"))
    try:
        check_captions(spec, [c.text for c in captions], len(captions), at)
    except CaptionerError as exc:
        raise SubmissionError(str(exc)) from None


def first_disagreement(claimed: dict[str, Any] | None, record: dict[str, Any]) -> dict[str, Any] | None:
    """The first place where what a submission claims for an episode differs from its replay
    (``{"field", "step", "submitted", "replay"}``; step 1-based, or ``None`` for a count), or
    ``None`` when everything claimed agrees within :data:`TOLERANCE`."""
    if not claimed:
        return None
    for field in _CLAIMED:
        if field not in claimed:
            continue
        got, ref = claimed[field], record[field]
        if field in ("collisions", "objects_seen"):
            if got != ref:
                return {"field": field, "step": None, "submitted": got, "replay": ref}
            continue
        if not isinstance(got, list) or len(got) != len(ref):
            return {"field": field, "step": None, "submitted": f"{type(got).__name__} of "
                    f"{len(got) if isinstance(got, list) else 0}", "replay": f"list of {len(ref)}"}
        tol = TOLERANCE[field]
        for k, (a, b) in enumerate(zip(got, ref)):
            if not _close(a, b, tol):
                step = k + 1 if field != "area_seen" else min(50 * (k + 1), record["steps"])
                return {"field": field, "step": step, "submitted": a, "replay": b}
    return None


def _close(a: Any, b: Any, tol: float) -> bool:
    if isinstance(b, list):
        return isinstance(a, list) and len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
        return False
    return abs(a - b) <= tol


def describe_disagreement(episode: str, d: dict[str, Any]) -> str:
    where = f"step {d['step']}" if d["step"] is not None else "the episode"
    return (f"episode {episode!r}, {where}, field {d['field']!r}: submitted {d['submitted']!r}, "
            f"replay {d['replay']!r}")


__all__ = ["SUBMISSION_FORMAT", "SUBMISSION_VERSION", "SubmissionError", "check_submission", "describe_disagreement",
           "first_disagreement", "pack", "read_submission", "write_submission"]
