"""Table III: how much of the house an episode's speech told about (beside Table II).

Table II scores each caption against the view it was spoken in, so an agent that never leaves
its start can win it. The paper's task is to "explore a previously unknown environment while
recounting what it sees during the path": these scores are taken over the whole episode,
against what the agent could reach. They need version-4 records (``house``, and each
decision's ``room`` and ``instances`` ``[id, category, fraction]``: :mod:`ex2_gym.evaluation.records`).

Notation: ``H`` is the set of speaker-category instances in the part of the house reachable
from the start (``house.instances``); a caption *tells about* an instance when the instance
covers more than :data:`TOLD_FRACTION` (1 %) of the caption's view and the caption names its
category. Naming uses Table II's noun-to-category matching (:mod:`ex2_gym.metrics.captions`):
the caption's spaCy nouns are assigned one-to-one to the categories in view by the Hungarian
algorithm on GloVe cosine similarity, and an assigned pair names the category when its
similarity is at least :data:`NAME_SIMILARITY` (0.7, the threshold the run report marks
mentioned objects with); then every instance of that category in view is told about.

- **told recall** = |told ∩ H| / |H|: an agent that sees little, or says little, scores low;
- **told precision** = the captions' object nouns that name a category in view / all their
  object nouns, pooled over the episode (Table II's P>1 % with the hard match, over the
  episode); an *object noun* names one of the 15 speaker categories, in view or not (similarity
  at least :data:`NAME_SIMILARITY`), so "view", "room" or "part" are neither right nor wrong;
- **house F1** = 2 P R / (P + R), the track's ranking column; 0 when nothing was told
  (a silent episode, whose precision is undefined, scores 0, not "undefined");
- **rooms told** = the share of the reachable rooms of a named type (not ``region``,
  ``unlabeled``, ...) whose type the speech named while the agent stood in them; a type is
  named by its own words, singular or plural (``living room``, ``kitchens``): GloVe puts room
  types too close together (kitchen–bathroom 0.82) to match them softly;
- **consistency** = of the instances told about at least twice, the share named by the same
  noun every time (Embodied Image Captioning's cross-view consistency, on names);
- **repetition** = the share of captions that tell about no instance not told before.

Undefined values (``None``) are left out of the means: recall without reachable instances,
precision without nouns, consistency without an instance told twice, repetition and the
others without captions.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Final

import numpy as np
from pydantic import BeforeValidator
from scipy.optimize import linear_sum_assignment

from ex2_gym.metrics.captions import EpisodeSpeech
from ex2_gym.metrics.language import WordVectors, extract_nouns
from ex2_gym.metrics.stats import Summary, mean_ci95
from ex2_gym.schema import Count, Document, NonEmptyStr, NonNegative, Positive, as_tuple

#: An instance is told about only when it covers more than this share of the caption's view.
TOLD_FRACTION: Final[float] = 0.01
#: A caption noun names a category in view when their assigned GloVe similarity is at least this.
NAME_SIMILARITY: Final[float] = 0.7
#: Room types that name no kind of room (a scan's regions without labels): left out of rooms told.
UNNAMED_ROOMS: Final[frozenset[str]] = frozenset({"", "region", "unlabeled", "unknown", "other", "room", "none"})
#: Table III's columns, as keyed in ``results.json`` (``speech.columns[<policy>]``).
TABLE_THREE: Final[tuple[str, ...]] = ("told_recall", "told_precision", "house_f1", "rooms_told", "consistency",
                                       "repetition")


class House(Document):
    """What of the house an episode could reach (an episode record's and a speech record's
    ``house``): the rooms ``[id, type]`` and the speaker-category instances ``[id, mpcat40 name]``."""

    rooms: list[Annotated[tuple[Count, str], BeforeValidator(as_tuple)]]
    instances: list[Annotated[tuple[Positive, NonEmptyStr], BeforeValidator(as_tuple)]]
    reachable_area: NonNegative | None = None  # m² of floor explorable from the start (the coverage ratio's)


@dataclass(frozen=True)
class HouseScores:
    """One episode's Table III values (``None`` where undefined: module docstring) and counts."""

    episode: str
    told_recall: float | None
    told_precision: float | None
    house_f1: float | None
    rooms_told: float | None
    consistency: float | None
    repetition: float | None
    told: int
    house_instances: int


def names(nouns: Sequence[str], categories: Sequence[str], vectors: WordVectors) -> dict[str, str]:
    """Which category each naming noun names: the one-to-one assignment of Table II's matching,
    keeping the pairs of similarity at least :data:`NAME_SIMILARITY` (``{noun: category}``)."""
    if not nouns or not categories:
        return {}
    sims = vectors.similarity(list(nouns), list(categories))
    profit = np.where(sims >= NAME_SIMILARITY, sims, 0.0)
    rows, cols = linear_sum_assignment(profit, maximize=True)
    return {nouns[r]: categories[c] for r, c in zip(rows, cols) if profit[r, c] > 0}


def object_nouns(nouns: Sequence[str], vectors: WordVectors) -> set[str]:
    """The nouns that name one of the speaker categories (similarity at least
    :data:`NAME_SIMILARITY` to one of them): the ones told precision counts."""
    from ex2_gym.taxonomy import SPEAKER_CATEGORIES

    if not nouns:
        return set()
    best = vectors.similarity(list(nouns), list(SPEAKER_CATEGORIES)).max(axis=1)
    return {n for n, b in zip(nouns, best) if b >= NAME_SIMILARITY}


