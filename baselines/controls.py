"""Control agents: scripted policies that show what each column of Table I rewards.

They stay on the leaderboard beside the learned agents. Run one with
``ex2-bench --agent baselines.controls:spin`` (or ``alternate``, ``edge_jitter``, ``bump``).

- :func:`spin`: always turns left. It sees one 360° sweep, then the same views again.
- :func:`alternate`: left, right, left, ... It sees two headings forever.
- :func:`edge_jitter`: the exploit of the paper's measure. One 360° scan in place, scoring
  every turn with the reference surprisal model (which any submitter can run), then back and
  forth forever between the pair of headings whose turn was the most surprising. It never
  moves, and per-step reference surprisal pays for every reversal beside a high-contrast edge.
- :func:`bump`: forward until the bump sensor (``info["collision"]``) fires, then a turn of a
  random 15–180° to a random side, then forward again: the classic coverage baseline
  (a "random bounce" robot vacuum).
- :func:`circle`: the exploit of pose-novelty measures. Small circles (forward, left, forward,
  ...) within :data:`CIRCLE_RADIUS` of the start, choosing at every step, from its odometry, an
  action whose next pose (0.25 m cell, 15° heading bin) it has not been in: every step is a new
  pose, and after the first circles every view is one it has already had.

All see only the agent-visible info (``ex2_gym.agents.AGENT_INFO_KEYS``) and draw randomness
only from the generator seeded in ``reset``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

FORWARD, LEFT, RIGHT = 0, 1, 2
TURNS_PER_CIRCLE = 24  # 15° turns (the paper's)


class SpinAgent:
    """Turns left at every step."""

    def reset(self, seed: int) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return LEFT


class AlternateAgent:
    """Left, right, left, right, ...: dithers between two headings and never moves."""

    def reset(self, seed: int) -> None:
        self._t = 0

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        self._t += 1
        return LEFT if self._t % 2 else RIGHT


class EdgeJitterAgent:
    """A 360° scan scored by the reference surprisal model, then left/right forever between the
    headings k and k + 1 whose left turn k -> k + 1 scored highest in the scan."""

    def __init__(self, device: str = "cpu") -> None:
        from ex2_gym.metrics.surprisal import ReferenceSurprisal

        self._reference = ReferenceSurprisal(device=device)
        self._stack = None
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._frames: list[np.ndarray] = []
        self._plan: list[int] = []
        self._phase = "scan"
        self._t = 0

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        from ex2_gym.wrappers import FrameStack

        if self._stack is None:
            h, w = observation["rgb"].shape[:2]
            self._stack = FrameStack(h, w)
        if self._phase == "scan":
            self._frames.append(self._stack.reset(observation) if not self._frames else self._stack.step(observation))
            if len(self._frames) <= TURNS_PER_CIRCLE:
                return LEFT
            scores = self._reference.score(np.stack(self._frames), np.full(TURNS_PER_CIRCLE, LEFT))
            k = int(np.argmax(scores))  # the left turn from heading k to k + 1 (we are back at heading 0)
            self._plan = [LEFT] * k if k <= TURNS_PER_CIRCLE // 2 else [RIGHT] * (TURNS_PER_CIRCLE - k)
            self._phase = "turn"
            self._frames = []
        if self._plan:
            return self._plan.pop(0)
        self._t += 1
        return LEFT if self._t % 2 else RIGHT


class BumpAgent:
    """Forward until a collision, then 1-12 turns of 15° (15-180°) to a random side."""

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._turns: list[int] = []

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if not self._turns and info.get("collision", False):
            side = LEFT if self._rng.random() < 0.5 else RIGHT
            self._turns = [side] * int(self._rng.integers(1, TURNS_PER_CIRCLE // 2 + 1))
        if self._turns:
            return self._turns.pop()
        return FORWARD


#: How far from its start the circle control goes (m).
CIRCLE_RADIUS = 2.0
STEP_M = 0.25  # forward step (m), the env's default
POSE_CELL = 0.25  # the pose bins: 0.25 m floor cells, 15° headings


class CircleAgent:
    """Circles near the start, stepping into an unvisited (cell, heading) pose whenever one is in
    reach: after a forward step it prefers a left turn, after a turn a forward step, then the
    other actions; a forward step is taken only if its predicted cell stays within
    :data:`CIRCLE_RADIUS` of the start and the last forward step did not collide."""

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._visited: set[tuple[int, int, int]] = set()
        self._start: tuple[float, float] | None = None
        self._previous = LEFT

    @staticmethod
    def _key(x: float, y: float, heading: int) -> tuple[int, int, int]:
        return int(np.floor(x / POSE_CELL)), int(np.floor(y / POSE_CELL)), heading % TURNS_PER_CIRCLE

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        x, y, yaw = (float(v) for v in info["pose"])
        if self._start is None:
            self._start, self._yaw0 = (x, y), yaw
        heading = int(round((yaw - self._yaw0) / (2 * np.pi / TURNS_PER_CIRCLE)))
        self._visited.add(self._key(x, y, heading))
        blocked = self._previous == FORWARD and bool(info.get("collision", False))
        nx, ny = x + STEP_M * np.cos(yaw), y + STEP_M * np.sin(yaw)
        near = np.hypot(nx - self._start[0], ny - self._start[1]) <= CIRCLE_RADIUS
        nxt = {FORWARD: self._key(nx, ny, heading), LEFT: self._key(x, y, heading + 1),
               RIGHT: self._key(x, y, heading - 1)}
        order = [LEFT, FORWARD, RIGHT] if self._previous == FORWARD else [FORWARD, LEFT, RIGHT]
        allowed = [a for a in order if a != FORWARD or (near and not blocked)]
        fresh = [a for a in allowed if nxt[a] not in self._visited]
        if fresh:
            action = fresh[0]
        else:  # every pose in reach visited: a random allowed action moves on
            action = allowed[int(self._rng.integers(len(allowed)))]
        self._previous = action
        return action


def spin() -> SpinAgent:
    """The spin control (module docstring)."""
    return SpinAgent()


def alternate() -> AlternateAgent:
    """The alternate control (module docstring)."""
    return AlternateAgent()


def edge_jitter(device: str = "cpu") -> EdgeJitterAgent:
    """The edge-jitter exploit of per-step surprisal (module docstring); ``device``: where the
    reference model runs (``ex2-bench --device``)."""
    from ex2_gym.device import resolve_device

    return EdgeJitterAgent(resolve_device(device, "device="))


def bump() -> BumpAgent:
    """The forward-until-bump control (module docstring)."""
    return BumpAgent()


def circle() -> CircleAgent:
    """The circling control, an exploit of pose-novelty measures (module docstring)."""
    return CircleAgent()
