"""The reference surprisal scorer: one frozen, versioned model that scores every agent alike.

The paper (Table I) reports surprisal for every agent, the random one included, so the
yardstick cannot be the agent's own curiosity module. The reference model is a
:class:`~ex2_gym.curiosity_model.RandomFeatures` φ (seed :data:`FEATURES_SEED`) and a
:class:`~ex2_gym.curiosity_model.ForwardModel` trained once on random-agent transitions from the
train houses (recipe: :func:`train_reference`, command ``python benchmark/reference_surprisal.py`` from the checkout).
Its weights ship in ``ex2_gym/metrics/reference/`` and are verified against
:data:`REFERENCE_SHA256` before use; :data:`REFERENCE_VERSION` is written into every result.

Per step, surprisal is Eq. 7 with η = 1 on the preprocessed RGB-D stack (``uint8 (8, 84, 84)``).
The navigation score of an episode is the paper's: the sum of surprisal over each window of
:data:`WINDOW` consecutive steps, averaged over the episode's windows (non-overlapping; a last
partial window is left out).

Per-step reference surprisal rewards any change of view, so an agent that turns back and forth
beside a high-contrast edge out-scores every explorer on it (docs/benchmark.md, "What each column
rewards"). *Novel-view surprisal* is the same score with each step counted only when it enters
a pose not yet visited in the episode (:func:`novel_view_mask`: a 0.25 m cell of the floor and
a 15° heading bin, the agent's step and turn): views an agent has already had earn nothing the
second time, so standing still or dithering is worth at most the first sweep. It still pays
for poses, not views: an agent circling in one spot enters a new pose bin at every step while
showing itself the same walls (issue 28: 2.5 times random's score, seeing less floor).

*Exploration surprisal* (:func:`exploration_score`, results version 3, the board's column)
counts each step's surprisal in proportion to the floor it shows for the first time in the
episode: the weight is the newly seen floor area (``info["new_area"]``, as ``area_seen``
counts it) over :data:`FRESH_VIEW_AREA`, the area one 15° turn reveals in open, unseen floor,
capped at 1. A step that shows nothing new earns nothing, however new its pose.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np

REFERENCE_VERSION: Final[str] = "surprisal-ref-v1"
REFERENCE_PATH: Final[Path] = Path(__file__).parent / "reference" / "surprisal-ref-v1.pt"
REFERENCE_SHA256: Final[str] = "6904716e8683283aa36afdddea6643736bb56fd737a6f22c582240da2e6321f8"
FEATURES_SEED: Final[int] = 1234
WINDOW: Final[int] = 20


class ReferenceModelError(RuntimeError):
    """The reference weights are missing or do not match their checksum."""


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class ReferenceSurprisal:
    """Scores transitions with the frozen reference model (module docstring)."""

    version = REFERENCE_VERSION

    def __init__(self, path: Path = REFERENCE_PATH, sha256: str = REFERENCE_SHA256, device: str = "cpu") -> None:
        """``device``: where the networks run (:func:`ex2_gym.device.resolve_device`'s strings)."""
        import torch

        from ex2_gym.curiosity_model import ForwardModel, RandomFeatures

        if not path.is_file():
            raise ReferenceModelError(f"reference surprisal weights {path} not found; reinstall ex2-gym")
        digest = sha256_of(path)
        if digest != sha256:
            raise ReferenceModelError(
                f"{path}: SHA-256 {digest[:16]}... does not match {REFERENCE_VERSION}'s {sha256[:16]}...; "
                "the weights were changed: reinstall ex2-gym (scores would not be comparable)"
            )
        self.phi = RandomFeatures(8, seed=FEATURES_SEED)
        self.forward_model = ForwardModel()
        self.forward_model.load_state_dict(torch.load(path, weights_only=True))
        self.forward_model.eval()
        self.phi.to(device)
        self.forward_model.to(device)
        self.device = device
        self._torch = torch

    def score(self, frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Surprisal of each transition: ``frames (T + 1, 8, 84, 84) uint8``, ``actions (T,)``."""
        from ex2_gym.curiosity_model import surprisal

        torch = self._torch
        if len(frames) != len(actions) + 1:
            raise ValueError(f"need T + 1 frames for T actions, got {len(frames)} and {len(actions)}")
        out = []
        with torch.no_grad():
            for s in range(0, len(actions), 256):
                phi = self.phi(torch.as_tensor(frames[s:s + 257]).to(self.device))
                pred = self.forward_model(phi[:-1], torch.as_tensor(actions[s:s + 256]).to(self.device))
                out.append(surprisal(pred, phi[1:], 1.0).cpu().numpy())
        return np.concatenate(out) if out else np.zeros(0, dtype=np.float32)


def navigation_score(per_step: np.ndarray, window: int = WINDOW) -> float:
    """Mean over non-overlapping windows of ``window`` steps of the summed surprisal."""
    n = len(per_step) // window
    if n == 0:
        return float("nan")
    return float(np.asarray(per_step[: n * window], dtype=np.float64).reshape(n, window).sum(1).mean())


#: Pose bins of novel-view surprisal: floor cell (m) and heading bin (degrees).
NOVEL_CELL: Final[float] = 0.25
NOVEL_HEADING_DEG: Final[float] = 15.0


def novel_view_mask(start: Sequence[float], poses: Sequence[Sequence[float]], cell: float = NOVEL_CELL,
                    heading_deg: float = NOVEL_HEADING_DEG) -> np.ndarray:
    """``bool (T,)``: whether step t ends in a pose not visited before in the episode (the start
    pose counts as visited). A pose is the ``cell``-metre floor cell of (x, y) and the
    ``heading_deg`` bin of the heading measured from the start heading, so that 15° turns land
    on bin centres whatever the start yaw."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    xy = np.vstack([np.asarray(start[:2], dtype=np.float64), p[:, :2]])
    yaw = np.concatenate([[float(start[2])], p[:, 2]])
    cells = np.floor(xy / cell).astype(np.int64)
    bins = np.round((yaw - yaw[0]) / np.radians(heading_deg)).astype(np.int64) % int(round(360 / heading_deg))
    seen: set[tuple[int, int, int]] = {(int(cells[0, 0]), int(cells[0, 1]), int(bins[0]))}
    out = np.zeros(len(p), dtype=bool)
    for t in range(len(p)):
        key = (int(cells[t + 1, 0]), int(cells[t + 1, 1]), int(bins[t + 1]))
        if key not in seen:
            seen.add(key)
            out[t] = True
    return out


def novel_view_score(per_step: np.ndarray, start: Sequence[float], poses: Sequence[Sequence[float]],
                     window: int = WINDOW) -> float:
    """Novel-view surprisal: :func:`navigation_score` of the per-step surprisal with the steps
    into already-visited poses (:func:`novel_view_mask`) counted as 0."""
    s = np.asarray(per_step, dtype=np.float64)
    return navigation_score(np.where(novel_view_mask(start, poses), s, 0.0), window)


#: The floor area one 15° turn reveals in open, unseen floor: the wedge of the seen range
#: (:data:`ex2_gym.sim.topdown.SEEN_RANGE`, 3.2 m) beyond the frustum's lower edge (the default
#: camera, 1.25 m high with a 90° vertical field of view, sees the floor from 1.25 m out),
#: (15 / 360) π (3.2² − 1.25²) ≈ 1.136 m². Fixed, so that scores compare across runs.
FRESH_VIEW_AREA: Final[float] = (15.0 / 360.0) * math.pi * (3.2**2 - 1.25**2)


def exploration_weights(new_area: Sequence[float] | np.ndarray) -> np.ndarray:
    """``float (T,)``: each step's share of a fresh view, min(1, new floor area / :data:`FRESH_VIEW_AREA`)."""
    a = np.asarray(new_area, dtype=np.float64)
    return np.clip(a / FRESH_VIEW_AREA, 0.0, 1.0)


def exploration_score(per_step: np.ndarray, new_area: Sequence[float] | np.ndarray, window: int = WINDOW) -> float:
    """Exploration surprisal: :func:`navigation_score` of the per-step surprisal r_t (Eq. 7)
    weighted by :func:`exploration_weights`, so that only what the step shows for the first
    time in the episode counts (module docstring)."""
    s = np.asarray(per_step, dtype=np.float64)
    return navigation_score(s * exploration_weights(new_area), window)


#: The shipped reference model's recipe (:func:`train_reference`'s arguments; its manifest's "recipe").
REFERENCE_RECIPE: dict[str, int] = {"episodes": 61, "steps": 400, "epochs": 20, "seed": 0}


def train_reference(out: Path, *, episodes: int, steps: int, epochs: int, seed: int) -> str:
    """The recipe (shipped with :data:`REFERENCE_RECIPE`): one random-agent episode of ``steps``
    in each train house (61), the transitions' features from φ (seed :data:`FEATURES_SEED`),
    the forward model trained with Adam (lr 1e-3, batch 256) for ``epochs`` passes. Writes the weights to ``out``
    (``benchmark/reference_surprisal.py`` passes the shipped :data:`REFERENCE_PATH`); returns
    their SHA-256."""
    import gymnasium as gym
    import torch

    import ex2_gym  # noqa: F401
    from ex2_gym.curiosity_model import ForwardModel, RandomFeatures, forward_loss
    from ex2_gym.scenes import house_names
    from ex2_gym.wrappers import FrameStack

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    phi_net = RandomFeatures(8, seed=FEATURES_SEED)
    env = gym.make("ExploreExplain-v0", scene="train", width=84, height=84)
    names = house_names("train")
    feats, nexts, acts = [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31)), options={"scene": names[k % len(names)]})
        stack = FrameStack(84, 84)
        frames = [stack.reset(obs)]
        actions = rng.integers(0, 3, size=steps)
        for a in actions:
            obs, *_ = env.step(int(a))
            frames.append(stack.step(obs))
        with torch.no_grad():
            phi = phi_net(torch.as_tensor(np.stack(frames)))
        feats.append(phi[:-1])
        nexts.append(phi[1:])
        acts.append(torch.as_tensor(actions))
        print(f"collected {k + 1}/{episodes} episodes", file=sys.stderr)
    phi_t, phi_n, act = torch.cat(feats), torch.cat(nexts), torch.cat(acts)
    model = ForwardModel()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    for epoch in range(epochs):
        order = torch.randperm(len(act), generator=gen)
        total = 0.0
        for s in range(0, len(act), 256):
            idx = order[s:s + 256]
            loss = forward_loss(model(phi_t[idx], act[idx]), phi_n[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        print(f"epoch {epoch + 1}/{epochs}: forward loss {total / len(act):.4f}", file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), out)
    digest = sha256_of(out)
    (out.with_suffix(".json")).write_text(json.dumps({
        "version": REFERENCE_VERSION, "sha256": digest, "features_seed": FEATURES_SEED,
        "recipe": {"episodes": episodes, "steps": steps, "epochs": epochs, "seed": seed,
                   "agent": "uniform random", "houses": f"{names[0]}..{names[min(episodes, len(names)) - 1]}",
                   "resolution": 84,
                   "optimizer": "Adam lr 1e-3 batch 256"},
        "command": "python benchmark/reference_surprisal.py"}, indent=1) + "\n")
    return digest
