"""ex2-gym: *Explore and Explain* (Bigazzi et al., ICPR 2020) as a Gymnasium benchmark.

Importing the package registers ``ExploreExplain-v0`` and imports nothing heavy: the
simulator (Open3D) loads when an environment is made.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "ExploreExplain-v0"
EPISODE_STEPS = 1000

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="ex2_gym.env:ExploreExplainEnv",
        max_episode_steps=EPISODE_STEPS,
    )

__all__ = ["ENV_ID", "EPISODE_STEPS", "__version__"]
