"""Agents that act with a trained PPO policy (``baselines.curiosity``, ``baselines.ex2``).

A shipped checkpoint is a pair: ``NAME.zip``, the stable-baselines3 policy (``policy.save``,
weights only, no optimiser), and ``NAME.json``, its metadata: format version, modality, the
curiosity configuration, training steps, seed, the command that produced it and its wall time.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ex2_gym.wrappers import MODALITIES, PAPER_STACK, FrameStack

CHECKPOINT_FORMAT = "ex2-policy"
CHECKPOINT_VERSION = 1
CHECKPOINTS = Path(__file__).parent / "checkpoints"


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or does not fit the agent."""


def read_metadata(path: Path) -> dict[str, Any]:
    meta_path = path.with_suffix(".json")
    if not path.is_file() or not meta_path.is_file():
        raise CheckpointError(
            f"checkpoint {path} (and its {meta_path.name}) not found; train one with ex2-train "
            "or pass checkpoint=PATH"
        )
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{meta_path}: not valid JSON ({exc})") from None
    if meta.get("format") != CHECKPOINT_FORMAT or meta.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{meta_path}: expected format {CHECKPOINT_FORMAT!r} version {CHECKPOINT_VERSION}, got "
            f"{meta.get('format')!r} version {meta.get('version')!r}"
        )
    return meta


class PolicyAgent:
    """Preprocesses raw observations like training did (gray/depth, 84x84, stack of 4) and
    samples the policy's action with a generator seeded at every reset."""

    def __init__(self, checkpoint: str | Path, modality: str | None = None, deterministic: bool = False,
                 resolution: tuple[int, int] | None = None) -> None:
        from stable_baselines3.common.policies import ActorCriticCnnPolicy

        path = Path(checkpoint)
        meta = read_metadata(path)
        self.metadata = meta
        self.modality = meta["modality"]
        if modality is not None and modality != self.modality:
            raise CheckpointError(
                f"checkpoint {path} was trained on modality {self.modality!r}, not {modality!r}; "
                "pass the checkpoint trained for that modality"
            )
        try:
            self.policy = ActorCriticCnnPolicy.load(str(path), device="cpu")
        except Exception as exc:  # SB3 raises many types for a bad zip
            raise CheckpointError(f"{path}: cannot load the policy ({type(exc).__name__}: {exc})") from None
        expected = (len(MODALITIES[self.modality]) * PAPER_STACK, 84, 84)
        if tuple(self.policy.observation_space.shape) != expected:
            raise CheckpointError(
                f"{path}: policy expects observations {self.policy.observation_space.shape}, the "
                f"{self.modality!r} modality gives {expected}"
            )
        self.policy.set_training_mode(False)
        self.deterministic = deterministic
        self._resolution = resolution
        self._stack: FrameStack | None = None
        self._rng = np.random.default_rng(0)
        self._first = True

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._first = True

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        import torch

        if self._stack is None:
            h, w = observation["rgb"].shape[:2]
            self._stack = FrameStack(h, w, modality=self.modality)
        x = self._stack.reset(observation) if self._first else self._stack.step(observation)
        self._first = False
        with torch.no_grad():
            obs_t, _ = self.policy.obs_to_tensor(x)
            probs = self.policy.get_distribution(obs_t).distribution.probs[0].numpy().astype(np.float64)
        if self.deterministic:
            return int(np.argmax(probs))
        return int(self._rng.choice(len(probs), p=probs / probs.sum()))
