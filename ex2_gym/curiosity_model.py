"""Curiosity: random features, forward and inverse dynamics, surprisal and the repeated-action
penalty (eX², Bigazzi et al., ICPR 2020, Section III-A; after Pathak et al., ICML 2017, and
Burda et al., ICLR 2019).

- :class:`RandomFeatures` φ: a convolutional network with fixed random weights (seeded, never
  trained) from the preprocessed observation (``uint8 (8, 84, 84)``: 4 stacked frames of
  grayscale + depth) to a 512-d embedding.
- :class:`ForwardModel` f(φ(x_t), a_t) -> φ̂(x_{t+1}), loss L_F = ½‖f(φ(x_t), a_t) − φ(x_{t+1})‖²
  (Eq. 3).
- :class:`InverseModel` g(φ(x_t), φ(x_{t+1})) -> a distribution over actions, loss L_I the
  cross-entropy with a_t (Eq. 5).
- The joint objective (Eq. 8): min −λ E[Σ r_t] + (1 − β) L_I + β L_F with λ = 0.1, β = 0.2
  (β weighs the forward loss, as in Pathak et al.).
  The policy and the dynamics models have disjoint parameters (φ is fixed), and each is
  trained by its own Adam optimiser, which is invariant to a constant scale of its loss; λ is
  therefore recorded in the configuration but does not change the updates.
- Surprisal r_t = η/2 ‖f(φ(x_t), a_t) − φ(x_{t+1})‖² (Eq. 7).
- Repeated-action penalty p_t = 0.01 once the same action has been taken 5 times in a row
  (Eq. 9); the reward is r_t − p_t, on the raw scale of r_t.
- A named variant (``novelty_bonus`` > 0; not the paper's agent): an episodic count bonus
  b / √n for the n-th visit of the agent's 0.25 m cell in the episode, as episodic novelty
  methods add to curiosity (Savinov et al., ICLR 2019; Badia et al., ICLR 2020).
- Observation normalisation before φ (Burda et al., Section 2.2): per-pixel mean and
  per-channel standard deviation of observations collected by a random agent.

The networks and equations only: torch, no stable-baselines3, so the frozen reference scorer
(``ex2_gym.metrics.surprisal``) loads without the trainer. Curiosity as the reward of a
stable-baselines3 PPO (``CuriosityVecEnv``, its warm-up and reward normaliser) is training
glue and lives in ``baselines.curiosity_reward``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

FEATURES_DIM = 512
N_ACTIONS = 3


@dataclass(frozen=True)
class CuriosityConfig:
    """Hyper-parameters of the curiosity module (paper values as defaults)."""

    eta: float = 1.0  # surprisal scale η (Eq. 7); CuriosityVecEnv.warm_up can calibrate it
    lam: float = 0.1  # policy-loss weight λ (Eq. 8)
    beta: float = 0.2  # inverse vs forward loss weight β (Eq. 8)
    penalty: float = 0.01  # repeated-action penalty (Eq. 9); 0 disables it
    penalty_after: int = 5  # the penalty applies once an action is repeated this many times
    features_seed: int = 0  # seed of φ's fixed random weights
    learning_rate: float = 1e-4  # Adam, as the paper's PPO
    penalty_on_raw: bool = True  # Eq. 9 on the raw r_t (False: after normalisation, the v1 recipe)
    reward_norm: str = "ema"  # "ema": std of the discounted return with forgetting; "running": all-time
    reward_norm_decay: float = 0.999  # per vector step, for reward_norm="ema"
    obs_norm: bool = True  # normalise observations before φ with random-agent statistics
    # A named variant beyond the paper, never "eX²": an episodic novelty bonus b / sqrt(n) for
    # the n-th visit of the agent's 0.25 m cell in the episode (from its odometry, info["pose"]),
    # added to r_t − p_t on the raw scale. 0 disables it (the paper's agents).
    novelty_bonus: float = 0.0

    def __post_init__(self) -> None:
        problem = next((f"{key}={getattr(self, key)!r}: expected {allowed}" for key, (ok, allowed) in _RANGES.items()
                        if not ok(getattr(self, key))), None)
        if problem:
            raise ValueError(f"CuriosityConfig {problem}")


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


#: What each CuriosityConfig field may be (Eq. 7 to 9): a check and its words.
_RANGES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "eta": (lambda v: _finite(v) and v > 0, "a surprisal scale η > 0 (Eq. 7)"),
    "lam": (lambda v: _finite(v) and v > 0, "a policy-loss weight λ > 0 (Eq. 8)"),
    "beta": (lambda v: _finite(v) and 0 <= v <= 1, "a loss weight β in [0, 1] (Eq. 8: (1 − β) L_I + β L_F)"),
    "penalty": (lambda v: _finite(v) and v >= 0, "a penalty >= 0 (Eq. 9; 0 disables it)"),
    "penalty_after": (lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1000,
                      "a whole number of repeats from 1 to 1000 (Eq. 9; the paper's is 5)"),
    "features_seed": (lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63,
                      "a seed >= 0"),
    "learning_rate": (lambda v: _finite(v) and 0 < v <= 1, "a step size in (0, 1]"),
    "reward_norm": (lambda v: v in ("ema", "running"), "'ema' or 'running'"),
    "reward_norm_decay": (lambda v: _finite(v) and 0 < v < 1, "a decay in (0, 1)"),
    "novelty_bonus": (lambda v: _finite(v) and v >= 0, "a bonus >= 0 (0: the paper's agents)"),
}


class RandomFeatures(nn.Module):
    """φ: a fixed random convolutional encoder (Nature-CNN shape), ``(B, C, 84, 84) uint8`` ->
    ``(B, 512) float32``. Weights come from ``seed`` and are never trained."""

    normalised: torch.Tensor
    obs_mean: torch.Tensor
    obs_std: torch.Tensor

    def __init__(self, in_channels: int = 8, seed: int = 0, features_dim: int = FEATURES_DIM) -> None:
        super().__init__()
        gen = torch.Generator().manual_seed(seed)
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, 32, 8, stride=4), nn.LeakyReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.LeakyReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.LeakyReLU(),
            nn.Flatten(), nn.Linear(64 * 7 * 7, features_dim),
        )
        with torch.no_grad():
            for m in self.net:
                if isinstance(m, (nn.Conv2d, nn.Linear)):
                    fan_in = m.weight[0].numel()
                    m.weight.copy_(torch.randn(m.weight.shape, generator=gen) * np.sqrt(2.0 / fan_in))
                    if m.bias is not None:
                        m.bias.zero_()
        for p in self.parameters():
            p.requires_grad_(False)
        # Observation statistics (Burda et al.); until set_statistics, inputs are x / 255.
        self.register_buffer("normalised", torch.tensor(False))
        self.register_buffer("obs_mean", torch.zeros(in_channels, 84, 84))
        self.register_buffer("obs_std", torch.ones(in_channels, 1, 1))
        self.eval()

    def set_statistics(self, obs: np.ndarray) -> None:
        """Normalise inputs by ``obs`` (``uint8 (N, C, 84, 84)``, e.g. a random agent's):
        per-pixel mean, per-channel standard deviation."""
        x = torch.as_tensor(obs).float()
        mean = x.mean(dim=0)
        std = (x - mean).pow(2).mean(dim=(0, 2, 3)).sqrt().clamp_min(1.0)
        self.obs_mean.copy_(mean)
        self.obs_std.copy_(std.view(-1, 1, 1))
        self.normalised.fill_(True)

    def train(self, mode: bool = True) -> RandomFeatures:  # φ stays in eval mode, frozen
        return super().train(False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if bool(self.normalised):
            return self.net((obs.float() - self.obs_mean) / self.obs_std)
        return self.net(obs.float() / 255.0)


class ForwardModel(nn.Module):
    """f(φ(x_t), a_t) -> φ̂(x_{t+1}): an MLP on the features and the one-hot action."""

    def __init__(self, features_dim: int = FEATURES_DIM, n_actions: int = N_ACTIONS, hidden: int = 512) -> None:
        super().__init__()
        self.n_actions = n_actions
        self.net = nn.Sequential(
            nn.Linear(features_dim + n_actions, hidden), nn.LeakyReLU(),
            nn.Linear(hidden, hidden), nn.LeakyReLU(),
            nn.Linear(hidden, features_dim),
        )

    def forward(self, phi: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        one_hot = F.one_hot(action.long(), self.n_actions).float()
        return self.net(torch.cat([phi, one_hot], dim=1))


class InverseModel(nn.Module):
    """g(φ(x_t), φ(x_{t+1})) -> action logits."""

    def __init__(self, features_dim: int = FEATURES_DIM, n_actions: int = N_ACTIONS, hidden: int = 512) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(2 * features_dim, hidden), nn.LeakyReLU(), nn.Linear(hidden, n_actions),
        )

    def forward(self, phi: torch.Tensor, phi_next: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([phi, phi_next], dim=1))


def forward_loss(pred_next: torch.Tensor, phi_next: torch.Tensor) -> torch.Tensor:
    """L_F (Eq. 3): ½‖f(φ(x_t), a_t) − φ(x_{t+1})‖², averaged over the batch."""
    return 0.5 * (pred_next - phi_next).pow(2).sum(dim=1).mean()


def inverse_loss(logits: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """L_I (Eq. 5): cross-entropy of the inverse model's action distribution with a_t."""
    return F.cross_entropy(logits, action.long())


def dynamics_loss(l_inv: torch.Tensor, l_fwd: torch.Tensor, beta: float) -> torch.Tensor:
    """The dynamics part of Eq. 8: (1 − β) L_I + β L_F."""
    return (1.0 - beta) * l_inv + beta * l_fwd


def surprisal(pred_next: torch.Tensor, phi_next: torch.Tensor, eta: float) -> torch.Tensor:
    """r_t (Eq. 7): η/2 ‖f(φ(x_t), a_t) − φ(x_{t+1})‖², one value per transition."""
    return 0.5 * eta * (pred_next - phi_next).pow(2).sum(dim=1)


class RepeatPenalty:
    """p_t (Eq. 9): ``penalty`` once the same action has been taken ``after`` times in a row,
    tracked per environment of a vector."""

    def __init__(self, n_envs: int, penalty: float = 0.01, after: int = 5) -> None:
        self.penalty, self.after = penalty, after
        self._last = np.full(n_envs, -1, dtype=np.int64)
        self._run = np.zeros(n_envs, dtype=np.int64)

    def __call__(self, actions: np.ndarray, dones: np.ndarray | None = None) -> np.ndarray:
        """The penalty of this step's actions; ``dones`` resets the counters after the step."""
        actions = np.asarray(actions, dtype=np.int64)
        same = actions == self._last
        self._run = np.where(same, self._run + 1, 1)
        self._last = actions.copy()
        out = np.where(self._run >= self.after, self.penalty, 0.0)
        if dones is not None:
            self._run[np.asarray(dones, dtype=bool)] = 0
            self._last[np.asarray(dones, dtype=bool)] = -1
        return out


class Curiosity(nn.Module):
    """φ, f and g together, with the optimiser of f and g."""

    eta: torch.Tensor

    def __init__(self, config: CuriosityConfig = CuriosityConfig(), in_channels: int = 8) -> None:
        super().__init__()
        self.config = config
        self.phi = RandomFeatures(in_channels, seed=config.features_seed)
        self.forward_model = ForwardModel()
        self.inverse_model = InverseModel()
        self.optimizer = torch.optim.Adam(
            list(self.forward_model.parameters()) + list(self.inverse_model.parameters()),
            lr=config.learning_rate,
        )
        #: η of Eq. 7; a buffer, so a calibrated value (CuriosityVecEnv.warm_up) is saved with the weights.
        self.register_buffer("eta", torch.tensor(float(config.eta), dtype=torch.float64))

    @property
    def device(self) -> torch.device:
        """Where the networks are (``Curiosity(...).to(device)``); inputs are moved there."""
        return self.eta.device

    @torch.no_grad()
    def features(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        return self.phi(torch.as_tensor(obs).to(self.device))

    @torch.no_grad()
    def reward(self, phi: torch.Tensor, action: np.ndarray | torch.Tensor, phi_next: torch.Tensor) -> np.ndarray:
        """Surprisal r_t (Eq. 7) of a batch of transitions, as numpy."""
        pred = self.forward_model(phi, torch.as_tensor(action).to(self.device))
        return surprisal(pred, phi_next, float(self.eta)).cpu().numpy()

    def update(self, phi: torch.Tensor, action: torch.Tensor, phi_next: torch.Tensor,
               epochs: int = 3, batch_size: int = 256, generator: torch.Generator | None = None
               ) -> dict[str, float]:
        """Train f and g on a rollout's transitions (Eq. 8's dynamics part); return mean losses."""
        n = len(action)
        action = action.to(self.device)
        stats = {"forward_loss": 0.0, "inverse_loss": 0.0}
        count = 0
        for _ in range(epochs):
            order = torch.randperm(n, generator=generator).to(self.device)
            for start in range(0, n, batch_size):
                idx = order[start:start + batch_size]
                l_fwd = forward_loss(self.forward_model(phi[idx], action[idx]), phi_next[idx])
                l_inv = inverse_loss(self.inverse_model(phi[idx], phi_next[idx]), action[idx])
                loss = dynamics_loss(l_inv, l_fwd, self.config.beta)
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
                stats["forward_loss"] += l_fwd.item()
                stats["inverse_loss"] += l_inv.item()
                count += 1
        return {k: v / max(count, 1) for k, v in stats.items()}


#: Per-step surprisal of the random agent on the paper's scale: Table I's random row, 0.333
#: summed over a 20-step window. ``warm_up`` calibrates η to it (see ``CuriosityVecEnv``).
PAPER_RANDOM_STEP_SURPRISAL: float = 0.333 / 20
