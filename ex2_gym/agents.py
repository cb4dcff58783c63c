"""The agent protocol that ``ex2-bench`` drives, and loading agents by module path.

An agent module exposes ``make_agent(**options) -> Agent``; ``--agent`` names the module
(``baselines.ex2``) or a factory inside it (``my_pkg.agents:make_fast``). An agent is reset
with a seed at the start of every episode and then acts on the environment's raw observation
(``rgb``, ``depth``) and info dict; given the seed and the observations, its actions must be
deterministic (draw randomness only from a generator seeded in ``reset``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Agent(Protocol):
    """What ``ex2-bench`` needs of an agent."""

    def reset(self, seed: int) -> None:
        """Start an episode; seed every source of randomness from ``seed``."""

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        """The action (0 forward, 1 left, 2 right) for this step."""


class AgentLoadError(ValueError):
    """``--agent`` names nothing loadable: says what was tried and how to fix it."""


def load_agent(spec: str, **options: Any) -> Agent:
    """Import ``module`` or ``module:factory`` and build the agent."""
    module_name, _, attr = spec.partition(":")
    if not module_name:
        raise AgentLoadError(f"--agent {spec!r}: expected a module path like baselines.ex2 or module:factory")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise AgentLoadError(f"--agent {spec!r}: cannot import {module_name!r} ({exc})") from None
    name = attr or "make_agent"
    factory: Callable[..., Any] | None = getattr(module, name, None)
    if not callable(factory):
        raise AgentLoadError(
            f"--agent {spec!r}: module {module_name!r} has no callable {name!r}; an agent module "
            "defines make_agent(**options) returning an object with reset(seed) and act(observation, info)"
        )
    agent = factory(**options)
    if not isinstance(agent, Agent):
        raise AgentLoadError(
            f"--agent {spec!r}: {name}() returned {type(agent).__name__}, which lacks reset(seed) "
            "and act(observation, info)"
        )
    return agent
