"""``ex2-train``: train a curiosity baseline with PPO on the train houses.

Reads top to bottom: arguments, seeding, environments, curiosity, PPO, the loop (inside SB3's
``learn``, observed by the monitor callback of :func:`_monitor`), export. PPO as in the paper (Section IV-A):
Adam, learning rate 1e-4, rollouts of 128 steps, 3 epochs per rollout, parallel environments.

Recipe v3 (the default): the penalty of Eq. 9 on the raw r_t, an exponential-moving reward
scale, observation normalisation before φ, a warm-up on random steps (observation statistics,
dynamics models, η on the paper's scale, reward scale:
:meth:`~baselines.curiosity_reward.CuriosityVecEnv.warm_up`), and a policy that sees its last 5 actions
and the collision flag beside the image (:class:`~ex2_gym.wrappers.PolicyInputs`), so that the
run length Eq. 9 penalises is part of what it observes. ``--recipe v2`` is the same with the
last action only; ``--recipe v1`` is the first shipped one.

A run folder holds ``checkpoint/`` (weights only, read back with ``torch.load(weights_only=True)``:
the PPO policy and its optimiser, the curiosity models with φ's statistics and η, the reward
normaliser and the step counters: what resuming needs), ``progress.csv``, ``curve.png`` and
``run.json``. Running the same command again resumes from the last checkpoint; Ctrl-C or
SIGTERM writes one after the rollout and PPO update in progress and exits with code 130 or
143 (a second signal stops at once, without saving). ``--export``
writes the policy alone (the shipped checkpoint) and its metadata.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import re
import shlex
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policy import CHECKPOINT_FORMAT, CHECKPOINT_VERSION
from baselines.stopping import TrainingStopped, stop_requests
from ex2_gym.interrupts import one_line_interrupt
from ex2_gym.schema import Count, Document, NonNegative, parse_json, validate


@dataclass
class Args:
    agent: str = "ex2"
    """``ex2`` (curiosity + repeated-action penalty), ``curiosity`` (no penalty) or ``coverage``
    (the env's ``reward="coverage"``, m² newly seen per step: the stack's sanity check, no curiosity)"""
    modality: str = "rgbd"
    """observation modality: ``rgbd``, ``rgb`` or ``depth`` (``ex2`` is always ``rgbd``)"""
    steps: int = 200_000
    """total environment steps over all parallel envs"""
    seed: int = 0
    """seeds PPO, the environments and the curiosity models"""
    n_envs: int = 4
    """parallel environments (each draws train houses)"""
    resolution: int = 84
    """rendered image size; the agents see 84x84 after preprocessing anyway"""
    learning_rate: float = 1e-4
    """PPO's Adam step size"""
    n_steps: int = 128
    """rollout length per env (the dynamics models train once per rollout too)"""
    n_epochs: int = 3
    """PPO epochs over each rollout"""
    batch_size: int = 128
    """PPO minibatch size"""
    gamma: float = 0.99
    """discount factor"""
    ent_coef: float = 0.01
    """PPO's entropy bonus coefficient"""
    checkpoint_every: int = 20_000
    """steps between checkpoints (rounded up to whole rollouts)"""
    out: str = ""
    """run folder (default ``runs/<agent>-<modality>-s<seed>``)"""
    export: str = ""
    """write the trained policy and its metadata here (``.pt``), e.g. baselines/checkpoints/ex2.pt"""
    export_only: bool = False
    """with ``--export``: export the run's last checkpoint as it is, without training (a snapshot
    of a run in progress, for a val check; the run folder is only read)"""
    subproc: bool = False
    """run the envs in subprocesses (SubprocVecEnv) instead of in this process"""
    recipe: str = "v3"
    """``v3`` or ``v2`` (module docstring), or ``v1`` (penalty after a running-std normalisation, no
    observation normalisation, no warm-up, image-only policy: the first shipped checkpoints)"""
    warmup_steps: int = 1024
    """random vector steps of the v2/v3 warm-up (per env)"""
    curiosity_options: str = ""
    """overrides of CuriosityConfig fields for ablations, ``KEY=VALUE,KEY=VALUE`` (e.g. ``obs_norm=false``)"""
    threads: int = 0
    """torch threads (0: torch's default)"""
    eval_every: int = 0
    """steps between evaluations of the policy on the val episode set (:mod:`baselines.train_eval`),
    at the checkpoints that cross a multiple of it and at the run's first and last; 0: none"""
    eval_episodes: int = 11
    """val episodes each evaluation runs (round-robin over the 11 val houses; at most 88)"""
    device: str = "auto"
    """where PPO's policy and the curiosity models run: ``auto`` (a CUDA GPU when torch sees one),
    ``cpu``, ``cuda`` or ``cuda:N``; the envs stay on the CPU. A run may resume on another device"""


