"""The paper's observation preprocessing for the navigation agents, as Gymnasium wrappers.

eX² (Section III-A) feeds its policy and curiosity models grayscale RGB plus depth, cropped and
resized to 84x84, stacked over the last 4 steps. :func:`paper_preprocessing` composes:

1. :class:`GrayDepth84` (:class:`GrayDepth` per frame): RGB to grayscale (ITU-R BT.601
   luma) and depth to 0..255, a centre crop to a square, a bilinear resize to 84x84, as
   ``uint8 (2, 84, 84)`` channels-first;
2. Gymnasium's ``FrameStackObservation`` over 4 steps (at reset, the first observation
   fills the stack, as in Atari-style stacking);
3. Gymnasium's ``ReshapeObservation`` to ``uint8 (8, 84, 84)``, frames oldest first, each as
   (gray, depth): an image that stable-baselines3's ``CnnPolicy`` reads channels-first.

:class:`FrameStack` gives agents the same arrays from raw observations.

:class:`PolicyInputs` adds what a policy needs beside the image to tell a wall from a corridor
and a reversal from a turn: its own last actions (one-hot each) and whether the last move
collided (non-privileged, as Habitat's exploration tasks allow; exploring_exploration's
policies embed the same two signals). With the last :data:`PENALTY_HISTORY` actions the policy
sees how long its current run of one action is, which the repeated-action penalty of Eq. 9
depends on; with one action it cannot tell a run of 4 from a run of 5 and pays for it (see
``baselines/checkpoints/README.md``). :func:`policy_state` builds that vector for agents;
:data:`POLICY_INPUTS` names the layouts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FrameStackObservation, ReshapeObservation

PAPER_SIZE = 84
PAPER_STACK = 4
#: Observation modalities of the paper's Table I: the channels each frame keeps.
MODALITIES: dict[str, tuple[int, ...]] = {"rgbd": (0, 1), "rgb": (0,), "depth": (1,)}
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _resize_weights(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices and weights of a bilinear resize along one axis (pixel-centre aligned)."""
    pos = (np.arange(n_out) + 0.5) * n_in / n_out - 0.5
    pos = np.clip(pos, 0.0, n_in - 1.0)
    i0 = np.floor(pos).astype(np.intp)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, (pos - i0).astype(np.float32)


def _channels(modality: str) -> tuple[int, ...]:
    if modality not in MODALITIES:
        raise ValueError(f"modality={modality!r}: expected one of {', '.join(MODALITIES)}")
    return MODALITIES[modality]


