"""The simulator: renderer, body and top-down map over a ``Scene``. No Gymnasium here."""

from __future__ import annotations

from ex2_gym.sim.body import Action, AgentConfig, Body
from ex2_gym.sim.renderer import MAX_DEPTH, CameraConfig, Frame, Renderer
from ex2_gym.sim.simulator import Simulator
from ex2_gym.sim.topdown import SEEN_RANGE, TopDownMap

__all__ = [
           "MAX_DEPTH",
           "SEEN_RANGE",
           "Action",
           "AgentConfig",
           "Body",
           "CameraConfig",
           "Frame",
           "Renderer",
           "Simulator",
           "TopDownMap",
]
