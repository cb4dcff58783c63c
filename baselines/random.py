"""The random baseline: uniform random actions (Table I's first row)."""

from __future__ import annotations

from typing import Any

import numpy as np


class RandomAgent:
    """Draws each action uniformly from {forward, left, right} with a generator seeded per
    episode."""

    def __init__(self) -> None:
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return int(self._rng.integers(3))


def make_agent() -> RandomAgent:
    return RandomAgent()