def room_named(text: str, room_type: str) -> bool:
    """Whether ``text`` names the room type by its own words (``living_room``: "living room" or
    "living rooms"; ``kitchen``: "kitchen" or "kitchens"), whole words, any case."""
    words = [w for w in re.split(r"[_\s-]+", room_type.lower()) if w]
    if not words:
        return False
    pattern = r"\b" + r"[\s-]*".join(map(re.escape, words)) + r"s?\b"
    return re.search(pattern, text.lower()) is not None


def _ratio(part: float, whole: float) -> float | None:
    return part / whole if whole else None


@dataclass
class _Telling:
    """What an episode's speech told, caption by caption (:func:`_tell`)."""

    told: set[int]
    named_by: dict[int, list[str]]
    rooms_told: set[int]
    matched: int = 0
    object_nouns: int = 0
    repeats: int = 0


def _tell(speech: EpisodeSpeech, nouns: Sequence[frozenset[str]], vectors: WordVectors,
          rooms: dict[int, str]) -> _Telling:
    t = _Telling(set(), {}, set())
    objects = object_nouns(sorted(set().union(*nouns)) if nouns else [], vectors)
    for cap, ns in zip(speech.captions, nouns):
        in_view = {int(i): str(c) for i, c, f in (cap.instances or ()) if f > TOLD_FRACTION}
        naming = names(sorted(ns), sorted(set(in_view.values())), vectors)
        t.matched, t.object_nouns = t.matched + len(naming), t.object_nouns + len(ns & objects)
        by_category = {c: n for n, c in naming.items()}
        now = {i for i, c in in_view.items() if c in by_category}
        if not now - t.told:
            t.repeats += 1
        for i in now:
            t.named_by.setdefault(i, []).append(by_category[in_view[i]])
        t.told |= now
        if cap.room is not None and cap.room in rooms and room_named(cap.text, rooms[cap.room]):
            t.rooms_told.add(cap.room)
    return t


def told_about(speech: EpisodeSpeech, vectors: WordVectors | None = None) -> set[int]:
    """The instance ids the episode's speech told about (module docstring), in the house or not."""
    nouns = extract_nouns([c.text for c in speech.captions])
    return _tell(speech, nouns, vectors or WordVectors.glove(), {}).told


def score_house(speech: EpisodeSpeech, nouns: Sequence[frozenset[str]], vectors: WordVectors) -> HouseScores:
    """Table III of one episode's speech (``nouns``: each caption's noun set, as Table II's)."""
    house = speech.house or {"rooms": [], "instances": []}
    reachable = {int(i): str(c) for i, c in house["instances"]}
    rooms = {int(r): str(t) for r, t in house["rooms"] if str(t).lower() not in UNNAMED_ROOMS}
    t = _tell(speech, nouns, vectors, rooms)
    told = t.told
    recall = _ratio(len(told & reachable.keys()), len(reachable))
    precision = _ratio(t.matched, t.object_nouns)
    if recall is None:
        f1 = None
    elif precision is None or precision + recall == 0:
        f1 = 0.0
    else:
        f1 = 2 * precision * recall / (precision + recall)
    twice = [n for n in t.named_by.values() if len(n) >= 2]
    n_caps = len(speech.captions)
    return HouseScores(
        episode=speech.episode, told_recall=recall, told_precision=precision, house_f1=f1,
        rooms_told=_ratio(len(t.rooms_told), len(rooms)) if n_caps else None,
        consistency=_ratio(sum(len(set(n)) == 1 for n in twice), len(twice)),
        repetition=_ratio(t.repeats, n_caps), told=len(told & reachable.keys()), house_instances=len(reachable))


def has_house(episodes: Sequence[EpisodeSpeech]) -> bool:
    """Whether every episode's speech carries what Table III needs (version-4 records)."""
    return bool(episodes) and all(e.house is not None and all(c.instances is not None for c in e.captions)
                                  for e in episodes)


def score_houses(episodes: Sequence[EpisodeSpeech], vectors: WordVectors | None = None) -> list[HouseScores]:
    """Table III of every episode; spaCy parses all captions in one batched pass."""
    vectors = vectors or WordVectors.glove()
    all_nouns = extract_nouns([c.text for e in episodes for c in e.captions])
    out, k = [], 0
    for e in episodes:
        out.append(score_house(e, all_nouns[k:k + len(e.captions)], vectors))
        k += len(e.captions)
    return out


def house_values(scores: Sequence[HouseScores]) -> dict[str, list[float | None]]:
    """Each Table III column per episode, in the episodes' order (``None`` where undefined)."""
    return {key: [getattr(s, key) for s in scores] for key in TABLE_THREE}


def summarise_houses(scores: Sequence[HouseScores]) -> dict[str, Summary]:
    """Each Table III column's mean and 95 % interval over the episodes where it is defined."""
    return {key: mean_ci95(values) for key, values in house_values(scores).items()}


def house_columns(speech: Sequence[EpisodeSpeech], vectors: WordVectors | None = None
                  ) -> dict[str, list[float | None]]:
    """Table III's per-episode values of one speaker column (:func:`house_values`), or ``{}``
    for older records."""
    if not has_house(speech):
        return {}
    return house_values(score_houses(speech, vectors))


__all__ = ["NAME_SIMILARITY", "TABLE_THREE", "TOLD_FRACTION", "House", "HouseScores", "has_house", "house_columns",
           "house_values", "names", "object_nouns", "room_named", "score_house", "score_houses", "summarise_houses",
           "told_about"]
