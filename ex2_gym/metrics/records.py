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

**Caption scores** (``"format": "ex2-caption-scores"``, ``"version": 1``): the scoring
configuration, the spaCy and GloVe versions, one entry per episode (coverage per threshold,
the count of captions skipped for an empty c*, diversity, loquacity, nouns, and precision and
F1 per threshold) and the summary (mean, ci95, n per measure).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any, Final

from ex2_gym.metrics.captions import Caption, CaptionScoring, EpisodeScores, EpisodeSpeech
from ex2_gym.metrics.language import MAX_CAPTION_CHARS
from ex2_gym.metrics.stats import Summary
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40

RECORDS_FORMAT: Final[str] = "ex2-speech-records"
SCORES_FORMAT: Final[str] = "ex2-caption-scores"
VERSION: Final[int] = 1


class RecordError(ValueError):
    """A malformed speech record: names the file, the episode, the field and the problem."""


def parse_speech_records(data: Any, source: str = "<records>") -> list[EpisodeSpeech]:
    """Validate and convert a parsed speech-records document."""
    if not isinstance(data, dict):
        raise RecordError(f"{source}: expected a JSON object with 'format', 'version', 'episodes'")
    if data.get("format") != RECORDS_FORMAT:
        raise RecordError(f"{source}: field 'format' must be {RECORDS_FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise RecordError(
            f"{source}: field 'version' is {data.get('version')!r}; this ex2_gym reads version {VERSION}"
        )
    episodes = data.get("episodes")
    if not isinstance(episodes, list):
        raise RecordError(f"{source}: field 'episodes' must be a list")
    out: list[EpisodeSpeech] = []
    seen: set[str] = set()
    for i, ep in enumerate(episodes):
        where = f"{source}: episodes[{i}]"
        if not isinstance(ep, dict):
            raise RecordError(f"{where}: expected an object with 'episode' and 'captions'")
        name = ep.get("episode")
        if not isinstance(name, str) or not name:
            raise RecordError(f"{where}: field 'episode' must be a non-empty string, got {name!r}")
        where = f"{source}: episode {name!r}"
        if name in seen:
            raise RecordError(f"{where}: appears twice; episode names must be unique")
        seen.add(name)
        caps = ep.get("captions")
        if not isinstance(caps, list):
            raise RecordError(f"{where}: field 'captions' must be a list")
        captions = _captions(caps, where)
        out.append(EpisodeSpeech(name, tuple(captions)))
    return out


def _captions(caps: list[Any], where: str) -> list[Caption]:
    """One episode's captions, their steps increasing."""
    captions: list[Caption] = []
    last = -1
    for j, cap in enumerate(caps):
        cw = f"{where}, captions[{j}]"
        if not isinstance(cap, dict):
            raise RecordError(f"{cw}: expected an object with 'step', 'text', 'category_fractions'")
        step = cap.get("step")
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise RecordError(f"{cw}: field 'step' must be a non-negative integer, got {step!r}")
        if step <= last:
            raise RecordError(f"{cw}: field 'step' is {step}, not after the previous caption's {last}")
        last = step
        text = cap.get("text")
        if not isinstance(text, str):
            raise RecordError(f"{cw}: field 'text' must be a string, got {type(text).__name__}")
        if len(text) > MAX_CAPTION_CHARS:
            raise RecordError(f"{cw}: field 'text' has {len(text):,} characters; a caption has at most "
                              f"{MAX_CAPTION_CHARS:,}")
        captions.append(Caption(step, text, _fractions(cap.get("category_fractions"), cw)))
    return captions


def _fractions(value: Any, where: str) -> dict[str, float]:
    if isinstance(value, list):
        if len(value) != len(MPCAT40):
            raise RecordError(f"{where}: 'category_fractions' as a list must have {len(MPCAT40)} entries "
                              f"(one per mpcat40 index), got {len(value)}")
        value = {MPCAT40[i]: v for i, v in enumerate(value)}
    if not isinstance(value, dict):
        raise RecordError(f"{where}: field 'category_fractions' must map mpcat40 names to fractions")
    out: dict[str, float] = {}
    for key, frac in value.items():
        if key not in CATEGORY_INDEX:
            raise RecordError(f"{where}: 'category_fractions' has unknown category {key!r}; "
                              "use mpcat40 names such as 'chair', 'tv_monitor'")
        if isinstance(frac, bool) or not isinstance(frac, (int, float)) or not math.isfinite(frac) \
                or not 0.0 <= frac <= 1.0:
            raise RecordError(f"{where}: 'category_fractions'[{key!r}] is {frac!r}; expected a number in [0, 1]")
        out[key] = float(frac)
    return out


def load_speech_records(path: str | os.PathLike[str]) -> list[EpisodeSpeech]:
    """Read a speech-records file; raise :class:`RecordError` naming what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise RecordError(f"{path}: is a folder; pass a speech-records file (a run's speech/<policy>-<threshold>.json)")
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read it ({exc.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RecordError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise RecordError(f"{path}: JSON nested too deeply to be speech records") from None
    return parse_speech_records(data, str(path))


def dump_speech_records(episodes: list[EpisodeSpeech]) -> dict[str, Any]:
    return {"format": RECORDS_FORMAT, "version": VERSION, "episodes": [
        {"episode": e.episode, "captions": [asdict(c) for c in e.captions]} for e in episodes]}


def scores_document(scores: list[EpisodeScores], summary: dict[str, Summary],
                    scoring: CaptionScoring) -> dict[str, Any]:
    """The caption-scores JSON document (module docstring)."""
    import spacy

    from ex2_gym.metrics.language import spacy_pipeline

    return {
        "format": SCORES_FORMAT, "version": VERSION,
        "scoring": {"categories": list(scoring.categories), "thresholds": list(scoring.thresholds),
                    "profit_threshold": scoring.profit_threshold,
                    "spacy": spacy.__version__,
                    "spacy_model": f"{spacy_pipeline().meta['name']} {spacy_pipeline().meta['version']}",
                    "vectors": "glove-6B-50d"},
        "episodes": [asdict(s) for s in scores],
        "summary": {k: asdict(v) for k, v in summary.items()},
    }


def write_json(doc: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write atomically: a temporary file renamed into place, so nothing is half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    os.replace(tmp, path)
    return path
