"""Caption scorers of the eX² paper (Section IV-B, Table II): coverage, diversity, loquacity.

Notation: ``n`` is the noun set of a caption (``ex2_gym.metrics.language``), ``c*`` the set of
ground-truth categories in view.

- **Intersection score** I(A, B): the optimal one-to-one assignment between A and B found by
  the Hungarian algorithm (``scipy.optimize.linear_sum_assignment``, maximising); I is the
  sum of the assigned *profits*. By default a profit is the GloVe cosine similarity clipped
  at 0 (``profit_threshold=None``); with ``profit_threshold=τ`` a similarity below τ gives 0.
  Identical words have profit 1, so I(A, A) = #A.
- **Coverage** Cov(n, c*) = I(n, c*) / #c*. Cov>p% keeps in c* only the categories whose pixels
  cover more than p% of the image (p in 1, 3, 5, 10). c* is drawn from the 15 speaker
  categories by default, or from every mpcat40 object category.
- **Diversity** Div(n_t, n_{t+1}) = 1 − I(n_t, n_{t+1}) / (#n_t + #n_{t+1} − I(n_t, n_{t+1}))
  for consecutive captions of an episode (a soft Jaccard distance).
- **Loquacity**: the number of captions in an episode.
- **Precision** P(n, c*) = I(n, c*) / #n, this benchmark's addition to the paper's measures:
  the share of the caption's nouns that match something in view (coverage is recall-like, so
  a caption that lists many common nouns covers a lot while being mostly wrong). P>p% uses
  the same c* as Cov>p%; a caption without nouns has no precision; nouns with nothing in view
  give P = 0. **F1** = 2 P Cov / (P + Cov) per caption where both are defined (0 when both
  are 0).

Edge cases (each tested):

- a caption without nouns: I = 0, so its coverage is 0 when c* is not empty;
- an empty c*: the caption is left out of that Cov>p% mean and counted in ``skipped``;
- two captions without nouns: Div = 0 (nothing differs); one empty and one not: Div = 1;
- an episode with fewer than two captions has no diversity (``None``), and one without
  captions no coverage (``None``); both are left out of the means over episodes;
- repeated nouns count once (noun sets); words without a GloVe vector only match themselves.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from scipy.optimize import linear_sum_assignment

from ex2_gym.metrics.language import WordVectors, extract_nouns
from ex2_gym.metrics.stats import Summary, mean_ci95
from ex2_gym.taxonomy import OBJECT_CATEGORIES, SPEAKER_CATEGORIES

AREA_THRESHOLDS: Final[tuple[float, ...]] = (0.01, 0.03, 0.05, 0.10)


def coverage_key(threshold: float) -> str:
    """``0.03`` -> ``"cov>3%"``."""
    return f"cov>{threshold * 100:g}%"


def precision_key(threshold: float) -> str:
    """``0.03`` -> ``"p>3%"``."""
    return f"p>{threshold * 100:g}%"


def f1_key(threshold: float) -> str:
    """``0.03`` -> ``"f1>3%"``."""
    return f"f1>{threshold * 100:g}%"


def precision(nouns: Iterable[str], categories: Iterable[str], vectors: WordVectors,
              profit_threshold: float | None = None) -> float | None:
    """P(n, c*) = I(n, c*) / #n; ``None`` for a caption without nouns."""
    ns = set(nouns)
    if not ns:
        return None
    return intersection_score(ns, categories, vectors, profit_threshold) / len(ns)


def f1_score(p: float | None, cov: float | None) -> float | None:
    """2 P Cov / (P + Cov); ``None`` unless both are defined."""
    if p is None or cov is None:
        return None
    return 0.0 if p + cov <= 0 else 2 * p * cov / (p + cov)


@dataclass(frozen=True)
class CaptionScoring:
    """How captions are scored (every field is written into the results)."""

    categories: tuple[str, ...] = SPEAKER_CATEGORIES
    thresholds: tuple[float, ...] = AREA_THRESHOLDS
    profit_threshold: float | None = None

    @classmethod
    def all_objects(cls) -> CaptionScoring:
        """c* from every mpcat40 object category instead of the 15 speaker ones."""
        return cls(categories=OBJECT_CATEGORIES)


def _assignment(profit: np.ndarray, profit_threshold: float | None) -> float:
    if profit.size == 0:
        return 0.0
    if profit_threshold is None:
        profit = np.maximum(profit, 0.0)
    else:
        profit = np.where(profit >= profit_threshold, profit, 0.0)
    if 1 in profit.shape:  # one word on a side: the best single match
        return float(profit.max())
    rows, cols = linear_sum_assignment(profit, maximize=True)
    return float(profit[rows, cols].sum())


def intersection_score(a: Iterable[str], b: Iterable[str], vectors: WordVectors,
                       profit_threshold: float | None = None) -> float:
    """I(A, B): the maximal total profit of a one-to-one assignment (module docstring)."""
    sa, sb = sorted(set(a)), sorted(set(b))
    if not sa or not sb:
        return 0.0
    return _assignment(vectors.similarity(sa, sb), profit_threshold)


def coverage(nouns: Iterable[str], categories: Iterable[str], vectors: WordVectors,
             profit_threshold: float | None = None) -> float | None:
    """Cov(n, c*) = I(n, c*) / #c*; ``None`` when c* is empty."""
    cs = set(categories)
    if not cs:
        return None
    return intersection_score(nouns, cs, vectors, profit_threshold) / len(cs)


