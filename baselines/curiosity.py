"""Curiosity without the repeated-action penalty (Table I), on RGB, depth or RGB + depth."""

from __future__ import annotations

from pathlib import Path

from baselines.policy import CHECKPOINTS, PolicyAgent


def make_agent(modality: str = "rgbd", checkpoint: str | Path | None = None,
               deterministic: bool = False, device: str = "cpu") -> PolicyAgent:
    """The curiosity agent; by default the shipped checkpoint of ``modality`` (``device``: where
    the policy runs, set by ``ex2-bench --device``)."""
    if modality not in ("rgbd", "rgb", "depth"):
        raise ValueError(f"modality={modality!r}: expected rgbd, rgb or depth (the inputs the curiosity agents "
                         "were trained on)")
    path = Path(checkpoint) if checkpoint else CHECKPOINTS / f"curiosity-{modality}.pt"
    return PolicyAgent(path, modality=modality, deterministic=deterministic, device=device)