def _number_problem(args: Args) -> str | None:
    """What is wrong with the numeric arguments (counts, discount, step size, warm-up), or None."""
    for name in ("steps", "n_envs", "n_steps", "n_epochs", "batch_size", "checkpoint_every", "resolution"):
        if getattr(args, name) <= 0:
            return f"--{name.replace('_', '-')} {getattr(args, name)}: expected a positive integer"
    if not 0 <= args.threads <= 256:
        return f"--threads {args.threads:.3g}: expected 0 (torch's default) to 256 torch threads"
    if args.n_envs > 256:
        return f"--n-envs {args.n_envs:.3g}: expected at most 256 environments (the default is 4)"
    if not 8 <= args.resolution <= 2048:
        return f"--resolution {args.resolution}: expected an image side of 8 to 2048 pixels (the recipes use 84)"
    if not 0.0 < args.gamma <= 1.0:
        return f"--gamma {args.gamma}: expected a discount in (0, 1]"
    if not (math.isfinite(args.learning_rate) and args.learning_rate > 0):
        return f"--learning-rate {args.learning_rate}: expected a positive step size"
    if not math.isfinite(args.ent_coef) or args.ent_coef < 0:
        return f"--ent-coef {args.ent_coef}: expected a finite coefficient >= 0"
    if args.eval_every < 0:
        return f"--eval-every {args.eval_every}: expected a number of steps >= 0 (0: no evaluation)"
    if not 1 <= args.eval_episodes <= 88:
        return f"--eval-episodes {args.eval_episodes}: expected 1 to 88 (the val set's episodes; 11 is one per house)"
    if args.warmup_steps < 0:
        return (f"--warmup-steps {args.warmup_steps}: expected a number of steps >= 0 (the {args.recipe} recipe's "
                "warm-up fits the curiosity module's statistics before training)")
    return None


def _field_help() -> dict[str, str]:
    """Each :class:`Args` field's docstring (the string under it), on one line, as its ``--help``."""
    import ast
    import inspect

    try:
        body = ast.parse(inspect.getsource(Args)).body[0].body  # type: ignore[attr-defined]
    except (OSError, TypeError):  # no source installed: the options go without their help
        return {}
    out: dict[str, str] = {}
    for field, doc in itertools.pairwise(body):
        if isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name) and isinstance(doc, ast.Expr) \
                and isinstance(doc.value, ast.Constant) and isinstance(doc.value.value, str):
            text = re.sub(r":[a-z]+:`([^`]+)`", r"\1", doc.value.value.replace("``", ""))  # Sphinx roles
            out[field.target.id] = " ".join(text.split())
    return out


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(prog="ex2-train", description=__doc__.split("\n\n")[0])
    helps = _field_help()
    for f in fields(Args):
        default = f.default
        flag = "--" + f.name.replace("_", "-")
        if isinstance(default, bool):
            parser.add_argument(flag, action="store_true", help=helps.get(f.name))
        else:
            shown = "" if default == "" else f" (default {default!r})"
            parser.add_argument(flag, type=type(default), default=default, help=helps.get(f.name, "") + shown)
    ns = parser.parse_args(argv)
    args = Args(**vars(ns))
    if args.agent not in AGENTS:
        parser.error(f"--agent {args.agent!r}: expected one of {', '.join(AGENTS)}")
    if args.modality not in ("rgbd", "rgb", "depth"):
        parser.error(f"--modality {args.modality!r}: expected rgbd, rgb or depth")
    if args.agent in ("ex2", "coverage") and args.modality != "rgbd":
        parser.error(f"--agent {args.agent} uses --modality rgbd (eX²'s inputs)")
    if args.agent == "coverage" and args.curiosity_options:
        parser.error("--curiosity-options: --agent coverage trains on the coverage reward and has no curiosity module")
    problem = _number_problem(args)
    if problem:
        parser.error(problem)
    if args.export_only and not args.export:
        parser.error("--export-only needs --export PATH (where to write the snapshot's policy)")
    from ex2_gym.paths import output_file_problem

    problem = output_file_problem(Path(args.export), "--export") if args.export else None
    if problem:
        parser.error(problem)
    if args.export and Path(args.export).suffix != ".pt":
        parser.error(f"--export {args.export!r}: expected a NAME.pt file (its metadata goes beside it, in NAME.json), "
                     f"e.g. --export {Path(args.export).with_suffix('.pt')}")
    if args.recipe not in RECIPES:
        parser.error(f"--recipe {args.recipe!r}: expected one of {', '.join(RECIPES)}")
    try:
        curiosity_config(args)
        from ex2_gym.device import resolve_device

        resolve_device(args.device)
    except ValueError as exc:
        parser.error(str(exc))
    if not args.out:
        args.out = f"runs/{args.agent}-{args.modality}-s{args.seed}"
    return args


#: The training signal of each ``--agent``: curiosity (Eq. 7), with the penalty of Eq. 9 for ``ex2``,
#: or the env's extrinsic coverage reward for ``coverage`` (exploring_exploration's coverage agent).
AGENTS = ("ex2", "curiosity", "coverage")

