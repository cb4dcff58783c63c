"""The noisy setting of the exploration field (Active Neural SLAM, OccAnt, Focus on Impact):
actuation, depth and pose noise, seeded from the episode, off by default.

Presets (:data:`PRESETS`, the env's ``noise=`` and ``ex2-bench --noise``):

- ``none``: the noise-free world (the board's standard track).
- ``locobot``: the three models below, each at its reference scale.

**Actuation** (:meth:`NoiseModel.motion_error`): PyRobot's measurements of the LoCoBot under its
ILQR controller, as Habitat-Sim ships them and Active Neural SLAM uses them. Each action adds an
error drawn from independent Gaussians truncated at 3 standard deviations (means and variances
in metres and radians):

| action | along the heading | across it | heading |
|---|---|---|---|
| forward (0.25 m) | mean 0.014, variance 0.006 | mean 0.009, variance 0.005 | mean 0.008, variance 0.004 |
| turn (15°) | mean 0.003, variance 0.002 | mean 0.003, variance 0.003 | mean 0.023, variance 0.012 |

As in Habitat, errors overshoot the intended motion (the along-heading error takes the sign of
the step, the heading error the sign of the turn) and never undo it (the step is at least 5 %
of the intended one: the truncation at −0.95 of it). The body then moves by the noisy
displacement, sliding along obstacles as without noise, so a forward step can collide where a
noise-free one would not.

**Depth** (:meth:`NoiseModel.noisy_depth`): a structured-light sensor's error, Gaussian in
disparity (1/z) with a standard deviation that gives σ_z = 0.0012 + 0.0019 (z − 0.4)² metres in
depth at z metres (the axial noise model of the Kinect measured by Nguyen, Izadi and Lovell,
3DIMPVT 2012, the noise Redwood-style models are built on), then clipped to the 10 m range;
pixels at the range's end stay there. Without the Redwood dataset's distortion table (not
shipped, not downloadable here), this is the noise alone, not Redwood's systematic distortion.

**Pose** (:meth:`NoiseModel.odometry_error`): the agent's ``info["pose"]`` is dead reckoning,
the pose integrated from each step's displacement as measured, and the measurement of each
step's true displacement (in the agent's frame) errs by zero-mean Gaussians with the actuation
model's standard deviations, so the estimate drifts from the true pose without bound, as
wheel odometry does. The true pose stays with the bench (``info["true_pose"]``, which agents
never see: ``ex2_gym.agents.AGENT_INFO_KEYS``) for the scorers.

Every draw comes from the episode's own generator (:func:`episode_rng`), seeded from the
env's reset seed, so an episode with noise is as deterministic as one without and a replay of
its actions gives its record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

#: PyRobot's LoCoBot ILQR noise (mean, variance) per axis: along, across, heading.
FORWARD_ERROR: Final[tuple[tuple[float, float], ...]] = ((0.014, 0.006), (0.009, 0.005), (0.008, 0.004))
TURN_ERROR: Final[tuple[tuple[float, float], ...]] = ((0.003, 0.002), (0.003, 0.003), (0.023, 0.012))
#: A noisy motion keeps at least this share of the intended step or turn (Habitat's −0.95 truncation).
MIN_MOTION: Final[float] = 0.05
#: The depth range (m) the normalised depth observation divides by.
DEPTH_RANGE: Final[float] = 10.0


def _truncated(rng: np.random.Generator, mean: float, std: float, low: float = -math.inf) -> float:
    """A draw from N(mean, std²) truncated to [max(low, mean − 3 std), mean + 3 std]."""
    lo, hi = max(low, mean - 3 * std), mean + 3 * std
    if std <= 0 or lo >= hi:
        return min(max(mean, lo), hi)
    for _ in range(1000):  # rejection sampling; the kept interval holds most of the mass in practice
        x = rng.normal(mean, std)
        if lo <= x <= hi:
            return float(x)
    return float(min(max(rng.normal(mean, std), lo), hi))


def episode_rng(seed: int | None, rng: np.random.Generator) -> np.random.Generator:
    """The noise generator of an episode: from its reset ``seed`` (so records replay), or from
    the env's own generator ``rng`` when the reset has no seed."""
    entropy = int(rng.integers(2**63)) if seed is None else int(seed)
    return np.random.default_rng([entropy, 0x6E6F697365])  # 'noise'


