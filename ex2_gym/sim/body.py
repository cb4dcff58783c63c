"""The agent's body: a vertical cylinder moving on the navigable map, sliding along obstacles.

The body's centre may stand on cells of :meth:`NavigableMap.navigable`, those whose clearance
(distance to the nearest blocked cell) exceeds the body radius plus half a cell's diagonal, so
that the cylinder never overlaps geometry wherever in the cell its centre is. A forward step is
cut into sub-steps of half a cell; a sub-step that would leave the navigable region is replaced
by its component tangent to the obstacle (the clearance gradient gives the obstacle's normal),
then by its axis components, as Habitat's navmesh ``try_step`` slides along walls. Any
replaced or refused sub-step sets the collision flag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ex2_gym.scenes.scene import NavigableMap


class Action(IntEnum):
    """The paper's discrete actions (Section III)."""

    MOVE_FORWARD = 0
    TURN_LEFT = 1
    TURN_RIGHT = 2


@dataclass(frozen=True)
class AgentConfig:
    """Body and motion parameters (metres, radians), Habitat-like defaults; 15° turns as in
    the paper."""

    forward_step: float = 0.25
    turn_angle: float = math.radians(15.0)
    body_radius: float = 0.18
    body_height: float = 1.5
    camera_height: float = 1.25

    def __post_init__(self) -> None:
        limits = {"forward_step": (0.0, 2.0), "turn_angle": (0.0, math.pi), "body_radius": (0.0, 1.0),
                  "body_height": (0.1, 3.0), "camera_height": (0.05, 3.0)}
        for name, (lo, hi) in limits.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo < v <= hi:
                raise ValueError(f"AgentConfig {name}={v!r}: expected a finite number in ({lo}, {hi}] "
                                 "(metres, radians)")
        if self.camera_height > self.body_height:
            raise ValueError(f"AgentConfig camera_height={self.camera_height!r} is above body_height="
                             f"{self.body_height!r}; the camera sits on the body")


class Body:
    """Moves a pose ``(x, y, yaw)`` on a navigable map."""

    def __init__(self, navmap: NavigableMap, config: AgentConfig) -> None:
        self.config = config
        self.navmap = navmap
        self._ok = navmap.navigable()
        gy, gx = np.gradient(navmap.clearance())
        self._grad = np.ascontiguousarray(np.stack([gx, gy], axis=-1), dtype=np.float64)
        self._ox, self._oy = navmap.origin
        self._inv_cell = 1.0 / navmap.cell
        self._rows, self._cols = self._ok.shape

    def _cell(self, x: float, y: float) -> tuple[int, int] | None:
        c = int(math.floor((x - self._ox) * self._inv_cell))
        r = int(math.floor((y - self._oy) * self._inv_cell))
        if 0 <= r < self._rows and 0 <= c < self._cols:
            return r, c
        return None

    def can_stand(self, x: float, y: float) -> bool:
        """Whether the body's centre may be at (x, y)."""
        rc = self._cell(x, y)
        return rc is not None and bool(self._ok[rc])

    def step(self, x: float, y: float, yaw: float, action: int,
             error: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[float, float, float, bool]:
        """Apply an action; return the new pose and whether the body collided. ``error``: the
        actuation error (metres along and across the heading, radians of heading) that
        :class:`ex2_gym.sim.noise.NoiseModel` draws; the body slides along obstacles on the
        noisy displacement as on a noise-free one."""
        along, across, heading = error
        if action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            turn = self.config.turn_angle if action == Action.TURN_LEFT else -self.config.turn_angle
            collided = False
            if along or across:
                x, y, collided = self._slide(x, y, yaw, along, across)
            return x, y, _wrap(yaw + turn + heading), collided
        x, y, collided = self._slide(x, y, yaw, self.config.forward_step + along, across)
        return x, y, _wrap(yaw + heading) if heading else yaw, collided

    def _slide(self, x: float, y: float, yaw: float, along: float, across: float) -> tuple[float, float, bool]:
        """Move by ``along`` and ``across`` the heading ``yaw``, in sub-steps of half a cell."""
        from ex2_gym.sim.kernels import slide_forward

        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = along * c - across * s, along * s + across * c
        n_sub = max(1, int(math.ceil(math.hypot(along, across) / (0.5 * self.navmap.cell))))
        x, y, collided = slide_forward(x, y, dx / n_sub, dy / n_sub, n_sub, self._ok, self._grad, self._ox,
                                       self._oy, self._inv_cell)
        return x, y, bool(collided)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