#: What each recipe sets: CuriosityConfig fields, the policy's inputs, the warm-up.
RECIPES: dict[str, dict[str, Any]] = {
    "v1": {"curiosity": {"penalty_on_raw": False, "reward_norm": "running", "obs_norm": False},
           "policy_inputs": "image", "warm_up": False},
    "v2": {"curiosity": {"penalty_on_raw": True, "reward_norm": "ema", "obs_norm": True},
           "policy_inputs": "image+state", "warm_up": True},
    "v3": {"curiosity": {"penalty_on_raw": True, "reward_norm": "ema", "obs_norm": True},
           "policy_inputs": "image+history", "warm_up": True},
}


def curiosity_config(args: Args):  # type: ignore[no-untyped-def]
    """The CuriosityConfig of a run: the recipe's settings, then ``--curiosity-options``."""
    from ex2_gym.curiosity_model import CuriosityConfig

    values: dict[str, Any] = dict(RECIPES[args.recipe]["curiosity"])
    known = {f.name: f.type for f in fields(CuriosityConfig)}
    for pair in filter(None, args.curiosity_options.split(",")):
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise ValueError(f"--curiosity-options {pair!r}: expected KEY=VALUE with KEY one of {', '.join(known)}")
        default = getattr(CuriosityConfig(), key)
        try:
            if isinstance(default, bool):
                if raw.lower() not in ("true", "false"):
                    raise ValueError
                values[key] = raw.lower() == "true"
            else:
                values[key] = type(default)(raw)
                if isinstance(values[key], float) and not math.isfinite(values[key]):
                    raise ValueError
        except ValueError:
            kind = "finite number" if isinstance(default, float) else type(default).__name__
            raise ValueError(f"--curiosity-options {pair!r}: {raw!r} is not a {kind}") from None
    try:
        return CuriosityConfig(**values)
    except ValueError as exc:  # a value out of its range: the flag, the key, the value and what is allowed
        raise ValueError(f"--curiosity-options: {str(exc).removeprefix('CuriosityConfig ')}") from None


def make_env_fn(args: Args, rank: int):  # type: ignore[no-untyped-def]
    def _make():  # type: ignore[no-untyped-def]
        import gymnasium as gym

        import ex2_gym  # noqa: F401
        from ex2_gym.wrappers import POLICY_INPUTS, PolicyInputs, paper_preprocessing

        env = gym.make("ExploreExplain-v0", scene="train", width=args.resolution, height=args.resolution,
                       reward="coverage" if args.agent == "coverage" else None)
        env = paper_preprocessing(env, modality=args.modality)
        history = POLICY_INPUTS[RECIPES[args.recipe]["policy_inputs"]]
        if history:
            env = PolicyInputs(env, history)
        env.reset(seed=args.seed * 1000 + rank)
        return env

    return _make