@dataclass(frozen=True)
class NoiseModel:
    """A noisy setting: each model's scale (0 turns it off, 1 is the reference model)."""

    name: str
    actuation: float = 0.0
    depth: float = 0.0
    pose: float = 0.0

    @property
    def off(self) -> bool:
        return self.actuation == self.depth == self.pose == 0.0

    def motion_error(self, rng: np.random.Generator, forward: bool, step: float, turn: float
                     ) -> tuple[float, float, float]:
        """The actuation error of one action: metres along and across the heading, radians of
        heading, overshooting the intended ``step`` (forward) or ``turn`` (signed, radians)."""
        if self.actuation == 0.0:
            return 0.0, 0.0, 0.0
        k = self.actuation
        (ma, va), (mc, vc), (mh, vh) = FORWARD_ERROR if forward else TURN_ERROR
        along = k * _truncated(rng, ma, math.sqrt(va), low=-(1 - MIN_MOTION) * step / k if forward else -math.inf)
        across = k * _truncated(rng, mc, math.sqrt(vc))
        heading = k * _truncated(rng, mh, math.sqrt(vh), low=-(1 - MIN_MOTION) * abs(turn) / k if not forward
                                 else -math.inf)
        return along, across, (heading if turn >= 0 else -heading) if not forward else heading

    def odometry_error(self, rng: np.random.Generator, forward: bool) -> tuple[float, float, float]:
        """The error of one step's measured displacement (along, across, heading): zero-mean,
        with the actuation model's standard deviations."""
        if self.pose == 0.0:
            return 0.0, 0.0, 0.0
        table = FORWARD_ERROR if forward else TURN_ERROR
        return tuple(self.pose * _truncated(rng, 0.0, math.sqrt(v)) for _, v in table)  # type: ignore[return-value]

    def noisy_depth(self, rng: np.random.Generator, depth: np.ndarray) -> np.ndarray:
        """The normalised depth image (z / 10 m) with disparity noise (module docstring)."""
        if self.depth == 0.0:
            return depth
        z = depth.astype(np.float64) * DEPTH_RANGE
        far = z >= DEPTH_RANGE * (1 - 1e-6)
        zc = np.maximum(z, 0.05)
        sigma_z = self.depth * (0.0012 + 0.0019 * (zc - 0.4) ** 2)
        disparity = 1.0 / zc + rng.standard_normal(z.shape) * sigma_z / zc**2  # σ_d = σ_z / z²
        noisy = np.where(disparity > 1.0 / DEPTH_RANGE, 1.0 / np.maximum(disparity, 1e-9), DEPTH_RANGE)
        noisy[far | (z <= 0)] = z[far | (z <= 0)]
        return (np.clip(noisy, 0.0, DEPTH_RANGE) / DEPTH_RANGE).astype(depth.dtype)


#: The presets by name.
PRESETS: Final[dict[str, NoiseModel]] = {
    "none": NoiseModel("none"),
    "locobot": NoiseModel("locobot", actuation=1.0, depth=1.0, pose=1.0),
}


def preset(name: str | None) -> NoiseModel:
    """The preset ``name`` (``None``: ``none``); a ``ValueError`` naming the allowed ones."""
    key = "none" if name is None else name
    if not isinstance(key, str) or key not in PRESETS:
        raise ValueError(f"noise={name!r}: expected one of {', '.join(PRESETS)} (None: no noise)")
    return PRESETS[key]


__all__ = ["FORWARD_ERROR", "PRESETS", "TURN_ERROR", "NoiseModel", "episode_rng", "preset"]
