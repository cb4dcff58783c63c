"""Benchmark of issue #12: environment steps per second of ``ex2-train`` (eX², recipe v3).

    python -m pytest benchmark/test_train_speed.py --benchmark-only

Each round is a fresh ``ex2-train`` process (so each sets its own torch threads) training the
eX² agent from scratch for 4,096 steps (4 envs x 128-step rollouts x 8 PPO iterations) into
a new folder, with a 64-step random warm-up instead of 1,024 so that the round times PPO
rather than the warm-up; the process's start-up (imports, building the envs) is included.
Parameters: torch threads (1: how ``train.sh`` runs two jobs on two cores; 2: one job alone)
and where the envs step (in the process, SB3's ``DummyVecEnv``, or in subprocesses,
``SubprocVecEnv``).

``test_ppo_minibatch_update`` times what bounds the update (issue 45): one of PPO's minibatch
steps on the policy's Nature CNN (forward, backward and Adam on 128 stacks of ``8 x 84 x 84``),
with its arithmetic counted from the layer shapes, so that the figure reads as GFLOP/s against
the core's peak; in torch's default (NCHW) memory layout and in ``channels_last``.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import tempfile

import pytest

STEPS = 4096
MINIBATCH = 128  # the recipe's PPO batch_size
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


def _nature_cnn_macs(in_channels: int = 8, size: int = 84) -> tuple[int, int]:
    """Multiply-adds of one image's forward through the Nature CNN (SB3's ``NatureCNN`` to 512),
    and of the first convolution alone (its input needs no gradient)."""
    layers = [(in_channels, 32, 8, 4), (32, 64, 4, 2), (64, 64, 3, 1)]
    macs, first, side = 0, 0, size
    for c_in, c_out, k, stride in layers:
        side = (side - k) // stride + 1
        layer = side * side * c_out * c_in * k * k
        first = first or layer
        macs += layer
    return macs + side * side * 64 * 512, first


@pytest.mark.parametrize(("threads", "layout"), [(1, "nchw"), (1, "channels_last"), (2, "nchw")])
def test_ppo_minibatch_update(benchmark, threads, layout):
    import torch
    from torch import nn

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv2d(8, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
                        nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten(), nn.Linear(3136, 512), nn.ReLU(),
                        nn.Linear(512, 4))
    x = torch.rand(MINIBATCH, 8, 84, 84)
    if layout == "channels_last":
        net = net.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)

    def step() -> None:
        opt.zero_grad()
        net(x).sum().backward()
        opt.step()

    try:
        benchmark.pedantic(step, rounds=20, warmup_rounds=3)
    finally:
        torch.set_num_threads(before)
    macs, first = _nature_cnn_macs()
    # backward: the weight gradients (as many multiply-adds as the forward) and the input
    # gradients of every layer but the first
    flops = 2 * MINIBATCH * (3 * macs - first)
    benchmark.extra_info["gflop"] = round(flops / 1e9, 2)
    benchmark.extra_info["gflop_per_s"] = round(flops / 1e9 / benchmark.stats.stats.median, 1)