def _monitor(args: Args, run: Path, curiosity, start_step: int, total: int,  # type: ignore[no-untyped-def]
             stop: list[int], device: str = "cpu", reestimate: int = 0):
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class _Monitor(BaseCallback):
        """Progress bar (steps/s, surprisal), CSV log, periodic checkpoints, curve PNG, and with
        ``--eval-every`` the val evaluations (:mod:`baselines.train_eval`; their time is left out
        of the training's wall time and steps/s). A checkpoint is written at the start of a
        rollout, so that it holds the update of every step it counts; a stop request (``stop``
        not empty) ends training there too, once the rollout in progress and its PPO update
        are done."""

        def _on_rollout_start(self) -> None:
            if self.num_timesteps - self.last_ckpt >= args.checkpoint_every:  # after the last rollout's update
                self.save()
            self.stopping = bool(stop)
            self.held.next_rollout()

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, initial=start_step, unit="step", dynamic_ncols=True,
                            desc=f"{args.agent}-{args.modality}")
            self.t0 = time.perf_counter()
            self.steps0 = self.num_timesteps
            self.surprisal: list[float] = []
            self.rewards: list[float] = []
            self.areas: list[float] = []
            self.last_ckpt = self.num_timesteps
            self.csv_path = run / "progress.csv"
            new = not self.csv_path.exists()
            self.csv = self.csv_path.open("a", newline="")
            self.writer = csv.writer(self.csv)
            if new:
                self.writer.writerow(["steps", "wall_s", "steps_per_s", "surprisal_mean", "reward_mean",
                                      "forward_loss", "inverse_loss", "episodes", "area_seen_mean"])
            self.wall_before = _read_json(run / "run.json").get("wall_s", 0.0)
            self.eval_s = 0.0
            self.held = _HeldWeights(self.model, curiosity, reestimate)
            self.evaluate()  # the run's first point (step 0, or where it resumes) when none is yet

        def _on_step(self) -> bool:
            if self.stopping:  # the step just taken is not trained on: the checkpoint does not count it
                self.model.num_timesteps -= self.training_env.num_envs
                return False
            infos = self.locals["infos"]
            self.surprisal.extend(i.get("surprisal", np.nan) for i in infos)  # none for --agent coverage
            self.rewards.extend(float(r) for r in self.locals["rewards"])
            for done, info in zip(self.locals["dones"], infos):
                if done:
                    self.areas.append(float(info.get("area_seen", np.nan)))
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_rollout_end(self) -> None:
            elapsed = time.perf_counter() - self.t0 - self.eval_s
            sps = (self.num_timesteps - self.steps0) / max(elapsed, 1e-9)
            losses = getattr(self.training_env, "last_losses", None) or {}
            s_mean = float(np.mean(self.surprisal)) if self.surprisal and curiosity is not None else float("nan")
            self.writer.writerow([self.num_timesteps, round(self.wall_before + elapsed, 1), round(sps, 1),
                                  s_mean, float(np.mean(self.rewards)) if self.rewards else float("nan"),
                                  losses.get("forward_loss", float("nan")),
                                  losses.get("inverse_loss", float("nan")),
                                  len(self.areas), float(np.mean(self.areas)) if self.areas else float("nan")])
            self.csv.flush()
            self.bar.set_postfix(steps_s=f"{sps:.0f}", surprisal=f"{s_mean:.3f}")
            self.surprisal, self.rewards, self.areas = [], [], []

        def save(self) -> None:
            elapsed = time.perf_counter() - self.t0 - self.eval_s
            save_checkpoint(run, self.model, curiosity, self.training_env, self.wall_before + elapsed)
            self.last_ckpt = self.num_timesteps
            self.evaluate()
            plot_curve(run)

        def evaluate(self) -> None:
            self.eval_s += _evaluate(args, run, self.model, curiosity, device, self.bar)

        def _on_training_end(self) -> None:
            self.save()
            self.bar.close()
            self.csv.close()

    return _Monitor()


def _evaluate(args: Args, run: Path, model, curiosity, device: str, bar) -> float:  # type: ignore[no-untyped-def]
    """With ``--eval-every``, score the policy on val when it is due
    (:func:`baselines.train_eval.due`); return the seconds it took."""
    from baselines import train_eval

    steps = int(model.num_timesteps)
    if not train_eval.due(run, steps, args.eval_every, last_of_run=steps >= args.steps):
        return 0.0
    t0 = time.perf_counter()
    bar.set_description(f"{args.agent}-{args.modality} (evaluating on val)")
    row = train_eval.evaluate_checkpoint(
        run, steps, lambda path: export_policy(model, args, run, path, curiosity, steps=steps),
        args.agent, args.modality, args.eval_episodes, device)
    bar.set_description(f"{args.agent}-{args.modality}")
    half = "" if row["area_ci95"] is None else f" ± {row['area_ci95']:.1f}"
    bar.write(f"val at {steps:,} steps: area {row['area_mean']:.1f}{half} m², "
              f"paper's surprisal {row['surprisal_mean']:.2f} ({row['wall_s']:.0f} s)")
    return time.perf_counter() - t0


class _HeldWeights:
    """PPO's and the dynamics models' learning rates at 0 for the first ``rollouts`` rollouts
    (:meth:`next_rollout` at the start of each), then their own again: Adam's moments are
    estimated with the weights held still (:data:`MOMENT_ROLLOUTS`)."""

    def __init__(self, model, curiosity, rollouts: int) -> None:  # type: ignore[no-untyped-def]
        self.model, self.groups = model, [] if curiosity is None else curiosity.optimizer.param_groups
        self.rollouts, self.saved = rollouts, None

    def next_rollout(self) -> None:
        if self.rollouts > 0 and self.saved is None:
            self.saved = (self.model.lr_schedule, [g["lr"] for g in self.groups])
            self.model.lr_schedule = lambda _: 0.0
            for g in self.groups:
                g["lr"] = 0.0
        elif self.rollouts <= 0 and self.saved is not None:
            self.model.lr_schedule, rates = self.saved
            for g, lr in zip(self.groups, rates):
                g["lr"] = lr
            self.saved = None
        self.rollouts -= 1


class TrainRun(Document):
    """A training run's ``run.json``: its arguments and command, and at each checkpoint the steps
    trained and the wall time."""

    args: dict[str, Any]
    command: str = ""
    steps: Count = 0
    wall_s: NonNegative = 0.0


