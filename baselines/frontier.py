"""Frontier-based exploration (Yamauchi, CIRA 1997): a classical planner, no learning.

The reference agent of the field's exploration benchmarks (the frontier baseline of Active
Neural SLAM, Chaplot et al., ICLR 2020, and of exploring_exploration, Ramakrishnan et al., IJCV
2021). It uses only what every agent gets: the depth image, the odometry ``info["pose"]`` and
the bump sensor ``info["collision"]``.

Each step:

1. **Map.** Depth is back-projected with the camera's documented intrinsics (a pinhole of
   horizontal field of view ``hfov``, square pixels, planar z-depth normalised by the 10 m
   clip, the camera ``camera_height`` above the floor): a pixel (row i, column j) of an
   ``H x W`` image at depth z lies at ``z (f + r R + u U)`` from the camera, with
   ``r = (j + ½ − W/2) / fx``, ``u = (H/2 − i − ½) / fx`` and ``fx = (W/2) / tan(hfov/2)``.
   Points below :data:`FLOOR_BAND` are floor, points up to the body's height obstacles. On an
   occupancy grid of :data:`CELL` cells, each image column's ray is free from the camera to its
   nearest obstacle (or its farthest floor point, within :data:`MAX_RANGE`), and obstacle
   points mark their cells occupied. Cells within the body radius of an obstacle are not
   traversable.
2. **Frontier.** A breadth-first search over traversable free cells from the agent's cell
   finds the nearest frontier cell (free, next to an unknown cell) and the path to it.
3. **Follow.** The agent turns toward a waypoint a few cells along the path (15° turns) and
   steps forward once it faces it. A forward step that collides marks the cell ahead occupied,
   so the next search plans around it.

An episode starts with one 360° scan. When no frontier is reachable (the house is mapped, or
the map is wrong), the agent recovers in one of two ways (``recovery``):

- ``bump`` (the default, the board's ``frontier`` rows): the bump control's rule (forward until
  a collision, then a random turn), searching again after each turn;
- ``reset``: the costmap reset of ROS's navigation stack (its ``clear_costmap`` recovery): the map
  is forgotten and a new 360° scan starts a fresh one. Under the noisy setting
  (``ex2_gym.sim.noise``) the odometry drifts without bound, so a map built on it soon holds
  walls in the wrong place that close every path to a frontier; a fresh map is consistent again
  for a while. In a world without noise it only matters once the house is mapped.

Deterministic for a seed: the generator seeded in ``reset`` only draws the bump rule's turns.
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from numba import njit

FORWARD, LEFT, RIGHT = 0, 1, 2
CELL: Final[float] = 0.1  # m, occupancy grid cell
MAX_RANGE: Final[float] = 5.0  # m, depth beyond this range is not mapped
FLOOR_BAND: Final[float] = 0.1  # m, points lower than this are floor
GROW: Final[int] = 100  # cells added on each side when the map must grow
UNKNOWN, FREE, OCCUPIED = 0, 1, 2
TURN: Final[float] = math.radians(15.0)
WAYPOINT_CELLS: Final[int] = 4  # the waypoint followed is this many cells along the path
SCAN_STEPS: Final[int] = 24  # the first 360° scan, in 15° turns
RECOVERIES: Final[tuple[str, ...]] = ("bump", "reset")  # when no frontier is reachable (module docstring)


@njit(cache=True, nogil=True)
def _mark_rays(grid: np.ndarray, x0: float, y0: float, dx: np.ndarray, dy: np.ndarray, free_to: np.ndarray,
               ox: np.ndarray, oy: np.ndarray) -> None:
    """Mark cells free along each ray ``(dx, dy)`` (unit, in cells) from ``(x0, y0)`` (cells) up to
    ``free_to`` cells, never over an occupied cell; then mark the obstacle cells ``(ox, oy)``."""
    rows, cols = grid.shape
    for k in range(dx.shape[0]):
        n = int(free_to[k] / 0.5)
        for s in range(n + 1):
            gx = int(math.floor(x0 + dx[k] * 0.5 * s))
            gy = int(math.floor(y0 + dy[k] * 0.5 * s))
            if gx < 0 or gy < 0 or gx >= rows or gy >= cols:
                break
            if grid[gx, gy] == 2:
                break
            grid[gx, gy] = 1
    for k in range(ox.shape[0]):
        gx, gy = int(math.floor(ox[k])), int(math.floor(oy[k]))
        if 0 <= gx < rows and 0 <= gy < cols:
            grid[gx, gy] = 2


@njit(cache=True, nogil=True)
def _blocked(grid: np.ndarray, radius: int) -> np.ndarray:
    """Cells that are not traversable: not free, or within ``radius`` cells of an occupied one."""
    rows, cols = grid.shape
    out = grid != 1
    for i in range(rows):
        for j in range(cols):
            if grid[i, j] == 2:
                for di in range(-radius, radius + 1):
                    for dj in range(-radius, radius + 1):
                        if di * di + dj * dj <= radius * radius:
                            a, b = i + di, j + dj
                            if 0 <= a < rows and 0 <= b < cols:
                                out[a, b] = True
    return out


@njit(cache=True, nogil=True)
def _nearest_frontier(grid: np.ndarray, blocked: np.ndarray, si: int, sj: int, min_cells: int) -> np.ndarray:
    """Breadth-first search (8-connected) over traversable cells from ``(si, sj)``; returns the
    path to the nearest frontier cell at least ``min_cells`` steps away, as ``(n, 2)`` cell
    indices from the start (empty when none is reachable)."""
    rows, cols = grid.shape
    parent = np.full(rows * cols, -1, dtype=np.int64)
    depth = np.zeros(rows * cols, dtype=np.int32)
    queue = np.empty(rows * cols, dtype=np.int64)
    start = si * cols + sj
    parent[start] = start
    head, tail = 0, 1
    queue[0] = start
    goal = -1
    while head < tail:
        cur = queue[head]
        head += 1
        i, j = cur // cols, cur % cols
        if depth[cur] >= min_cells:
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < rows and 0 <= b < cols and grid[a, b] == 0:
                    goal = cur
                    break
            if goal >= 0:
                break
        for di in range(-1, 2):
            for dj in range(-1, 2):
                a, b = i + di, j + dj
                if (di == 0 and dj == 0) or a < 0 or b < 0 or a >= rows or b >= cols:
                    continue
                nxt = a * cols + b
                if parent[nxt] >= 0 or blocked[a, b]:
                    continue
                parent[nxt] = cur
                depth[nxt] = depth[cur] + 1
                queue[tail] = nxt
                tail += 1
    if goal < 0:
        return np.empty((0, 2), dtype=np.int64)
    n = depth[goal] + 1
    path = np.empty((n, 2), dtype=np.int64)
    cur = goal
    for k in range(n - 1, -1, -1):
        path[k, 0], path[k, 1] = cur // cols, cur % cols
        cur = parent[cur]
    return path


class FrontierAgent:
    """The frontier planner (module docstring). ``hfov`` (degrees) and ``camera_height`` (m)
    are the camera's, the env's defaults unless the run changes them; ``body_radius`` (m) sets
    how far paths keep from obstacles; ``recovery`` (``bump`` or ``reset``) what it does when no
    frontier is reachable (module docstring)."""

    def __init__(self, hfov: float = 90.0, camera_height: float = 1.25, body_radius: float = 0.18,
                 body_height: float = 1.5, recovery: str = "bump") -> None:
        if recovery not in RECOVERIES:
            raise ValueError(f"recovery={recovery!r}: expected one of {', '.join(RECOVERIES)}")
        self.recovery = recovery
        for name, value, lo, hi in (("hfov", hfov, 0.0, 180.0), ("camera_height", camera_height, 0.0, 3.0),
                                    ("body_radius", body_radius, 0.0, 1.0), ("body_height", body_height, 0.0, 3.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo < value < hi:
                raise ValueError(f"{name}={value!r}: expected a number in ({lo}, {hi})")
        self.hfov = math.radians(hfov)
        self.camera_height = float(camera_height)
        self.body_height = float(body_height)
        self.radius_cells = int(math.ceil(body_radius / CELL))
        self._rays: tuple[int, int, np.ndarray, np.ndarray] | None = None
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self.grid = np.zeros((0, 0), dtype=np.uint8)
        self.origin = np.zeros(2)  # world (x, y) of cell (0, 0)'s corner
        self._t = 0
        self._previous: int | None = None
        self._turns: list[int] = []
        self._blocked: dict[int, np.ndarray] | None = None  # per inflation radius, until the map changes

    # -- the map ------------------------------------------------------------------------------
    def _ensure(self, xs: np.ndarray, ys: np.ndarray) -> None:
        """Grow the grid (by :data:`GROW` cells a side) until it holds the world points ``xs, ys``."""
        if self.grid.size == 0:
            self.origin = np.array([xs.mean(), ys.mean()]) - GROW * CELL
            self.grid = np.zeros((2 * GROW, 2 * GROW), dtype=np.uint8)
        while True:
            gx, gy = (xs - self.origin[0]) / CELL, (ys - self.origin[1]) / CELL
            rows, cols = self.grid.shape
            pad = [(GROW if gx.min() < 1 else 0, GROW if gx.max() >= rows - 1 else 0),
                   (GROW if gy.min() < 1 else 0, GROW if gy.max() >= cols - 1 else 0)]
            if not any(a or b for a, b in pad):
                return
            self.grid = np.pad(self.grid, pad)
            self.origin -= np.array([pad[0][0], pad[1][0]]) * CELL

    def _pixel_directions(self, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
        if self._rays is None or self._rays[:2] != (h, w):
            fx = (w / 2) / math.tan(self.hfov / 2)
            right = (np.arange(w) + 0.5 - w / 2) / fx
            up = (h / 2 - np.arange(h) - 0.5) / fx
            self._rays = (h, w, right, up)
        return self._rays[2], self._rays[3]

    def observe(self, depth: np.ndarray, pose: np.ndarray) -> None:
        """Add one depth image (``(H, W)`` or ``(H, W, 1)``, normalised by 10 m) taken at ``pose``."""
        d = np.asarray(depth, dtype=np.float64).reshape(depth.shape[0], depth.shape[1])
        h, w = d.shape
        x, y, yaw = (float(v) for v in pose)
        c, s = math.cos(yaw), math.sin(yaw)
        right, up = self._pixel_directions(h, w)
        z = d * 10.0
        hit = d < 0.999  # at the clip nothing was hit
        height = self.camera_height + z * up[:, None]
        rng = z * np.sqrt(1.0 + right[None, :] ** 2)  # horizontal distance from the camera
        floor = hit & (height < FLOOR_BAND) & (rng <= MAX_RANGE)
        obstacle = hit & (height >= FLOOR_BAND) & (height <= self.body_height) & (rng <= MAX_RANGE)
        near_obstacle = np.where(obstacle, rng, np.inf).min(axis=0)
        far_floor = np.where(floor, rng, 0.0).max(axis=0)
        free_to = np.minimum(np.where(np.isfinite(near_obstacle), near_obstacle, far_floor), MAX_RANGE)
        norm = np.sqrt(1.0 + right**2)
        dx, dy = (c + right * s) / norm, (s - right * c) / norm  # unit ray directions per column
        ox = x + z[obstacle] * (c + np.broadcast_to(right, d.shape)[obstacle] * s)
        oy = y + z[obstacle] * (s - np.broadcast_to(right, d.shape)[obstacle] * c)
        reach = float(free_to.max()) if free_to.size else 0.0
        self._ensure(np.concatenate([[x - reach, x + reach], ox]), np.concatenate([[y - reach, y + reach], oy]))
        x0, y0 = (x - self.origin[0]) / CELL, (y - self.origin[1]) / CELL
        _mark_rays(self.grid, x0, y0, dx, dy, free_to / CELL, (ox - self.origin[0]) / CELL,
                   (oy - self.origin[1]) / CELL)
        i, j = int(x0), int(y0)  # the body stands here: its cell is free
        if self.grid[i, j] == UNKNOWN:
            self.grid[i, j] = FREE
        self._blocked = None

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return int((x - self.origin[0]) / CELL), int((y - self.origin[1]) / CELL)

    def mark_collision(self, pose: np.ndarray) -> None:
        """A forward step from ``pose`` collided: the cell just beyond the body, ahead, is occupied."""
        x, y, yaw = (float(v) for v in pose)
        ahead = self.radius_cells * CELL + 0.5 * CELL + 0.05
        i, j = self._cell(x + ahead * math.cos(yaw), y + ahead * math.sin(yaw))
        if 0 <= i < self.grid.shape[0] and 0 <= j < self.grid.shape[1]:
            self.grid[i, j] = OCCUPIED
            self._blocked = None

    def plan(self, pose: np.ndarray) -> np.ndarray:
        """The path (cell indices) from the agent's cell to the nearest frontier; empty if none.
        Obstacles are inflated by the body radius; when that leaves no frontier reachable (a
        doorway narrowed by the map's rounding), by one cell less, down to none."""
        if self._blocked is None:
            self._blocked = {}
        i, j = self._cell(float(pose[0]), float(pose[1]))
        for r in range(self.radius_cells, -1, -1):  # a smaller inflation only when needed
            if r not in self._blocked:
                self._blocked[r] = _blocked(self.grid, r)
            path = _nearest_frontier(self.grid, self._blocked[r], i, j, 2)
            if len(path):
                return path
        return path

    # -- acting --------------------------------------------------------------------------------
    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        pose = np.asarray(info["pose"], dtype=np.float64)
        collided = self._previous == FORWARD and bool(info.get("collision", False))
        self.observe(observation["depth"], pose)
        if collided:
            self.mark_collision(pose)
        self._t += 1
        if self._t <= SCAN_STEPS:
            action = LEFT
        elif self._turns:
            action = self._turns.pop()
        else:
            path = self.plan(pose)
            if len(path) == 0 and self.recovery == "reset":  # forget the map, scan afresh
                self.grid = np.zeros((0, 0), dtype=np.uint8)
                self._blocked = None
                self._turns = [LEFT] * (SCAN_STEPS - 1)
                action = LEFT
            elif len(path) == 0:  # nothing left to reach: the bump rule until a frontier appears
                if collided:
                    side = LEFT if self._rng.random() < 0.5 else RIGHT
                    self._turns = [side] * int(self._rng.integers(1, SCAN_STEPS // 2 + 1))
                    action = self._turns.pop()
                else:
                    action = FORWARD
            else:
                action = self._toward(pose, path)
        self._previous = action
        return action

    def _toward(self, pose: np.ndarray, path: np.ndarray) -> int:
        k = min(len(path) - 1, WAYPOINT_CELLS)
        wx = self.origin[0] + (path[k, 0] + 0.5) * CELL
        wy = self.origin[1] + (path[k, 1] + 0.5) * CELL
        delta = math.atan2(wy - pose[1], wx - pose[0]) - pose[2]
        delta = (delta + math.pi) % (2 * math.pi) - math.pi
        if abs(delta) <= TURN / 2 + 1e-6:
            return FORWARD
        return LEFT if delta > 0 else RIGHT


def make_agent(hfov: float = 90.0, camera_height: float = 1.25, body_radius: float = 0.18,
               body_height: float = 1.5, recovery: str = "bump") -> FrontierAgent:
    """The frontier planner; the arguments are the camera's and the body's (the env's defaults),
    and its ``recovery`` when no frontier is reachable (``--agent-option recovery=reset``)."""
    return FrontierAgent(hfov=hfov, camera_height=camera_height, body_radius=body_radius, body_height=body_height,
                         recovery=recovery)
