"""Means over episodes with 95% confidence intervals, shared by every scorer."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Summary:
    """A mean over episodes with the half-width of its 95% confidence interval (Student t)."""

    mean: float | None
    ci95: float | None
    n: int


def mean_ci95(values: Iterable[float | None]) -> Summary:
    """Mean and 95% CI half-width of the defined values (``None`` ones left out)."""
    xs = np.array([v for v in values if v is not None], dtype=np.float64)
    if len(xs) == 0:
        return Summary(None, None, 0)
    if len(xs) == 1:
        return Summary(float(xs[0]), None, 1)
    from scipy.stats import t

    half = float(t.ppf(0.975, len(xs) - 1) * xs.std(ddof=1) / math.sqrt(len(xs)))
    return Summary(float(xs.mean()), half, len(xs))