def _read_checkpoint(ckpt: Path, with_curiosity: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """``ppo.pt`` and (for a curiosity run) ``curiosity.pt`` of a run's ``checkpoint/``, each
    with the entries resuming reads; a damaged file is a one-line error naming it."""
    from ex2_gym.schema import load_weights

    fix = f"; the run cannot resume from it: move {ckpt} away to train from step 0, or train into a new --out"
    needs = {"ppo.pt": {"policy", "optimizer", "num_timesteps", "n_updates"},
             "curiosity.pt": {"curiosity", "optimizer", "normaliser"}}
    states = []
    for name in ("ppo.pt", "curiosity.pt") if with_curiosity else ("ppo.pt",):
        state = load_weights(ckpt / name, SystemExit, fix, where=f"ex2-train: error: {ckpt / name}")
        need = needs[name] - {"optimizer"} if isinstance(state, dict) and state.get("packed") else needs[name]
        if not isinstance(state, dict) or not need <= state.keys():
            raise SystemExit(f"ex2-train: error: {ckpt / name}: not an ex2-train checkpoint (it needs "
                             f"{', '.join(sorted(needs[name]))}){fix}")
        states.append(state)
    return states[0], (states[1] if with_curiosity else {})


def _read_json(path: Path) -> dict[str, Any]:
    """``run.json`` checked as :class:`TrainRun` (``{}`` for a new run)."""
    if not path.exists():
        return {}
    fix = ("; it records the run's arguments: restore it, or train into a new --out (the checkpoint beside it "
           "resumes only with its run.json)")
    doc = parse_json(path.read_bytes(), f"ex2-train: error: {path}", SystemExit, fix)
    validate(TrainRun, doc, f"ex2-train: error: {path}", SystemExit, fix, what="a training run's run.json")
    return dict(doc)


def save_checkpoint(run: Path, model, curiosity, venv, wall_s: float) -> None:  # type: ignore[no-untyped-def]
    """Write the checkpoint atomically (a fresh folder renamed over the old one), as tensors and
    plain values only, so that resuming loads it with ``weights_only=True`` (``curiosity`` is
    ``None`` for ``--agent coverage``, which has no ``curiosity.pt``)."""
    import shutil

    import torch

    tmp = run / "checkpoint.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    torch.save({"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict(),
                "num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates)},
               tmp / "ppo.pt")
    if curiosity is not None:
        torch.save({"curiosity": curiosity.state_dict(), "optimizer": curiosity.optimizer.state_dict(),
                    "normaliser": venv.normaliser.state_dict()}, tmp / "curiosity.pt")
    old = run / "checkpoint"
    if old.exists():
        shutil.rmtree(run / "checkpoint.old", ignore_errors=True)
        old.rename(run / "checkpoint.old")
    tmp.rename(old)
    shutil.rmtree(run / "checkpoint.old", ignore_errors=True)
    meta = _read_json(run / "run.json")
    meta.update({"steps": int(model.num_timesteps), "wall_s": round(wall_s, 1)})
    (run / "run.json").write_text(json.dumps(meta, indent=1) + "\n")


#: Rollouts trained at a learning rate of 0 after resuming from a packed checkpoint, so that
#: Adam's moments (dropped by :func:`pack_checkpoint`) are estimated again with the weights held
#: still: PPO's ``n_epochs`` x (rollout / ``batch_size``) steps and the dynamics models' steps of
#: each (without them every weight would move by the full learning rate in the first steps).
MOMENT_ROLLOUTS = 4

#: What a packed checkpoint says of itself (``packed`` in ``ppo.pt`` and ``curiosity.pt``).
PACKED = {"version": 1, "weights": "float16", "moments": "dropped, estimated again on resume"}


