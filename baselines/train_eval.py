"""``ex2-train --eval-every N``: score a training's policy on a fixed val episode set as it trains.

At each checkpoint that crosses a multiple of ``N`` steps (and at the first and the last
checkpoint of a run, so that a curve starts and ends where the run does), the policy is exported as it stands
(``evals/step-<steps>.pt`` and its manifest, kept in the run folder: the run's own history of
checkpoints) and run by ``ex2-bench``'s engine (:func:`ex2_gym.evaluation.run.run_episodes_here`)
over the first ``--eval-episodes`` episodes of the shipped ``val`` set, taken round-robin over
its houses (11: one per val house). The reference scorer then gives Table I's measures for each
episode (:func:`ex2_gym.metrics.navigation.episode_scores`): area seen (m²), objects seen, the
paper's surprisal (reference surprisal summed over 20-step windows, Section IV-C), the novel-view
and the exploration surprisal. Their means and 95 % intervals go to ``eval.csv``, one row per
evaluation, which :func:`baselines.train.plot_curve` draws beside the return.

An evaluation does not move the training: the random states of Python, NumPy and torch are
restored afterwards, so a run with ``--eval-every`` trains the same steps as one without.
"""

from __future__ import annotations

import csv
import math
import random
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

#: The agent module ``ex2-bench`` runs for each ``ex2-train --agent`` (with the exported snapshot).
AGENT_MODULES = {"ex2": "baselines.ex2", "curiosity": "baselines.curiosity", "coverage": "baselines.coverage"}

#: The episode set an evaluation scores (shipped, 8 episodes in each of the 11 val houses).
EVAL_SET = "val"

#: ``eval.csv``'s columns: the step count, the episodes, then each measure's mean and 95 % half-width.
MEASURES = ("area", "objects", "surprisal", "explore_surprisal", "novel_surprisal")
COLUMNS = ["steps", "episodes", "wall_s"] + [f"{m}_{s}" for m in MEASURES for s in ("mean", "ci95")]


def eval_path(run: Path) -> Path:
    return run / "eval.csv"


def evaluated_steps(run: Path) -> list[int]:
    """The step counts already evaluated in ``run`` (``eval.csv``'s rows)."""
    path = eval_path(run)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [int(row["steps"]) for row in csv.DictReader(f)]


def read_evals(run: Path) -> list[dict[str, float]]:
    """``eval.csv``'s rows as numbers (NaN where a measure had no value)."""
    path = eval_path(run)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [{k: float(v) if v not in ("", "nan") else math.nan for k, v in row.items()}
                for row in csv.DictReader(f)]


def due(run: Path, steps: int, every: int, last_of_run: bool = False) -> bool:
    """Whether the checkpoint at ``steps`` is evaluated: ``every`` > 0 and either nothing was
    evaluated yet, or ``steps`` crosses a multiple of ``every`` past the last evaluation, or it
    is the run's last checkpoint (``last_of_run``) and not evaluated yet."""
    if every <= 0:
        return False
    done = evaluated_steps(run)
    if not done:
        return True
    last = max(done)
    return steps > last and (last_of_run or steps // every > last // every)


def agent_spec(agent: str, modality: str, snapshot: Path) -> tuple[str, dict[str, Any]]:
    """The ``ex2-bench`` agent and options that run ``snapshot`` (an exported policy)."""
    options: dict[str, Any] = {"checkpoint": str(snapshot)}
    if agent == "curiosity":
        options["modality"] = modality
    return AGENT_MODULES[agent], options


def evaluate_snapshot(snapshot: Path, agent: str, modality: str, episodes: int,
                      device: str = "cpu") -> dict[str, Any]:
    """Run the exported policy ``snapshot`` on the first ``episodes`` episodes of the val set
    (round-robin over its houses) and return each measure's mean and 95 % half-width."""
    module, options = agent_spec(agent, modality, snapshot)
    return evaluate_agent(module, options, episodes, device)


def evaluate_agent(module: str, options: dict[str, Any], episodes: int, device: str = "cpu") -> dict[str, Any]:
    """:func:`evaluate_snapshot` for any ``ex2-bench`` agent (``module`` with ``options``), e.g.
    ``baselines.random``, the reference a training's curve is read against."""
    from ex2_gym.evaluation.arguments import round_robin
    from ex2_gym.evaluation.episodes import load_episode_set
    from ex2_gym.evaluation.records import read_record, record_path
    from ex2_gym.evaluation.run import RunSpec, run_episodes_here
    from ex2_gym.metrics.navigation import episode_scores
    from ex2_gym.metrics.stats import mean_ci95

    doc, all_episodes = load_episode_set(EVAL_SET)
    chosen = round_robin(all_episodes)[:episodes]
    spec = RunSpec(agent=module, agent_options=options, steps=doc["steps"], device=device,
                   episode_set={"name": doc["name"], "checksum": doc["checksum"]})
    out = Path(tempfile.mkdtemp(prefix="ex2-train-eval-"))
    try:
        list(run_episodes_here(spec, chosen, out, batch=len(chosen)))
        scores = [episode_scores(read_record(record_path(out, e.id))) for e in chosen]
    finally:
        shutil.rmtree(out, ignore_errors=True)
    row: dict[str, Any] = {"episodes": len(chosen)}
    for m in MEASURES:
        s = mean_ci95(score[m] for score in scores)
        row[f"{m}_mean"], row[f"{m}_ci95"] = s.mean, s.ci95
    return row


def evaluate_checkpoint(run: Path, steps: int, export: Any, agent: str, modality: str, episodes: int,
                        device: str = "cpu") -> dict[str, Any]:
    """Export the policy at ``steps`` into ``run/evals/`` (``export(path)`` writes it and its
    manifest), score it (:func:`evaluate_snapshot`) and append the row to ``eval.csv``; the
    random states of Python, NumPy and torch are as they were before."""
    import torch

    states = random.getstate(), np.random.get_state(), torch.get_rng_state()
    t0 = time.perf_counter()
    try:
        snapshot = run / "evals" / f"step-{steps:08d}.pt"
        export(snapshot)
        row = {"steps": steps} | evaluate_snapshot(snapshot, agent, modality, episodes, device)
    finally:
        random.setstate(states[0])
        np.random.set_state(states[1])
        torch.set_rng_state(states[2])
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    path = eval_path(run)
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if new:
            writer.writeheader()
        writer.writerow({k: ("nan" if row.get(k) is None else row[k]) for k in COLUMNS})
    return row


__all__ = ["AGENT_MODULES", "COLUMNS", "EVAL_SET", "MEASURES", "agent_spec", "due", "evaluate_agent",
           "evaluate_checkpoint", "evaluate_snapshot", "evaluated_steps", "read_evals"]
