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
- The joint objective (Eq. 8): min −λ E[Σ r_t] + β L_I + (1 − β) L_F with λ = 0.1, β = 0.2.
  The policy and the dynamics models have disjoint parameters (φ is fixed), and each is
  trained by its own Adam optimiser, which is invariant to a constant scale of its loss; λ is
  therefore recorded in the configuration but does not change the updates.
- Surprisal r_t = η/2 ‖f(φ(x_t), a_t) − φ(x_{t+1})‖² (Eq. 7).
- Repeated-action penalty p_t = 0.01 once the same action has been taken 5 times in a row
  (Eq. 9); the reward is r_t − p_t.
- :class:`CuriosityVecEnv`: all of it as the reward of a stable-baselines3 PPO.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from torch import nn
from torch.nn import functional as F

FEATURES_DIM = 512
N_ACTIONS = 3


@dataclass(frozen=True)
class CuriosityConfig:
    """Hyper-parameters of the curiosity module (paper values as defaults)."""

    eta: float = 1.0  # surprisal scale η (Eq. 7)
    lam: float = 0.1  # policy-loss weight λ (Eq. 8)
    beta: float = 0.2  # inverse vs forward loss weight β (Eq. 8)
    penalty: float = 0.01  # repeated-action penalty (Eq. 9); 0 disables it
    penalty_after: int = 5  # the penalty applies once an action is repeated this many times
    features_seed: int = 0  # seed of φ's fixed random weights
    learning_rate: float = 1e-4  # Adam, as the paper's PPO


class RandomFeatures(nn.Module):
    """φ: a fixed random convolutional encoder (Nature-CNN shape), ``(B, C, 84, 84) uint8`` ->
    ``(B, 512) float32``. Weights come from ``seed`` and are never trained."""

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
                    m.bias.zero_()
        for p in self.parameters():
            p.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True) -> RandomFeatures:  # φ stays in eval mode, frozen
        return super().train(False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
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
    """The dynamics part of Eq. 8: β L_I + (1 − β) L_F."""
    return beta * l_inv + (1.0 - beta) * l_fwd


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

    @torch.no_grad()
    def features(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        return self.phi(torch.as_tensor(obs))

    @torch.no_grad()
    def reward(self, phi: torch.Tensor, action: np.ndarray | torch.Tensor, phi_next: torch.Tensor) -> np.ndarray:
        """Surprisal r_t (Eq. 7) of a batch of transitions, as numpy."""
        pred = self.forward_model(phi, torch.as_tensor(action))
        return surprisal(pred, phi_next, self.config.eta).numpy()

    def update(self, phi: torch.Tensor, action: torch.Tensor, phi_next: torch.Tensor,
               epochs: int = 3, batch_size: int = 256, generator: torch.Generator | None = None
               ) -> dict[str, float]:
        """Train f and g on a rollout's transitions (Eq. 8's dynamics part); return mean losses."""
        n = len(action)
        stats = {"forward_loss": 0.0, "inverse_loss": 0.0}
        count = 0
        for _ in range(epochs):
            order = torch.randperm(n, generator=generator)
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


class CuriosityVecEnv(VecEnvWrapper):
    """A stable-baselines3 ``VecEnvWrapper`` that replaces the reward with curiosity.

    The route SB3's maintainers recommend for intrinsic rewards: the wrapper sees every
    transition, so it computes the surprisal r_t (Eq. 7) of each step and, every ``n_steps``
    vector steps (one PPO rollout when ``n_steps`` matches PPO's), trains the forward and
    inverse models on that rollout's transitions (Eq. 8), ``epochs`` passes.

    Reward normalisation follows Burda et al. (ICLR 2019, Section 2.2): surprisal is divided
    by a running estimate of the standard deviation of its discounted sum (``gamma``). The
    repeated-action penalty (Eq. 9) is subtracted after normalisation, so that 0.01 keeps its
    meaning on the normalised scale. ``infos[i]["surprisal"]`` carries the raw r_t.
    """

    def __init__(self, venv: VecEnv, curiosity: Curiosity, n_steps: int = 128, epochs: int = 3,
                 gamma: float = 0.99, use_penalty: bool = True, seed: int = 0) -> None:
        super().__init__(venv)
        self.curiosity = curiosity
        self.n_steps, self.epochs, self.gamma = n_steps, epochs, gamma
        cfg = curiosity.config
        self.penalty = RepeatPenalty(venv.num_envs, cfg.penalty, cfg.penalty_after) if use_penalty else None
        self.return_rms = RunningMeanStd(shape=())
        self._returns = np.zeros(venv.num_envs)
        self._buffer: list[tuple[torch.Tensor, np.ndarray, torch.Tensor]] = []
        self._phi: torch.Tensor | None = None
        self._actions: np.ndarray | None = None
        self._gen = torch.Generator().manual_seed(seed)
        self.last_losses: dict[str, float] = {}

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._phi = self.curiosity.features(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self):  # type: ignore[no-untyped-def]
        obs, _, dones, infos = self.venv.step_wait()
        assert self._phi is not None and self._actions is not None, "reset() first"
        next_obs = obs
        if dones.any():
            next_obs = obs.copy()
            for i in np.flatnonzero(dones):
                next_obs[i] = infos[i]["terminal_observation"]
        phi_next = self.curiosity.features(next_obs)
        r = self.curiosity.reward(self._phi, self._actions, phi_next)
        self._buffer.append((self._phi, self._actions.copy(), phi_next))
        self._returns = self._returns * self.gamma + r
        self.return_rms.update(self._returns)
        self._returns[dones] = 0.0
        rewards = r / np.sqrt(self.return_rms.var + 1e-8)
        if self.penalty is not None:
            rewards = rewards - self.penalty(self._actions, dones)
        for i, info in enumerate(infos):
            info["surprisal"] = float(r[i])
        self._phi = self.curiosity.features(obs) if dones.any() else phi_next
        if len(self._buffer) >= self.n_steps:
            phi = torch.cat([b[0] for b in self._buffer])
            act = torch.as_tensor(np.concatenate([b[1] for b in self._buffer]))
            nxt = torch.cat([b[2] for b in self._buffer])
            self._buffer.clear()
            self.last_losses = self.curiosity.update(phi, act, nxt, self.epochs, generator=self._gen)
        return obs, rewards.astype(np.float32), dones, infos
