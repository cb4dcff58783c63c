"""Speech records in, caption scores out: versioned JSON with a documented schema.

**Speech records** (``"format": "ex2-speech-records"``, ``"version": 1``)::

    {"format": "ex2-speech-records", "version": 1,
     "episodes": [
       {"episode": "test/07#3",
        "captions": [
          {"step": 12, "text": "a bedroom with a large bed",
           "category_fractions": {"bed": 0.31, "picture": 0.02}}]}]}

``episode`` is a unique non-empty string; ``step`` a non-negative integer, increasing within
an episode; ``text`` a string; ``category_fractions`` maps mpcat40 category names to the
fraction of the view's pixels in [0, 1] (categories absent from the map cover 0), or is the
42-long list of ``info["category_fractions"]``.

Version 2 (what ``ex2-bench`` writes from version-4 episode records) adds what Table III needs
(:mod:`ex2_gym.metrics.house`): per episode ``house`` (``{"rooms": [[id, type], ...],
"instances": [[id, mpcat40 name], ...]}``, what is reachable from its start), and per caption
``instances`` (``[[id, mpcat40 name, fraction], ...]``, the speaker-category instances in its
view) and ``room`` (the id of the room the agent stood in, or ``null``). Version 1 files still
read; they have no Table III.

**Caption scores** (``"format": "ex2-caption-scores"``, ``"version": 2``): the scoring
configuration, the spaCy and GloVe versions, one entry per episode (coverage per threshold,
the count of captions skipped for an empty c*, diversity, loquacity, nouns, and precision and
F1 per threshold; from version-2 speech records also its Table III values under ``house``) and
the summary (mean, ci95, n per measure, Table III's columns among them).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BeforeValidator, field_validator

from ex2_gym.metrics.captions import Caption, CaptionScoring, EpisodeScores, EpisodeSpeech
from ex2_gym.metrics.house import House, HouseScores
from ex2_gym.metrics.language import MAX_CAPTION_CHARS
from ex2_gym.metrics.stats import Summary
from ex2_gym.schema import Count, Document, Fraction, NonEmptyStr, Positive, Text, as_tuple, parse_json, validate
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40

RECORDS_FORMAT: Final[str] = "ex2-speech-records"
SCORES_FORMAT: Final[str] = "ex2-caption-scores"
VERSION: Final[int] = 2
#: The caption-scores format's version (2 adds Table III's per-episode values and summary).
SCORES_VERSION: Final[int] = 2


class RecordError(ValueError):
    """A malformed speech record: names the file, the episode, the field and the problem."""


class SpokenCaption(Document):
    """``episodes[i].captions[j]``: the step, the text, and the category fractions of its view."""

    step: Count
    text: Text
    category_fractions: dict[str, Fraction]
    instances: list[Annotated[tuple[Positive, NonEmptyStr, Fraction], BeforeValidator(as_tuple)]] | None = None
    room: Count | None = None

    @field_validator("text")
    @classmethod
    def _short(cls, text: str) -> str:
        if len(text) > MAX_CAPTION_CHARS:
            raise ValueError(f"the caption has {len(text):,} characters; a caption has at most {MAX_CAPTION_CHARS:,}")
        return text

    @field_validator("category_fractions", mode="before")
    @classmethod
    def _named(cls, value: Any) -> Any:
        """A 42-long list is read by mpcat40 index; names must be mpcat40's."""
        if isinstance(value, list):
            if len(value) != len(MPCAT40):
                raise ValueError(f"as a list it must have {len(MPCAT40)} entries (one per mpcat40 index), "
                                 f"not {len(value)}")
            return {MPCAT40[i]: v for i, v in enumerate(value)}
        if isinstance(value, dict):
            unknown = next((k for k in value if k not in CATEGORY_INDEX), None)
            if unknown is not None:
                raise ValueError(f"unknown category {unknown!r}; use mpcat40 names such as 'chair', 'tv_monitor'")
        return value

    @field_validator("category_fractions")
    @classmethod
    def _one_view(cls, value: dict[str, float]) -> dict[str, float]:
        if sum(value.values()) > 1.0 + 1e-3:
            raise ValueError(f"the fractions add up to {sum(value.values()):.3f}; shares of one view add up to "
                             "at most 1")
        return {k: float(v) for k, v in value.items()}


class SpokenEpisode(Document):
    episode: NonEmptyStr
    captions: list[SpokenCaption]
    house: House | None = None

    @field_validator("captions")
    @classmethod
    def _increasing(cls, captions: list[SpokenCaption]) -> list[SpokenCaption]:
        for j in range(1, len(captions)):
            if captions[j].step <= captions[j - 1].step:
                raise ValueError(f"captions[{j}].step is {captions[j].step}, not after the previous caption's "
                                 f"{captions[j - 1].step}")
        return captions