class GrayDepth:
    """The per-frame preprocessing: ``rgb (H, W, 3) uint8`` and ``depth (H, W, 1)`` in [0, 1] ->
    ``uint8 (C, size, size)`` (grayscale, depth · 255; ``modality`` keeps both or one),
    centre-cropped to a square and resized bilinearly."""

    def __init__(self, height: int, width: int, size: int = PAPER_SIZE, modality: str = "rgbd") -> None:
        self.channels = _channels(modality)
        side = min(height, width)
        self.shape = (height, width)
        self.size = size
        self._crop = ((height - side) // 2, (width - side) // 2, side)
        self._rows = _resize_weights(side, size)
        self._cols = _resize_weights(side, size)

    def _resize(self, img: np.ndarray) -> np.ndarray:
        r0, r1, wr = self._rows
        c0, c1, wc = self._cols
        rows = img[r0] * (1 - wr)[:, None] + img[r1] * wr[:, None]
        return rows[:, c0] * (1 - wc) + rows[:, c1] * wc

    def __call__(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        top, left, side = self._crop
        planes = []
        if 0 in self.channels:
            planes.append(self._resize(rgb[top:top + side, left:left + side].astype(np.float32) @ _LUMA))
        if 1 in self.channels:
            planes.append(self._resize(depth[top:top + side, left:left + side, 0] * 255.0))
        return (np.clip(np.stack(planes), 0.0, 255.0) + 0.5).astype(np.uint8)


class FrameStack:
    """The last ``stack`` preprocessed frames as one ``uint8 (2 * stack, size, size)`` array,
    oldest first; at reset the first frame fills the stack (as ``paper_preprocessing`` does).
    For agents that receive the environment's raw observations (``ex2-bench``)."""

    def __init__(self, height: int, width: int, size: int = PAPER_SIZE, stack: int = PAPER_STACK,
                 modality: str = "rgbd") -> None:
        self.frame = GrayDepth(height, width, size, modality)
        self.stack = stack
        self._frames: list[np.ndarray] = []

    def reset(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        first = self.frame(observation["rgb"], observation["depth"])
        self._frames = [first] * self.stack
        return np.concatenate(self._frames)

    def step(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        self._frames = self._frames[1:] + [self.frame(observation["rgb"], observation["depth"])]
        return np.concatenate(self._frames)


class GrayDepth84(gym.ObservationWrapper[np.ndarray, int, dict[str, np.ndarray]]):
    """``Dict(rgb, depth)`` -> ``uint8 (2, size, size)``: :class:`GrayDepth` as a wrapper."""

    def __init__(self, env: gym.Env[dict[str, np.ndarray], int], size: int = PAPER_SIZE,
                 modality: str = "rgbd") -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or "rgb" not in space.spaces or "depth" not in space.spaces:
            raise ValueError(
                f"GrayDepth84 needs an observation Dict with 'rgb' and 'depth', got {space}; "
                "make the env with sensors=('rgb', 'depth')"
            )
        h, w = space["rgb"].shape[:2]
        self._frame: GrayDepth = GrayDepth(h, w, size, modality)
        self.observation_space = spaces.Box(0, 255, (len(self._frame.channels), size, size), np.uint8)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return self._frame(observation["rgb"], observation["depth"])


#: Run length after which Eq. 9's repeated-action penalty applies (``CuriosityConfig.penalty_after``).
PENALTY_HISTORY = 5

#: The policy input layouts: name -> how many of the agent's last actions its state vector
#: carries (0: the image alone, no state vector).
POLICY_INPUTS: dict[str, int] = {"image": 0, "image+state": 1, "image+history": PENALTY_HISTORY}

#: Length of :func:`policy_state` with one action (the ``image+state`` layout).
STATE_SIZE = 4


def state_size(history: int) -> int:
    """Length of :func:`policy_state` for ``history`` actions: 3 per action and the collision flag."""
    return 3 * history + 1


def policy_state(previous_actions: int | Sequence[int] | None, collision: bool, history: int = 1) -> np.ndarray:
    """``float32 (3 * history + 1,)``: one-hot of each of the last ``history`` actions, the most
    recent first (all zero where the episode is younger), then the collision flag of the last
    step. ``previous_actions`` is one action, a sequence oldest first, or ``None`` at reset."""
    if previous_actions is None:
        actions: list[int] = []
    elif isinstance(previous_actions, (int, np.integer)):
        actions = [int(previous_actions)]
    else:
        actions = [int(a) for a in previous_actions]
    out = np.zeros(state_size(history), dtype=np.float32)
    for k, action in enumerate(reversed(actions[-history:])):
        out[3 * k + action] = 1.0
    out[-1] = float(bool(collision))
    return out


class PolicyInputs(gym.Wrapper[dict[str, np.ndarray], int, np.ndarray, int]):
    """The preprocessed image as ``Dict(image=uint8 (C, 84, 84), state=float32 (3h + 1,))``,
    with ``state`` = :func:`policy_state` of the last ``history`` (h) actions and
    ``info["collision"]``."""

    def __init__(self, env: gym.Env[np.ndarray, int], history: int = 1) -> None:
        # gymnasium 1.x annotates Wrapper.__init__'s env and Wrapper.env with the wrapper's own
        # observation type; the inner env here yields arrays, this wrapper Dicts
        super().__init__(env)  # type: ignore[arg-type]
        if history < 1:
            raise ValueError(f"history={history!r}: expected at least 1 action")
        self.history = history
        self._actions: list[int] = []
        self.observation_space = spaces.Dict({  # type: ignore[assignment]  # a Space of Dicts
            "image": env.observation_space,
            "state": spaces.Box(0.0, 1.0, (state_size(history),), np.float32),
        })

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._actions = []
        return {"image": obs,  # type: ignore[dict-item]  # an array (see __init__)
                "state": policy_state(None, False, self.history)}, info

    def step(self, action: int) -> tuple[dict[str, np.ndarray], Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._actions = (self._actions + [int(action)])[-self.history:]
        return ({"image": obs,  # type: ignore[dict-item]  # an array (see __init__)
                 "state": policy_state(self._actions, info.get("collision", False), self.history)},
                reward, terminated, truncated, info)


def paper_preprocessing(env: gym.Env[Any, Any], size: int = PAPER_SIZE, stack: int = PAPER_STACK,
                        modality: str = "rgbd") -> gym.Env[np.ndarray, Any]:
    """Wrap an ``ExploreExplain-v0`` env with the paper's preprocessing (module docstring);
    ``modality`` ``"rgb"`` or ``"depth"`` keeps one channel per frame (Table I's ablations)."""
    if stack < 1:
        raise ValueError(f"stack={stack!r}: expected at least 1 frame")
    c = len(_channels(modality))
    wrapped = FrameStackObservation(GrayDepth84(env, size, modality), stack_size=stack, padding_type="reset")
    return ReshapeObservation(wrapped, (c * stack, size, size))
