"""What a training run's curiosity reward pays for: the mean reward per step (Eq. 7, with the
run's calibrated η; the penalty of Eq. 9 left out) of the control agents' transitions under the
run's forward model, frozen, split by action and collision. Run on a checkpoint of ``ex2-train``:

    python -m baselines.probe runs/v3-ex2-rgbd [--houses val/00,val/03,val/06] [--steps 300] [-o probe.json]

``-o`` keeps the table with what it was measured on (the run, its step, the houses, the steps),
so that a figure quoted from it has its file (``benchmark/probe/``).

A policy trained on this reward drifts towards the behaviour with the highest figure, so the
table says which behaviours the run is being pushed to (issue #9: alternate and spin above
random).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

AGENTS = ("baselines.random", "baselines.controls:bump", "baselines.controls:spin", "baselines.controls:alternate")


def probe(run: Path, houses: list[str], steps: int = 300, agents: tuple[str, ...] = AGENTS
          ) -> dict[str, dict[str, float]]:
    """Per agent: the mean reward of all its steps, of forward steps that moved, of forward steps
    that collided, of turns, and the number of collisions (NaN where an agent has no such step)."""
    import gymnasium as gym
    import torch

    import ex2_gym  # noqa: F401
    from baselines.train import Args, curiosity_config
    from ex2_gym.agents import agent_info, load_agent
    from ex2_gym.curiosity_model import Curiosity
    from ex2_gym.wrappers import MODALITIES, PAPER_STACK, FrameStack

    meta = json.loads((run / "run.json").read_text())
    args = Args(**meta["args"])
    curiosity = Curiosity(curiosity_config(args), in_channels=len(MODALITIES[args.modality]) * PAPER_STACK)
    state = torch.load(run / "checkpoint" / "curiosity.pt", map_location="cpu", weights_only=True)
    curiosity.load_state_dict(state["curiosity"])
    out: dict[str, dict[str, float]] = {}
    for spec in agents:
        actions, bumps, rewards = [], [], []
        for i, house in enumerate(houses):
            env = gym.make("ExploreExplain-v0", scene=house, width=args.resolution, height=args.resolution)
            obs, info = env.reset(seed=i)
            agent = load_agent(spec)
            agent.reset(i)
            stack = FrameStack(args.resolution, args.resolution, modality=args.modality)
            x = stack.reset(obs)
            for _ in range(steps):
                a = int(agent.act(obs, agent_info(info)))
                obs, _, terminated, truncated, info = env.step(a)
                y = stack.step(obs)
                rewards.append(float(curiosity.reward(curiosity.features(x[None]), np.array([a]),
                                                      curiosity.features(y[None]))[0]))
                actions.append(a)
                bumps.append(bool(info.get("collision", False)))
                x = y
                if terminated or truncated:
                    break
            env.close()
        a, c, r = np.array(actions), np.array(bumps), np.array(rewards)
        out[spec] = {"all": _mean(r, np.ones_like(c)), "forward_moved": _mean(r, (a == 0) & ~c),
                     "forward_collided": _mean(r, (a == 0) & c), "turn": _mean(r, a != 0),
                     "collisions": float(((a == 0) & c).sum())}
    return out


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].mean()) if mask.any() else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.probe", description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="an ex2-train run folder (with checkpoint/curiosity.pt)")
    parser.add_argument("--houses", default="val/00,val/03,val/06", help="comma-separated scenes")
    parser.add_argument("--steps", type=int, default=300, help="steps per house and agent")
    parser.add_argument("-o", "--out", type=Path, help="also write the table, with what it was measured on, as JSON")
    args = parser.parse_args(argv)
    if not (args.run / "checkpoint" / "curiosity.pt").is_file() or not (args.run / "run.json").is_file():
        parser.error(f"{args.run}: not an ex2-train run folder with a checkpoint (checkpoint/curiosity.pt, run.json)")
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: expected at least 1")
    if args.out is not None:
        from ex2_gym.paths import output_file_problem

        problem = output_file_problem(args.out, "-o")
        if problem:
            parser.error(problem)
    import torch

    torch.set_num_threads(1)
    houses = [h for h in args.houses.split(",") if h]
    table = probe(args.run, houses, args.steps)
    print("| agent | reward per step | forward, moved | forward, collided | turn | collisions |")
    print("|---|---|---|---|---|---|")
    for spec, row in table.items():
        print(f"| {spec} | {row['all']:.4f} | {row['forward_moved']:.4f} | {row['forward_collided']:.4f} | "
              f"{row['turn']:.4f} | {row['collisions']:.0f} |")
    if args.out is not None:
        from ex2_gym.metrics.speech_records import write_json

        meta = json.loads((args.run / "run.json").read_text())
        write_json({"run": args.run.name, "args": meta.get("args", {}), "step": _step(args.run), "houses": houses,
                    "steps": args.steps,  # an agent with no such step: null (NaN in the printed table)
                    "probe": {spec: {k: None if v != v else v for k, v in row.items()} for spec, row in table.items()}},
                   args.out)
        print(f"wrote {args.out}")
    return 0


def _step(run: Path) -> int | None:
    """The training step of the run's checkpoint (``num_timesteps`` in ``checkpoint/ppo.pt``)."""
    import torch

    try:
        state = torch.load(run / "checkpoint" / "ppo.pt", map_location="cpu", weights_only=True)
        return int(state["num_timesteps"])
    except (OSError, KeyError, TypeError, ValueError, RuntimeError):
        return None


if __name__ == "__main__":
    sys.exit(main())
