"""N-gram caption metrics: CIDEr-D (Vedantam et al., CVPR 2015) and BLEU-4 (Papineni et al.,
ACL 2002), as the COCO caption evaluation computes them, on pre-tokenised captions
(lower-case words separated by spaces: the house captions need no tokenizer).

**CIDEr-D.** For n = 1..4, a caption is a vector of its n-grams weighted by TF-IDF: the term
count times log(N / df), with N the number of images and df the number of images whose
references contain the n-gram. The score of a candidate c against the references S of its
image is

    CIDEr-D_n(c, S) = 10 / |S| · Σ_s exp(−(ℓ(c) − ℓ(s))² / 2σ²) · Σ_g min(g_c, g_s) g_s / (‖g_c‖ ‖g_s‖)

(σ = 6, ℓ the length in words, the clipped numerator as in the COCO code) averaged over n.
:class:`CiderD` takes its document frequencies either from the references being scored (the
COCO evaluation) or frozen from a training set (self-critical training's reward, so that the
reward of a caption does not depend on the batch).

**BLEU-4.** Corpus-level modified n-gram precision with the brevity penalty against the
closest reference length, as the COCO code.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

N_MAX = 4
SIGMA = 6.0


def ngrams(words: Sequence[str], n_max: int = N_MAX) -> Counter[tuple[str, ...]]:
    """Counts of every n-gram of ``words`` for n = 1..``n_max``."""
    out: Counter[tuple[str, ...]] = Counter()
    for n in range(1, n_max + 1):
        for i in range(len(words) - n + 1):
            out[tuple(words[i:i + n])] += 1
    return out


class CiderD:
    """CIDEr-D with document frequencies from ``references`` (one list of captions per image)."""

    def __init__(self, references: Iterable[Sequence[str]], sigma: float = SIGMA) -> None:
        self.sigma = sigma
        self.df: defaultdict[tuple[str, ...], float] = defaultdict(float)
        count = 0
        for refs in references:
            count += 1
            for gram in {g for r in refs for g in ngrams(r.split())}:
                self.df[gram] += 1.0
        self.log_n = math.log(float(max(count, 1)))

    def _vector(self, caption: str) -> tuple[list[dict[tuple[str, ...], float]], list[float], int]:
        counts = ngrams(caption.split())
        vec: list[dict[tuple[str, ...], float]] = [{} for _ in range(N_MAX)]
        norm = [0.0] * N_MAX
        length = 0
        for gram, tf in counts.items():
            n = len(gram) - 1
            w = float(tf) * (self.log_n - math.log(max(1.0, self.df.get(gram, 0.0))))
            vec[n][gram] = w
            norm[n] += w * w
            if n == 1:
                length += tf
        return vec, [math.sqrt(x) for x in norm], length

    def _sim(self, hyp: tuple[Any, ...], ref: tuple[Any, ...]) -> float:
        (vh, nh, lh), (vr, nr, lr) = hyp, ref
        penalty = math.exp(-((lh - lr) ** 2) / (2.0 * self.sigma ** 2))
        total = 0.0
        for n in range(N_MAX):
            val = sum(min(w, vr[n].get(g, 0.0)) * vr[n].get(g, 0.0) for g, w in vh[n].items())
            if nh[n] != 0 and nr[n] != 0:
                val /= nh[n] * nr[n]
            total += val * penalty
        return total

    def score(self, candidate: str, references: Sequence[str]) -> float:
        """CIDEr-D of one candidate against its image's references."""
        hyp = self._vector(candidate)
        sims = [self._sim(hyp, self._vector(r)) for r in references]
        return 10.0 * (sum(sims) / len(sims)) / N_MAX if sims else 0.0

    def corpus(self, candidates: Sequence[str], references: Sequence[Sequence[str]]) -> tuple[float, list[float]]:
        """Mean CIDEr-D over images and the per-image scores."""
        scores = [self.score(c, r) for c, r in zip(candidates, references)]
        return (sum(scores) / len(scores) if scores else 0.0), scores


def cider_d(candidates: Sequence[str], references: Sequence[Sequence[str]]) -> tuple[float, list[float]]:
    """CIDEr-D as the COCO evaluation computes it: document frequencies from ``references``."""
    return CiderD(references).corpus(candidates, references)


def bleu(candidates: Sequence[str], references: Sequence[Sequence[str]], n_max: int = N_MAX) -> list[float]:
    """Corpus BLEU-1..``n_max`` (closest reference length), as the COCO evaluation."""
    guess, correct = [0] * n_max, [0] * n_max
    test_len = ref_len = 0
    for cand, refs in zip(candidates, references):
        words = cand.split()
        counts = ngrams(words, n_max)
        max_ref: Mapping[tuple[str, ...], int] = Counter()
        lengths = []
        for r in refs:
            rw = r.split()
            lengths.append(len(rw))
            for g, c in ngrams(rw, n_max).items():
                max_ref[g] = max(max_ref.get(g, 0), c)  # type: ignore[index]
        test_len += len(words)
        ref_len += min((abs(length - len(words)), length) for length in lengths)[1]
        for k in range(n_max):
            guess[k] += max(0, len(words) - k)
        for g, c in counts.items():
            correct[len(g) - 1] += min(max_ref.get(g, 0), c)
    tiny, small = 1e-15, 1e-9
    out, product = [], 1.0
    for k in range(n_max):
        product *= (correct[k] + tiny) / (guess[k] + small)
        out.append(product ** (1.0 / (k + 1)))
    ratio = (test_len + tiny) / (ref_len + small)
    if ratio < 1:
        out = [b * math.exp(1 - 1 / ratio) for b in out]
    return out


__all__ = ["CiderD", "bleu", "cider_d", "ngrams"]
