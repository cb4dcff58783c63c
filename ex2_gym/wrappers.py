"""The paper's observation preprocessing for the navigation agents, as Gymnasium wrappers.

eX² (Section III-A) feeds its policy and curiosity models grayscale RGB plus depth, cropped and
resized to 84x84, stacked over the last 4 steps. :func:`paper_preprocessing` composes:

1. :class:`GrayDepth84`: RGB to grayscale (ITU-R BT.601 luma) and depth to 0..255, a centre
   crop to a square, a bilinear resize to 84x84, as ``uint8 (2, 84, 84)`` channels-first;
2. Gymnasium's ``FrameStackObservation`` over 4 steps (at reset, the first observation
   fills the stack, as in Atari-style stacking);
3. Gymnasium's ``ReshapeObservation`` to ``uint8 (8, 84, 84)``, frames oldest first, each as
   (gray, depth): an image that stable-baselines3's ``CnnPolicy`` reads channels-first.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FrameStackObservation, ReshapeObservation

PAPER_SIZE = 84
PAPER_STACK = 4
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _resize_weights(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices and weights of a bilinear resize along one axis (pixel-centre aligned)."""
    pos = (np.arange(n_out) + 0.5) * n_in / n_out - 0.5
    pos = np.clip(pos, 0.0, n_in - 1.0)
    i0 = np.floor(pos).astype(np.intp)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, (pos - i0).astype(np.float32)


class GrayDepth84(gym.ObservationWrapper[np.ndarray, int, dict[str, np.ndarray]]):
    """``Dict(rgb, depth)`` -> ``uint8 (2, size, size)``: grayscale and depth, cropped, resized."""

    def __init__(self, env: gym.Env[dict[str, np.ndarray], int], size: int = PAPER_SIZE) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or "rgb" not in space.spaces or "depth" not in space.spaces:
            raise ValueError(
                f"GrayDepth84 needs an observation Dict with 'rgb' and 'depth', got {space}; "
                "make the env with sensors=('rgb', 'depth')"
            )
        h, w = space["rgb"].shape[:2]
        side = min(h, w)
        self._crop = ((h - side) // 2, (w - side) // 2, side)
        self._rows = _resize_weights(side, size)
        self._cols = _resize_weights(side, size)
        self.observation_space = spaces.Box(0, 255, (2, size, size), np.uint8)

    def _resize(self, img: np.ndarray) -> np.ndarray:
        r0, r1, wr = self._rows
        c0, c1, wc = self._cols
        rows = img[r0] * (1 - wr)[:, None] + img[r1] * wr[:, None]
        return rows[:, c0] * (1 - wc) + rows[:, c1] * wc

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        top, left, side = self._crop
        rgb = observation["rgb"][top:top + side, left:left + side].astype(np.float32)
        gray = rgb @ _LUMA
        depth = observation["depth"][top:top + side, left:left + side, 0] * 255.0
        out = np.stack([self._resize(gray), self._resize(depth)])
        return (np.clip(out, 0.0, 255.0) + 0.5).astype(np.uint8)


def paper_preprocessing(env: gym.Env[Any, Any], size: int = PAPER_SIZE, stack: int = PAPER_STACK
                        ) -> gym.Env[np.ndarray, Any]:
    """Wrap an ``ExploreExplain-v0`` env with the paper's preprocessing (module docstring)."""
    if stack < 1:
        raise ValueError(f"stack={stack!r}: expected at least 1 frame")
    wrapped = FrameStackObservation(GrayDepth84(env, size), stack_size=stack, padding_type="reset")
    return ReshapeObservation(wrapped, (2 * stack, size, size))