def diversity(a: Iterable[str], b: Iterable[str], vectors: WordVectors,
              profit_threshold: float | None = None) -> float:
    """Div(n_t, n_{t+1}) = 1 − I / (#n_t + #n_{t+1} − I); 0 for two empty sets."""
    sa, sb = set(a), set(b)
    return _diversity_from(len(sa), len(sb), intersection_score(sa, sb, vectors, profit_threshold))


def _diversity_from(na: int, nb: int, i: float) -> float:
    union = na + nb - i
    if union <= 1e-12:
        return 0.0
    return float(min(max(1.0 - i / union, 0.0), 1.0))


@dataclass(frozen=True)
class Caption:
    """One utterance: the step it was said at, its text, and the view's pixel fraction per
    mpcat40 category name; from version-4 records also its view's speaker-category instances
    ``(id, category, fraction)`` and the room the agent stood in (Table III,
    :mod:`ex2_gym.metrics.house`)."""

    step: int
    text: str
    category_fractions: dict[str, float]
    instances: tuple[tuple[int, str, float], ...] | None = None
    room: int | None = None


@dataclass(frozen=True)
class EpisodeSpeech:
    """An episode's speech and, from version-4 records, the part of its house it could reach
    (``{"rooms": [[id, type], ...], "instances": [[id, category], ...]}``)."""

    episode: str
    captions: tuple[Caption, ...]
    house: dict[str, Any] | None = None


@dataclass
class EpisodeScores:
    """Per-episode values; ``None`` where a measure is undefined (see the module docstring)."""

    episode: str
    coverage: dict[str, float | None]
    skipped: dict[str, int]
    diversity: float | None
    loquacity: int
    nouns: list[list[str]] = field(default_factory=list)
    precision: dict[str, float | None] = field(default_factory=dict)
    f1: dict[str, float | None] = field(default_factory=dict)


def score_episodes(episodes: Sequence[EpisodeSpeech], scoring: CaptionScoring = CaptionScoring(),
                   vectors: WordVectors | None = None) -> list[EpisodeScores]:
    """Score every episode; spaCy parses all captions in one batched pass."""
    vectors = vectors or WordVectors.glove()
    texts = [c.text for e in episodes for c in e.captions]
    all_nouns = extract_nouns(texts)
    out: list[EpisodeScores] = []
    k = 0
    pt = scoring.profit_threshold
    cat_rows = vectors.rows(scoring.categories)
    lowest = min(scoring.thresholds) if scoring.thresholds else 0.0
    for ep in episodes:
        nouns = all_nouns[k:k + len(ep.captions)]
        k += len(ep.captions)
        noun_rows = [vectors.rows(sorted(n)) for n in nouns]
        values: dict[str, list[float]] = {coverage_key(th): [] for th in scoring.thresholds}
        precs: dict[str, list[float]] = {precision_key(th): [] for th in scoring.thresholds}
        f1s: dict[str, list[float]] = {f1_key(th): [] for th in scoring.thresholds}
        for cap, rows, ns in zip(ep.captions, noun_rows, nouns):
            frac = np.array([cap.category_fractions.get(c, 0.0) for c in scoring.categories])
            in_view = np.flatnonzero(frac > lowest)
            if len(in_view) == 0:
                for th in scoring.thresholds:
                    if ns:
                        precs[precision_key(th)].append(0.0)
                continue
            sims = vectors.similarity_rows(rows, cat_rows[in_view])  # once per caption
            for th in scoring.thresholds:
                keep = frac[in_view] > th
                n_cat = int(keep.sum())
                i = _assignment(sims[:, keep], pt) if n_cat else 0.0
                c = i / n_cat if n_cat else None
                p = i / len(ns) if ns else None
                if c is not None:
                    values[coverage_key(th)].append(c)
                if p is not None:
                    precs[precision_key(th)].append(p)
                f = f1_score(p, c)
                if f is not None:
                    f1s[f1_key(th)].append(f)
        cov = {key: (float(np.mean(v)) if v else None) for key, v in values.items()}
        skipped = {key: len(ep.captions) - len(v) for key, v in values.items()}
        divs = [_diversity_from(len(a), len(b), _assignment(vectors.similarity_rows(a, b), pt))
                for a, b in itertools.pairwise(noun_rows)]
        out.append(EpisodeScores(
            episode=ep.episode, coverage=cov, skipped=skipped,
            diversity=float(np.mean(divs)) if divs else None, loquacity=len(ep.captions),
            nouns=[sorted(n) for n in nouns],
            precision={k: (float(np.mean(v)) if v else None) for k, v in precs.items()},
            f1={k: (float(np.mean(v)) if v else None) for k, v in f1s.items()},
        ))
    return out


def episode_values(scores: Sequence[EpisodeScores], scoring: CaptionScoring = CaptionScoring()
                   ) -> dict[str, list[float | None]]:
    """Every measure of :func:`summarise` per episode, in the episodes' order: Cov>p%, P>p%,
    F1>p%, div, loquacity (``None`` where undefined)."""
    out: dict[str, list[float | None]] = {coverage_key(th): [s.coverage[coverage_key(th)] for s in scores]
                                          for th in scoring.thresholds}
    for th in scoring.thresholds:
        out[precision_key(th)] = [s.precision.get(precision_key(th)) for s in scores]
        out[f1_key(th)] = [s.f1.get(f1_key(th)) for s in scores]
    out["div"] = [s.diversity for s in scores]
    out["loquacity"] = [float(s.loquacity) for s in scores]
    return out


def summarise(scores: Sequence[EpisodeScores], scoring: CaptionScoring = CaptionScoring()
              ) -> dict[str, Summary]:
    """Means with 95% CIs over episodes of every measure (:func:`episode_values`)."""
    return {key: mean_ci95(values) for key, values in episode_values(scores, scoring).items()}
