"""The coverage agent: eX²'s network, inputs and PPO settings (recipe v3), trained on the area
newly seen per step (the env's ``reward="coverage"``) instead of curiosity.

The reference of learned exploration with the same stack (exploring_exploration's coverage agent,
Ramakrishnan et al., IJCV 2021): if it does not see more than random, the stack cannot learn to
explore with any reward. The reward is used in training only; at test time it is an ordinary
agent that sees what every agent sees (RGB-D, and its own last actions and collision flag).
"""

from __future__ import annotations

from pathlib import Path

from baselines.policy import CHECKPOINTS, PolicyAgent


def make_agent(checkpoint: str | Path | None = None, deterministic: bool = False,
               device: str = "cpu") -> PolicyAgent:
    """The coverage agent; by default the shipped checkpoint ``baselines/checkpoints/coverage.pt``
    (``device``: where the policy runs, set by ``ex2-bench --device``)."""
    path = Path(checkpoint) if checkpoint else CHECKPOINTS / "coverage.pt"
    return PolicyAgent(path, modality="rgbd", deterministic=deterministic, device=device)