class SpeechRecords(Document):
    """A speech-records file (the module docstring gives the format)."""

    format: Literal["ex2-speech-records"]
    version: Literal[1, 2]
    episodes: list[SpokenEpisode]


def parse_speech_records(data: Any, source: str = "<records>") -> list[EpisodeSpeech]:
    """Validate (:class:`SpeechRecords`, unique episode names) and convert a parsed
    speech-records document."""
    records = validate(SpeechRecords, data, source, RecordError, what="speech records")
    out: list[EpisodeSpeech] = []
    seen: set[str] = set()
    for ep in records.episodes:
        if ep.episode in seen:
            raise RecordError(f"{source}: episode {ep.episode!r} appears twice; episode names must be unique")
        seen.add(ep.episode)
        house = None if ep.house is None else {"rooms": [list(r) for r in ep.house.rooms],
                                                "instances": [list(i) for i in ep.house.instances]} | (
            {} if ep.house.reachable_area is None else {"reachable_area": ep.house.reachable_area})
        out.append(EpisodeSpeech(ep.episode, tuple(
            Caption(c.step, c.text, c.category_fractions, None if c.instances is None else tuple(c.instances), c.room)
            for c in ep.captions), house))
    return out


def load_speech_records(path: str | os.PathLike[str]) -> list[EpisodeSpeech]:
    """Read a speech-records file; raise :class:`RecordError` naming what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise RecordError(f"{path}: is a folder; pass a speech-records file (a run's speech/<policy>-<threshold>.json)")
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read it ({exc.strerror})") from None
    return parse_speech_records(parse_json(text, str(path), RecordError), str(path))


def dump_speech_records(episodes: list[EpisodeSpeech]) -> dict[str, Any]:
    """The speech-records document of ``episodes`` (version 2; the Table III fields only where
    the episodes carry them)."""
    def caption(c: Caption) -> dict[str, Any]:
        doc = asdict(c)
        if c.instances is None:
            del doc["instances"], doc["room"]
        else:
            doc["instances"] = [list(i) for i in c.instances]
        return doc

    return {"format": RECORDS_FORMAT, "version": VERSION, "episodes": [
        {"episode": e.episode, "captions": [caption(c) for c in e.captions]}
        | ({} if e.house is None else {"house": e.house}) for e in episodes]}


def scores_document(scores: list[EpisodeScores], summary: dict[str, Summary],
                    scoring: CaptionScoring, houses: list[HouseScores] | None = None,
                    house_summary: dict[str, Summary] | None = None) -> dict[str, Any]:
    """The caption-scores JSON document (module docstring); with ``houses``, each episode's
    Table III values under ``house`` and their summary beside Table II's."""
    import spacy

    from ex2_gym.metrics.language import spacy_pipeline

    return {
        "format": SCORES_FORMAT, "version": SCORES_VERSION,
        "scoring": {"categories": list(scoring.categories), "thresholds": list(scoring.thresholds),
                    "profit_threshold": scoring.profit_threshold,
                    "spacy": spacy.__version__,
                    "spacy_model": f"{spacy_pipeline().meta['name']} {spacy_pipeline().meta['version']}",
                    "vectors": "glove-6B-50d"},
        "episodes": [asdict(s) | ({} if houses is None else {"house": asdict(houses[k])})
                     for k, s in enumerate(scores)],
        "summary": {k: asdict(v) for k, v in (summary | (house_summary or {})).items()},
    }


def dumps(doc: Any, level: int = 0) -> str:
    """``doc`` as JSON indented by one space a level, with each list of numbers or strings on one
    line (a record's poses, a results file's per-episode values): what :func:`write_json` writes."""
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(doc, dict) and doc:
        items = (f"{inner}{json.dumps(str(k))}: {dumps(v, level + 1)}" for k, v in doc.items())
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(doc, (list, tuple)) and doc and any(isinstance(v, (dict, list, tuple)) for v in doc):
        return "[\n" + ",\n".join(f"{inner}{dumps(v, level + 1)}" for v in doc) + f"\n{pad}]"
    return json.dumps(doc)


def write_json(doc: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write :func:`dumps` of ``doc`` atomically: a temporary file renamed into place, so nothing
    is half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    try:
        tmp.write_text(dumps(doc) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)  # only left when the write or the rename failed
    return path
