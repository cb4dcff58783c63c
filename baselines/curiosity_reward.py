"""Curiosity as the reward of a stable-baselines3 PPO: the training glue of the eX² agents.

:class:`CuriosityVecEnv` wraps the training envs and replaces their reward with the surprisal
of ``ex2_gym.curiosity_model`` (Eq. 7), minus the repeated-action penalty (Eq. 9), normalised by the
running scale of the discounted intrinsic return (:class:`ReturnNormaliser`, Burda et al.,
ICLR 2019, Section 2.2); it trains the forward and inverse models on each rollout (Eq. 8).
A warm-up on random steps (:meth:`CuriosityVecEnv.warm_up`) fits the observation statistics,
the dynamics models, the surprisal scale η and the reward normaliser before the policy takes
its first step. It lives here, beside ``ex2-train``, so that the library's frozen reference
scorer never imports stable-baselines3.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from ex2_gym.curiosity_model import N_ACTIONS, PAPER_RANDOM_STEP_SURPRISAL, Curiosity, RepeatPenalty


class ReturnNormaliser:
    """Scale of the intrinsic reward (Burda et al., Section 2.2): the standard deviation of the
    discounted intrinsic return, estimated either over all steps so far (``"running"``, the v1
    recipe, which never forgets its first rollouts) or as an exponential moving estimate
    (``"ema"``, ``decay`` per vector step) that follows the surprisal as the models learn."""

    def __init__(self, mode: str = "ema", decay: float = 0.999) -> None:
        if mode not in ("ema", "running"):
            raise ValueError(f"reward_norm={mode!r}: expected 'ema' or 'running'")
        self.mode, self.decay = mode, decay
        self.rms = RunningMeanStd(shape=())
        self.m1, self.m2, self.started = 0.0, 0.0, False

    def update(self, returns: np.ndarray) -> None:
        returns = np.asarray(returns, dtype=np.float64)
        if self.mode == "running":
            self.rms.update(returns)
            return
        m1, m2 = float(returns.mean()), float((returns**2).mean())
        if not self.started:
            self.m1, self.m2, self.started = m1, m2, True
        else:
            self.m1 = self.decay * self.m1 + (1 - self.decay) * m1
            self.m2 = self.decay * self.m2 + (1 - self.decay) * m2

    @property
    def std(self) -> float:
        var = float(self.rms.var) if self.mode == "running" else max(self.m2 - self.m1**2, 0.0)
        return float(np.sqrt(var + 1e-8))

    def state_dict(self) -> dict[str, float | str | bool]:
        return {"mode": self.mode, "mean": float(self.rms.mean), "var": float(self.rms.var),
                "count": float(self.rms.count), "m1": self.m1, "m2": self.m2, "started": self.started}

    def load_state_dict(self, state: dict[str, float | str | bool]) -> None:
        if state.get("mode", "running") != self.mode:
            raise ValueError(f"reward normaliser state is {state.get('mode')!r}, this run uses {self.mode!r}")
        self.rms.mean, self.rms.var, self.rms.count = (np.float64(state["mean"]), np.float64(state["var"]),
                                                       float(state["count"]))
        self.m1, self.m2, self.started = float(state.get("m1", 0.0)), float(state.get("m2", 0.0)), bool(
            state.get("started", False))


def _image(obs):  # type: ignore[no-untyped-def]
    """The image part of an observation batch (a plain array, or the ``"image"`` of a Dict)."""
    return obs["image"] if isinstance(obs, dict) else obs


class CuriosityVecEnv(VecEnvWrapper):
    """A stable-baselines3 ``VecEnvWrapper`` that replaces the reward with curiosity.

    The route SB3's maintainers recommend for intrinsic rewards: the wrapper sees every
    transition, so it computes the surprisal r_t (Eq. 7) of each step and, every ``n_steps``
    vector steps (one PPO rollout when ``n_steps`` matches PPO's), trains the forward and
    inverse models on that rollout's transitions (Eq. 8), ``epochs`` passes. Observations are
    arrays or Dicts whose ``"image"`` φ reads (the policy may see more, see
    :class:`~ex2_gym.wrappers.PolicyInputs`).

    The reward is (r_t − p_t) / σ: the repeated-action penalty p_t (Eq. 9) is taken from the
    raw surprisal, as the paper writes it, and σ (:class:`ReturnNormaliser`) is the scale of
    the discounted surprisal return (Burda et al.), so normalisation rescales the whole
    reward and keeps the penalty's weight relative to r_t. With ``penalty_on_raw=False`` (the
    v1 recipe) the penalty is subtracted after normalisation instead. ``infos[i]["surprisal"]``
    carries the raw r_t.
    """

    def __init__(self, venv: VecEnv, curiosity: Curiosity, n_steps: int = 128, epochs: int = 3,
                 gamma: float = 0.99, use_penalty: bool = True, seed: int = 0) -> None:
        super().__init__(venv)
        self.curiosity = curiosity
        self.n_steps, self.epochs, self.gamma = n_steps, epochs, gamma
        cfg = curiosity.config
        self.penalty = RepeatPenalty(venv.num_envs, cfg.penalty, cfg.penalty_after) if use_penalty else None
        self.normaliser = ReturnNormaliser(cfg.reward_norm, cfg.reward_norm_decay)
        self._returns = np.zeros(venv.num_envs)
        self._buffer: list[tuple[torch.Tensor, np.ndarray, torch.Tensor]] = []
        self._phi: torch.Tensor | None = None
        self._actions: np.ndarray | None = None
        self._gen = torch.Generator().manual_seed(seed)
        self._rng = np.random.default_rng(seed)
        self.last_losses: dict[str, float] = {}
        self._visits: list[dict[tuple[int, int], int]] = [{} for _ in range(venv.num_envs)]

    def warm_up(self, steps: int, epochs: int = 5, calibrate_eta: bool = True) -> dict[str, float]:
        """Before training: ``steps`` uniform-random vector steps, then (a) the observation
        statistics of φ (when the config asks for them), (b) ``epochs`` passes of the dynamics
        models over those transitions, (c) η calibrated so that the random agent's mean r_t
        equals :data:`PAPER_RANDOM_STEP_SURPRISAL` (the paper's scale, on which p = 0.01 was
        chosen), and (d) the reward normaliser started from their discounted returns. Returns
        what it measured."""
        n = self.venv.num_envs
        obs = _image(self.venv.reset())
        images, nexts, actions, dones_all = [], [], [], []
        for _ in range(steps):
            act = self._rng.integers(0, N_ACTIONS, size=n)
            self.venv.step_async(act)
            nobs, _, dones, infos = self.venv.step_wait()
            nimg = _image(nobs)
            nxt = nimg.copy()
            for i in np.flatnonzero(dones):
                nxt[i] = _image(infos[i]["terminal_observation"])
            images.append(obs.copy())
            nexts.append(nxt)
            actions.append(act)
            dones_all.append(dones.copy())
            obs = nimg
        img = np.concatenate(images)
        if self.curiosity.config.obs_norm:
            self.curiosity.phi.set_statistics(img)
        phi = torch.cat([self.curiosity.features(x) for x in np.array_split(img, max(1, len(img) // 512))])
        phi_n = torch.cat([self.curiosity.features(x) for x in
                           np.array_split(np.concatenate(nexts), max(1, len(img) // 512))])
        act_t = torch.as_tensor(np.concatenate(actions))
        losses = self.curiosity.update(phi, act_t, phi_n, epochs, generator=self._gen)
        self.curiosity.eta.fill_(1.0)
        e = self.curiosity.reward(phi, act_t, phi_n)
        if calibrate_eta:
            self.curiosity.eta.fill_(PAPER_RANDOM_STEP_SURPRISAL / max(float(e.mean()), 1e-12))
        r = (e * float(self.curiosity.eta)).reshape(steps, n)
        ret = np.zeros(n)
        for t in range(steps):
            ret = ret * self.gamma + r[t]
            self.normaliser.update(ret)
            ret[dones_all[t]] = 0.0
        self._returns[:] = 0.0
        self._phi = None
        return {"transitions": float(len(act_t)), "surprisal_eta1": float(e.mean()),
                "eta": float(self.curiosity.eta), "reward_std": self.normaliser.std, **losses}

    def novelty(self, infos: list[dict], dones: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        """The episodic novelty bonus of this step (``CuriosityConfig.novelty_bonus``): b / √n
        for the n-th visit of each env's 0.25 m cell this episode; counts restart at ``dones``."""
        out = np.zeros(len(infos))
        for i, info in enumerate(infos):
            x, y = float(info["pose"][0]), float(info["pose"][1])
            cell = (int(np.floor(x / 0.25)), int(np.floor(y / 0.25)))
            n = self._visits[i][cell] = self._visits[i].get(cell, 0) + 1
            out[i] = self.curiosity.config.novelty_bonus / np.sqrt(n)
            if dones[i]:
                self._visits[i] = {}
        return out

    def reset(self):  # type: ignore[no-untyped-def]
        obs = self.venv.reset()
        self._visits = [{} for _ in range(self.venv.num_envs)]
        self._phi = self.curiosity.features(_image(obs))
        if self.penalty is not None:
            self.penalty = RepeatPenalty(self.venv.num_envs, self.penalty.penalty, self.penalty.after)
        self._returns[:] = 0.0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self):  # type: ignore[no-untyped-def]
        obs, _, dones, infos = self.venv.step_wait()
        assert self._phi is not None and self._actions is not None, "reset() first"
        img = _image(obs)
        next_img = img
        if dones.any():
            next_img = img.copy()
            for i in np.flatnonzero(dones):
                next_img[i] = _image(infos[i]["terminal_observation"])
        phi_next = self.curiosity.features(next_img)
        r = self.curiosity.reward(self._phi, self._actions, phi_next)
        self._buffer.append((self._phi, self._actions.copy(), phi_next))
        self._returns = self._returns * self.gamma + r
        self.normaliser.update(self._returns)
        self._returns[dones] = 0.0
        p = self.penalty(self._actions, dones) if self.penalty is not None else 0.0
        if self.curiosity.config.novelty_bonus > 0:
            p = p - self.novelty(infos, dones)
        if self.curiosity.config.penalty_on_raw:
            rewards = (r - p) / self.normaliser.std
        else:
            rewards = r / self.normaliser.std - p
        for i, info in enumerate(infos):
            info["surprisal"] = float(r[i])
        self._phi = self.curiosity.features(img) if dones.any() else phi_next
        if len(self._buffer) >= self.n_steps:
            phi = torch.cat([b[0] for b in self._buffer])
            act = torch.as_tensor(np.concatenate([b[1] for b in self._buffer]))
            nxt = torch.cat([b[2] for b in self._buffer])
            self._buffer.clear()
            self.last_losses = self.curiosity.update(phi, act, nxt, self.epochs, generator=self._gen)
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos
