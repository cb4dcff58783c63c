"""Benchmark of issue #4: episodes per minute of ``ex2-bench`` with the eX² agent.

    python -m pytest benchmark/test_bench_speed.py --benchmark-only

Each round runs 16 full episodes (1,000 steps) of the ``test`` set into a fresh folder,
including the workers' start-up (spawn, imports, loading the agent and the reference model),
with ``batch`` episodes in lockstep per worker.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import pytest

from ex2_gym.evaluation.cli import round_robin
from ex2_gym.evaluation.episodes import load_episode_set
from ex2_gym.evaluation.run import RunSpec, run_episodes

N_EPISODES = 16
_counter = itertools.count()


@pytest.mark.parametrize(("workers", "batch"), [(1, 1), (2, 1), (1, 8), (2, 8)])
def test_bench_episodes_per_minute(benchmark, workers, batch):
    doc, episodes = load_episode_set("test")
    episodes = round_robin(episodes)[:N_EPISODES]
    spec = RunSpec("baselines.ex2", {}, {"name": doc["name"], "checksum": doc["checksum"]}, doc["steps"])

    def run() -> None:
        out = Path(tempfile.mkdtemp(prefix=f"ex2-bench-speed-{next(_counter)}-"))
        for _ in run_episodes(spec, episodes, out, workers, batch):
            pass

    benchmark.pedantic(run, rounds=2, warmup_rounds=0)
    per_min = N_EPISODES / benchmark.stats.stats.median * 60
    benchmark.extra_info["episodes_per_minute"] = per_min
    benchmark.extra_info["test_split_minutes"] = 1008 / per_min


N_AGENT_EPISODES = 6


@pytest.mark.parametrize("agent", ["baselines.random", "baselines.frontier"])
def test_bench_seconds_per_episode_by_agent(benchmark, agent):
    """Issue 28: the frontier planner runs inside the bench at no more than twice random's wall
    time per episode. One worker, 6 full episodes of ``test`` (one per house, round robin) per
    round, workers' start-up included; compare ``seconds_per_episode`` of the two rows."""
    doc, episodes = load_episode_set("test")
    episodes = round_robin(episodes)[:N_AGENT_EPISODES]
    spec = RunSpec(agent, {}, {"name": doc["name"], "checksum": doc["checksum"]}, doc["steps"])

    def run() -> None:
        out = Path(tempfile.mkdtemp(prefix=f"ex2-bench-agent-{next(_counter)}-"))
        for _ in run_episodes(spec, episodes, out, 1, 1):
            pass

    benchmark.pedantic(run, rounds=3, warmup_rounds=1)
    benchmark.extra_info["seconds_per_episode"] = benchmark.stats.stats.median / N_AGENT_EPISODES


def _fresh_process(code: str) -> None:
    import subprocess
    import sys

    subprocess.run([sys.executable, "-c", code], check=True, env={**__import__("os").environ, "OMP_NUM_THREADS": "1"})


@pytest.mark.parametrize("what", ["import", "load"])
def test_bench_policy_agent_start_up(benchmark, what):
    """Issue 31: a fresh process that imports the eX² agent's module (``import``) or also
    builds the shipped policy for inference (``load``; no optimiser, so no ``torch._dynamo``)."""
    code = "import baselines.ex2" if what == "import" else \
        "from ex2_gym.agents import load_agent; load_agent('baselines.ex2')"
    benchmark.pedantic(_fresh_process, args=(code,), rounds=3, warmup_rounds=1)


@pytest.mark.parametrize("workers", [1, 2])
def test_bench_short_run_start_up(benchmark, tmp_path, workers):
    """Issue 31: a one-episode, 40-step ``ex2-bench`` run as the CLI runs it (a fresh process);
    one worker runs in-process since issue 31, two in spawned worker processes."""
    import json

    from ex2_gym.evaluation.episodes import draw_episode_set

    split = tmp_path / "short.json"
    split.write_text(json.dumps(draw_episode_set("short", "val", per_house=1, houses=1, seed=0, steps=40)))
    runs = itertools.count()

    def run() -> None:
        _fresh_process("import sys; from ex2_gym.evaluation.cli import main; "
                       "sys.exit(main(['--agent', 'baselines.random', "
                       f"'--split', '{split}', '--workers', '{workers}', '--out', '{tmp_path}/run{next(runs)}']))")

    benchmark.pedantic(run, rounds=3, warmup_rounds=1)