def _half(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` with each float32 tensor in float16; tensors that share storage (SB3's policy
    names its shared feature extractor three times) still share it, so it is stored once."""
    import torch

    done: dict[int, Any] = {}
    out = {}
    for key, value in state.items():
        if isinstance(value, torch.Tensor) and value.dtype == torch.float32:
            ptr = value.untyped_storage().data_ptr()
            if ptr not in done or done[ptr][0].shape != value.shape:
                done[ptr] = (value, value.half())
            value = done[ptr][1]
        out[key] = value
    return out


def _sha256_of(tensors: list[Any]) -> str:
    digest = hashlib.sha256()
    for t in tensors:
        digest.update(t.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def pack_checkpoint(ckpt: Path, out: Path) -> int:
    """Write a run's ``checkpoint/`` packed into ``out`` (``in_training.sh save`` carries it between
    machines): the policy and the dynamics models in float16, without the optimisers' moments,
    and without the curiosity module's fixed random features φ (rebuilt from their seed on resume,
    checked against the SHA-256 kept here); φ's observation statistics, η and the reward
    normaliser as they are. The training resumes from it (:data:`MOMENT_ROLLOUTS`). Returns
    the bytes written."""
    import torch

    from ex2_gym.schema import load_weights

    out.mkdir(parents=True, exist_ok=True)
    fix = "; pack a run's checkpoint/ folder (ex2-train writes ppo.pt and, for curiosity agents, curiosity.pt)"
    ppo = load_weights(ckpt / "ppo.pt", SystemExit, fix, where=f"ex2-train pack: error: {ckpt / 'ppo.pt'}")
    packed = ppo.get("packed") if isinstance(ppo, dict) else None
    written = 0
    for name in ("ppo.pt", "curiosity.pt"):
        if not (ckpt / name).is_file():
            continue
        state = ppo if name == "ppo.pt" else load_weights(ckpt / name, SystemExit, fix,
                                                          where=f"ex2-train pack: error: {ckpt / name}")
        if packed:
            doc = state
        elif name == "ppo.pt":
            doc = {"policy": _half(state["policy"]), "num_timesteps": state["num_timesteps"],
                   "n_updates": state["n_updates"], "packed": PACKED}
        else:
            weights = state["curiosity"]
            phi = sorted(k for k in weights if k.startswith("phi.net."))
            doc = {"curiosity": _half({k: v for k, v in weights.items() if k not in phi}),
                   "phi_sha256": _sha256_of([weights[k] for k in phi]), "phi_keys": phi,
                   "normaliser": state["normaliser"], "packed": PACKED}
        tmp = out / (name + ".tmp")
        torch.save(doc, tmp)
        tmp.replace(out / name)
        written += (out / name).stat().st_size
    return written


def _load_packed_curiosity(curiosity, state: dict[str, Any],  # type: ignore[no-untyped-def]
                           where: Path) -> None:
    """Load a packed ``curiosity.pt`` into ``curiosity``: φ is the one it was built with (its
    seed's), checked against the packed SHA-256; the rest is cast back to its own dtypes."""
    own = curiosity.state_dict()
    if _sha256_of([own[k] for k in state["phi_keys"]]) != state["phi_sha256"]:
        raise SystemExit(f"ex2-train: error: {where}: the random features φ built from this run's seed differ "
                         "from the packed run's (another torch or CuriosityConfig.features_seed); resume it where it "
                         "was packed, or train into a new --out")
    curiosity.load_state_dict(own | {k: v.to(own[k].dtype) for k, v in state["curiosity"].items()})


def plot_curve(run: Path) -> None:
    """``curve.png``: the training signal per step and the area seen per finished training
    episode, and with ``eval.csv`` (``--eval-every``) the val evaluations beside them: area
    seen and the paper's surprisal (Section IV-C) with the exploration surprisal, each a mean
    over the val episodes with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.train_eval import read_evals

    rows = list(csv.DictReader((run / "progress.csv").open()))
    if not rows:
        return
    evals = read_evals(run)
    steps = [int(r["steps"]) for r in rows]
    fig, axes = plt.subplots(1, 4 if evals else 2, figsize=(20 if evals else 10, 3.5))
    if all(r["surprisal_mean"] == "nan" for r in rows):  # --agent coverage
        axes[0].plot(steps, [float(r["reward_mean"]) for r in rows])
        axes[0].set_title("mean coverage reward per step (m² newly seen)")
    else:
        axes[0].plot(steps, [float(r["surprisal_mean"]) for r in rows])
        axes[0].set_title("mean surprisal per step (raw, Eq. 7)")
    area = [(s, float(r["area_seen_mean"])) for s, r in zip(steps, rows) if r["area_seen_mean"] != "nan"]
    if area:
        axes[1].plot(*zip(*area), "o-")
    axes[1].set_title("area seen per finished training episode (m²)")
    if evals:
        n = int(evals[-1]["episodes"])
        x = np.array([e["steps"] for e in evals])
        twin = axes[3].twinx()  # the exploration surprisal is some 30 times smaller than the paper's
        for ax, key, label, colour in ((axes[2], "area", "area seen", "C0"),
                                       (axes[3], "surprisal", "paper's surprisal (left)", "C0"),
                                       (twin, "explore_surprisal", "exploration surprisal (right)", "C1")):
            mean = np.array([e[f"{key}_mean"] for e in evals])
            half = np.nan_to_num(np.array([e[f"{key}_ci95"] for e in evals]))
            ax.plot(x, mean, "o-", label=label, color=colour)
            ax.fill_between(x, mean - half, mean + half, alpha=0.2, color=colour)
        axes[2].set_title(f"val: area seen (m², {n} episodes, 95 % CI)")
        axes[3].set_title(f"val: reference surprisal ({n} episodes, 95 % CI)")
        axes[3].legend(handles=axes[3].get_lines() + twin.get_lines(), loc="lower right")
    for ax in axes:
        ax.set_xlabel("environment steps")
    fig.tight_layout()
    fig.savefig(run / "curve.png")
    plt.close(fig)


def policy_kwargs(inputs: str) -> dict[str, Any]:
    """The PPO policy's architecture for ``inputs`` (``image``: SB3's CnnPolicy, Nature CNN to
    512 and linear heads; ``image+state`` / ``image+history``: the same CNN beside the state
    vector, one hidden layer of 128 in each head)."""
    if inputs == "image":
        return {"normalize_images": True}
    return {"normalize_images": True, "features_extractor_kwargs": {"cnn_output_dim": 512},
            "net_arch": {"pi": [128], "vf": [128]}}


def export_policy(model, args: Args, run: Path, path: Path, curiosity,  # type: ignore[no-untyped-def]
                  steps: int | None = None) -> None:
    """Write the shipped checkpoint: the policy weights (a plain state dict, ``torch.save``) and
    their metadata, from which :class:`baselines.policy.PolicyAgent` rebuilds the network
    (``steps``: the steps it was trained for, when not the run's last checkpoint's)."""
    import io

    import torch

    from ex2_gym.paths import write_atomic

    buffer = io.BytesIO()
    torch.save({k: v.cpu() for k, v in model.policy.state_dict().items()}, buffer)  # loads on any machine
    write_atomic(path, buffer.getvalue())
    meta = _read_json(run / "run.json")
    config = None if curiosity is None else asdict(curiosity.config) | {"eta": float(curiosity.eta)}
    inputs = RECIPES[args.recipe]["policy_inputs"]
    doc = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
        "agent": args.agent, "modality": args.modality, "recipe": args.recipe,
        "policy": {"inputs": inputs, "kwargs": policy_kwargs(inputs)},
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "penalty": args.agent == "ex2", "curiosity": config, "warm_up": meta.get("warm_up"),
        "reward": "coverage" if curiosity is None else "curiosity",
        # beyond the paper: a named variant, never reported as eX² (ex2_gym.curiosity_model.CuriosityConfig)
        "variant": "novelty" if curiosity is not None and curiosity.config.novelty_bonus > 0 else None,
        "steps": meta.get("steps") if steps is None else steps, "seed": args.seed, "wall_s": meta.get("wall_s"),
        "command": meta.get("command"), "carried": meta.get("carried", []),
        "ppo": {k: getattr(args, k) for k in (
            "learning_rate", "n_steps", "n_epochs", "batch_size", "gamma", "ent_coef", "n_envs", "resolution")},
    }
    write_atomic(path.with_suffix(".json"), json.dumps(doc, indent=1) + "\n")


def _resume(args: Args, run: Path, model, curiosity, venv) -> int:  # type: ignore[no-untyped-def]
    """Load the run's checkpoint (full, or packed by :func:`pack_checkpoint`) into the model,
    the curiosity module and the reward normaliser; return the rollouts to train at a learning
    rate of 0 (:data:`MOMENT_ROLLOUTS` after a packed checkpoint, which is listed in ``run.json``'s
    ``carried``)."""
    ckpt = run / "checkpoint"
    ppo, state = _read_checkpoint(ckpt, curiosity is not None)
    packed = bool(ppo.get("packed"))
    if curiosity is not None:
        if state.get("packed"):
            _load_packed_curiosity(curiosity, state, ckpt / "curiosity.pt")
        else:
            curiosity.load_state_dict(state["curiosity"])
            curiosity.optimizer.load_state_dict(state["optimizer"])
        venv.normaliser.load_state_dict(state["normaliser"])
    own = model.policy.state_dict()
    model.policy.load_state_dict({k: v.to(own[k].dtype) for k, v in ppo["policy"].items()})
    if not packed:
        model.policy.optimizer.load_state_dict(ppo["optimizer"])
    model.num_timesteps, model._n_updates = ppo["num_timesteps"], ppo["n_updates"]
    print(f"resuming {run} at step {model.num_timesteps}" + (
        f" from a packed checkpoint (Adam's moments estimated again over {MOMENT_ROLLOUTS} rollouts at a "
        "learning rate of 0)" if packed else ""), file=sys.stderr)
    if not packed or args.export_only:
        return 0
    previous = _read_json(run / "run.json")
    carried = previous.setdefault("carried", [])
    if not carried or carried[-1].get("steps") != model.num_timesteps:  # once, however often it is resumed
        carried.append({"steps": int(model.num_timesteps), "packed": PACKED,
                        "moments": f"{MOMENT_ROLLOUTS} rollouts ({MOMENT_ROLLOUTS * args.n_steps * args.n_envs} "
                                   "steps) at learning rate 0 after resuming"})
        (run / "run.json").write_text(json.dumps(previous, indent=1) + "\n")
    return MOMENT_ROLLOUTS


def train(args: Args) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from baselines.curiosity_reward import CuriosityVecEnv
    from ex2_gym.curiosity_model import Curiosity
    from ex2_gym.device import hold_freed_memory, resolve_device
    from ex2_gym.wrappers import MODALITIES, PAPER_STACK

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    hold_freed_memory()
    run = Path(args.out)
    if args.export_only and not (run / "checkpoint" / "ppo.pt").is_file():
        raise SystemExit(f"ex2-train: error: --export-only: {run} holds no checkpoint yet; train first (the same "
                         "command without --export-only)")
    run.mkdir(parents=True, exist_ok=True)
    previous = _read_json(run / "run.json")
    free = {"steps": 0, "export": "", "device": "", "export_only": False, "out": "", "eval_every": 0,
            "eval_episodes": 0}  # what a resume may change
    if previous and previous.get("args", {}) | free != asdict(args) | free:
        raise SystemExit(f"ex2-train: error: {run} holds a run with other arguments "
                         f"({previous.get('args')}); use another --out")
    if not previous:
        previous = {"args": asdict(args), "command": " ".join(
            ["ex2-train"] + [shlex.quote(a) for a in sys.argv[1:]])}
        (run / "run.json").write_text(json.dumps(previous, indent=1) + "\n")

    recipe = RECIPES[args.recipe]
    set_random_seed(args.seed)
    fns = [make_env_fn(args, i) for i in range(args.n_envs)]
    base = SubprocVecEnv(fns) if args.subproc else DummyVecEnv(fns)
    base.seed(args.seed)
    device = resolve_device(args.device)
    curiosity: Curiosity | None = None
    venv: Any = base  # --agent coverage: PPO takes the env's coverage reward as it is
    if args.agent != "coverage":
        curiosity = Curiosity(curiosity_config(args), in_channels=len(MODALITIES[args.modality]) * PAPER_STACK)
        curiosity.to(device)
        venv = CuriosityVecEnv(base, curiosity, n_steps=args.n_steps, epochs=args.n_epochs, gamma=args.gamma,
                               use_penalty=args.agent == "ex2", seed=args.seed)
    ckpt = run / "checkpoint"
    tb = None
    try:
        import tensorboard  # noqa: F401

        tb = str(run / "tb")
    except ImportError:
        pass
    policy = "CnnPolicy" if recipe["policy_inputs"] == "image" else "MultiInputPolicy"
    model = PPO(policy, venv, learning_rate=args.learning_rate, n_steps=args.n_steps,
                n_epochs=args.n_epochs, batch_size=args.batch_size, gamma=args.gamma,
                ent_coef=args.ent_coef, seed=args.seed, device=device, verbose=0, tensorboard_log=tb,
                policy_kwargs=policy_kwargs(recipe["policy_inputs"]))
    reestimate = 0  # rollouts at a learning rate of 0 (after a packed checkpoint: MOMENT_ROLLOUTS)
    if (ckpt / "ppo.pt").exists():
        reestimate = _resume(args, run, model, curiosity, venv)
    elif recipe["warm_up"] and args.warmup_steps > 0 and curiosity is not None:
        t0 = time.perf_counter()
        stats = venv.warm_up(args.warmup_steps)
        stats["wall_s"] = round(time.perf_counter() - t0, 1)
        previous["warm_up"] = stats
        (run / "run.json").write_text(json.dumps(previous, indent=1) + "\n")
        print(f"warm-up: {json.dumps(stats)}", file=sys.stderr)
    remaining = 0 if args.export_only else args.steps - model.num_timesteps
    if remaining > 0:
        with stop_requests("the rollout and PPO update in progress") as stop:
            model.learn(remaining, callback=_monitor(args, run, curiosity, model.num_timesteps, args.steps, stop,
                                                     str(device), reestimate), reset_num_timesteps=False)
        if stop and model.num_timesteps < args.steps:
            venv.close()
            raise TrainingStopped(ckpt, stop[0])
    venv.close()
    if args.export:
        export_policy(model, args, run, Path(args.export), curiosity)
    return run


def pack_main(argv: list[str]) -> int:
    """``ex2-train pack RUN/checkpoint OUT``: :func:`pack_checkpoint`."""
    parser = argparse.ArgumentParser(prog="ex2-train pack", description=pack_checkpoint.__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", type=Path, help="a run's checkpoint/ folder")
    parser.add_argument("out", type=Path, help="the folder to write the packed ppo.pt (and curiosity.pt) into")
    ns = parser.parse_args(argv)
    if not (ns.checkpoint / "ppo.pt").is_file():
        parser.error(f"{ns.checkpoint}: holds no ppo.pt; pass a run's checkpoint/ folder (runs/NAME/checkpoint)")
    if ns.out.resolve() == ns.checkpoint.resolve():
        parser.error(f"{ns.out}: is the checkpoint itself; pack it into another folder")
    written = pack_checkpoint(ns.checkpoint, ns.out)
    print(f"packed {ns.checkpoint} into {ns.out} ({written / 1e6:.1f} MB)")
    return 0


@one_line_interrupt("ex2-train", "stopped at once, without saving: the run's last checkpoint is kept, and the "
                    "same command resumes from it")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["pack"]:
        return pack_main(argv[1:])
    args = parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", str(os.cpu_count() or 1))
    try:
        run = train(args)
    except TrainingStopped as exc:  # the shell's code for a process ended by that signal
        print(f"ex2-train: {exc}", file=sys.stderr)
        raise SystemExit(128 + exc.signum) from None
    print(f"run folder: {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
