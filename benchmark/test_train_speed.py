"""Benchmark of issue #12: environment steps per second of ``ex2-train`` (eX², recipe v3).

    python -m pytest benchmark/test_train_speed.py --benchmark-only

Each round is a fresh ``ex2-train`` process (so each sets its own torch threads) training the
eX² agent from scratch for 4,096 steps (4 envs x 128-step rollouts x 8 PPO iterations) into
a new folder, with a 64-step random warm-up instead of 1,024 so that the round times PPO
rather than the warm-up; the process's start-up (imports, building the envs) is included.
Parameters: torch threads (1: how ``train.sh`` runs two jobs on two cores; 2: one job alone)
and where the envs step (in the process, SB3's ``DummyVecEnv``, or in subprocesses,
``SubprocVecEnv``).
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import tempfile

import pytest

STEPS = 4096
_counter = itertools.count()


@pytest.mark.parametrize(("threads", "subproc"), [(1, False), (2, False), (2, True)])
def test_train_steps_per_second(benchmark, threads, subproc):
    def run() -> None:
        out = tempfile.mkdtemp(prefix=f"ex2-train-speed-{next(_counter)}-")
        cmd = [sys.executable, "-m", "baselines.train", "--agent", "ex2", "--steps", str(STEPS),
               "--warmup-steps", "64", "--checkpoint-every", str(10 * STEPS), "--threads", str(threads),
               "--out", out] + (["--subproc"] if subproc else [])
        env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
        subprocess.run(cmd, check=True, capture_output=True, env=env, timeout=1800)

    benchmark.pedantic(run, rounds=2, warmup_rounds=0)
    benchmark.extra_info["steps_per_s"] = STEPS / benchmark.stats.stats.median
