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


class Body:
    """Moves a pose ``(x, y, yaw)`` on a navigable map."""

    def __init__(self, navmap: NavigableMap, config: AgentConfig) -> None:
        self.config = config
        self.navmap = navmap
        self._ok = navmap.navigable()
        gy, gx = np.gradient(navmap.clearance())
        self._grad = np.stack([gx, gy], axis=-1)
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

    def _segment_clear(self, x: float, y: float, dx: float, dy: float, n: int) -> bool:
        k = np.arange(1, n + 1)
        c = np.floor((x + k * dx - self._ox) * self._inv_cell).astype(np.intp)
        r = np.floor((y + k * dy - self._oy) * self._inv_cell).astype(np.intp)
        if c.min() < 0 or r.min() < 0 or c.max() >= self._cols or r.max() >= self._rows:
            return False
        return bool(self._ok[r, c].all())

    def step(self, x: float, y: float, yaw: float, action: int) -> tuple[float, float, float, bool]:
        """Apply an action; return the new pose and whether the body collided."""
        if action == Action.TURN_LEFT:
            return x, y, _wrap(yaw + self.config.turn_angle), False
        if action == Action.TURN_RIGHT:
            return x, y, _wrap(yaw - self.config.turn_angle), False
        dist = self.config.forward_step
        n_sub = max(1, int(math.ceil(dist / (0.5 * self.navmap.cell))))
        dx, dy = math.cos(yaw) * dist / n_sub, math.sin(yaw) * dist / n_sub
        if self._segment_clear(x, y, dx, dy, n_sub):  # the common case: nothing in the way
            return x + n_sub * dx, y + n_sub * dy, yaw, False
        collided = False
        for _ in range(n_sub):
            if self.can_stand(x + dx, y + dy):
                x, y = x + dx, y + dy
                continue
            collided = True
            moved = False
            rc = self._cell(x, y)
            if rc is not None:
                nx, ny = self._grad[rc]
                norm = math.hypot(nx, ny)
                if norm > 1e-9:
                    nx, ny = nx / norm, ny / norm
                    dot = dx * nx + dy * ny
                    if dot < 0:
                        tx, ty = dx - dot * nx, dy - dot * ny
                        if self.can_stand(x + tx, y + ty):
                            x, y, moved = x + tx, y + ty, True
            if not moved:
                for tx, ty in ((dx, 0.0), (0.0, dy)):
                    if abs(tx) + abs(ty) > 1e-12 and self.can_stand(x + tx, y + ty):
                        x, y = x + tx, y + ty
                        break
        return x, y, yaw, collided


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
