"""``ex2-train``: train, stop, resume and export the PPO baselines."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest


def test_train_smoke_then_resume(tmp_path):
    from baselines.train import main

    out = tmp_path / "run"
    common = ["--agent", "ex2", "--n-envs", "2", "--n-steps", "64", "--warmup-steps", "32",
              "--checkpoint-every", "128", "--out", str(out)]
    assert main([*common, "--steps", "256", "--export", str(tmp_path / "p.pt")]) == 0
    rows = (out / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("steps,wall_s,steps_per_s,surprisal_mean") and len(rows) == 3
    assert (out / "curve.png").exists() and (out / "checkpoint" / "ppo.pt").exists()
    run = json.loads((out / "run.json").read_text())
    assert run["warm_up"]["transitions"] == 64 and run["warm_up"]["eta"] > 0
    del run["args"]["device"]  # a run folder written before --device existed resumes, on any device
    (out / "run.json").write_text(json.dumps(run))
    assert main([*common, "--steps", "384", "--device", "cpu"]) == 0
    assert json.loads((out / "run.json").read_text())["steps"] == 384
    before = (out / "run.json").read_text()  # a snapshot of the run as it stands: read only, no training
    assert main([*common, "--steps", "999999", "--export-only", "--export", str(tmp_path / "snap.pt")]) == 0
    assert json.loads((tmp_path / "snap.json").read_text())["steps"] == 384 and (out / "run.json").read_text() == before
    with pytest.raises(SystemExit, match="holds no checkpoint yet"):
        main([*common[:-1], str(tmp_path / "empty"), "--export-only", "--export", str(tmp_path / "x.pt")])
    with pytest.raises(SystemExit):
        main([*common, "--export-only"])
    from baselines.probe import probe

    table = probe(out, ["val/00"], steps=6, agents=("baselines.controls:spin", "baselines.controls:bump"))
    assert table["baselines.controls:spin"]["turn"] > 0 and np.isnan(table["baselines.controls:spin"]["forward_moved"])
    assert table["baselines.controls:bump"]["forward_moved"] > 0
    from baselines.probe import main as probe_main

    assert probe_main([str(out), "--houses", "val/00", "--steps", "6", "-o", str(tmp_path / "probe.json")]) == 0
    kept = json.loads((tmp_path / "probe.json").read_text())  # valid JSON: no step of a kind is null, not NaN
    assert kept["step"] == 384 and kept["houses"] == ["val/00"] and kept["steps"] == 6
    assert kept["probe"]["baselines.controls:spin"]["forward_moved"] is None
    from baselines.policy import PolicyAgent

    meta = json.loads((tmp_path / "p.json").read_text())
    assert meta["version"] == 2 and meta["policy"]["inputs"] == "image+history" and meta["recipe"] == "v3"
    assert meta["curiosity"]["eta"] == pytest.approx(run["warm_up"]["eta"])
    agent = PolicyAgent(tmp_path / "p.pt")
    agent.reset(0)
    obs = {"rgb": np.zeros((84, 84, 3), np.uint8), "depth": np.zeros((84, 84, 1), np.float32)}
    assert agent.act(obs, {"collision": False}) in (0, 1, 2)
    assert agent.act(obs, {"collision": True}) in (0, 1, 2)


def test_the_coverage_agent_trains_on_area_seen_resumes_and_loads(tmp_path, capsys):
    """``--agent coverage``: eX²'s network and PPO settings on the env's coverage reward, no
    curiosity module; it resumes, exports a checkpoint ``baselines.coverage`` loads, and refuses
    curiosity options and other modalities."""
    from baselines.coverage import make_agent
    from baselines.train import main

    out = tmp_path / "cov"
    common = ["--agent", "coverage", "--n-envs", "2", "--n-steps", "64", "--checkpoint-every", "128",
              "--out", str(out)]
    assert main([*common, "--steps", "128"]) == 0
    assert not (out / "checkpoint" / "curiosity.pt").exists() and "warm_up" not in json.loads(
        (out / "run.json").read_text())
    assert main([*common, "--steps", "256", "--export", str(tmp_path / "c.pt")]) == 0
    rows = [r.split(",") for r in (out / "progress.csv").read_text().splitlines()[1:]]
    assert len(rows) == 2 and all(r[3] == "nan" and float(r[4]) >= 0 for r in rows)  # reward: m² per step
    meta = json.loads((tmp_path / "c.json").read_text())
    assert meta["agent"] == "coverage" and meta["reward"] == "coverage" and meta["curiosity"] is None
    assert meta["steps"] == 256 and meta["policy"]["inputs"] == "image+history" and not meta["penalty"]
    agent = make_agent(checkpoint=tmp_path / "c.pt")
    agent.reset(0)
    obs = {"rgb": np.zeros((84, 84, 3), np.uint8), "depth": np.zeros((84, 84, 1), np.float32)}
    assert agent.act(obs, {"collision": False}) in (0, 1, 2)
    for bad in (["--modality", "rgb"], ["--curiosity-options", "penalty=0"]):
        with pytest.raises(SystemExit):
            main(["--agent", "coverage", *bad, "--out", str(tmp_path / "x")])
        assert "--agent coverage" in capsys.readouterr().err


def test_train_stopped_by_sigterm_saves_after_its_rollout_and_resumes(tmp_path, monkeypatch, capsys):
    """A session's end (SIGTERM) or Ctrl-C mid-rollout: the rollout and its PPO update finish,
    the checkpoint counts the steps trained on, the exit code is the signal's, and the same
    command goes on from there."""
    import os
    import signal

    import torch

    from baselines.curiosity_reward import CuriosityVecEnv
    from baselines.train import main

    out = tmp_path / "run"
    common = ["--agent", "ex2", "--n-envs", "2", "--n-steps", "64", "--warmup-steps", "0",
              "--checkpoint-every", "100000", "--out", str(out), "--steps", "384"]
    real, calls = CuriosityVecEnv.step_wait, []

    def terminated_in_the_first_rollout(self):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 10:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(self)

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(CuriosityVecEnv, "step_wait", terminated_in_the_first_rollout)
    with pytest.raises(SystemExit) as stopped:
        main(common)
    assert stopped.value.code == 128 + signal.SIGTERM
    assert "rerun the same command to resume" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) == before
    ppo = torch.load(out / "checkpoint" / "ppo.pt", weights_only=True)
    assert ppo["num_timesteps"] == 128 and ppo["n_updates"] > 0  # one rollout of 64 x 2, trained on
    monkeypatch.setattr(CuriosityVecEnv, "step_wait", real)
    assert main(common) == 0
    assert torch.load(out / "checkpoint" / "ppo.pt", weights_only=True)["num_timesteps"] == 384


def test_train_refuses_unknown_curiosity_options(capsys):
    from baselines.train import parse_args

    assert parse_args(["--curiosity-options", "obs_norm=false,penalty=0.05"]).curiosity_options
    with pytest.raises(SystemExit):
        parse_args(["--curiosity-options", "nope=1"])
    assert "KEY one of eta" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--curiosity-options", "obs_norm=maybe"])
    assert "is not a bool" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--device", "tpu"])
    assert "--device 'tpu': expected auto, cpu, cuda or cuda:N" in capsys.readouterr().err
    # values out of their range (issue 44): refused naming the key, the value and what is allowed
    for option, allowed in (("beta=5", "in [0, 1]"), ("lam=-1", "λ > 0"), ("eta=-3", "η > 0"),
                            ("penalty_after=-2", "from 1 to 1000"), ("penalty=-0.1", "penalty >= 0"),
                            ("reward_norm=bogus", "'ema' or 'running'"), ("reward_norm_decay=1", "in (0, 1)")):
        with pytest.raises(SystemExit):
            parse_args(["--curiosity-options", option])
        err = capsys.readouterr().err
        assert f"--curiosity-options: {option.split('=')[0]}=" in err and allowed in err, option
    # the exported weights and their metadata are two files: NAME.pt and NAME.json
    with pytest.raises(SystemExit):
        parse_args(["--export", "x.json"])
    assert "expected a NAME.pt file" in capsys.readouterr().err


def test_eval_every_scores_the_val_set_at_checkpoints_without_moving_the_training(tmp_path):
    """``--eval-every`` writes ``eval.csv`` (the run's first point, then each checkpoint that
    crosses a multiple) and draws it in ``curve.png``; each row is what ``ex2-bench`` gives for
    that checkpoint's policy on the same val episodes, and the training's weights are the
    same as without evaluations."""
    import csv

    import torch

    from baselines.train import main
    from ex2_gym.evaluation.cli import main as bench

    common = ["--agent", "ex2", "--n-envs", "2", "--n-steps", "64", "--warmup-steps", "16",
              "--checkpoint-every", "128", "--steps", "256"]
    assert main([*common, "--out", str(tmp_path / "plain")]) == 0
    assert main([*common, "--out", str(tmp_path / "eval"), "--eval-every", "128", "--eval-episodes", "1"]) == 0
    rows = list(csv.DictReader((tmp_path / "eval" / "eval.csv").open()))
    assert [int(r["steps"]) for r in rows] == [0, 128, 256] and all(r["episodes"] == "1" for r in rows)
    assert (tmp_path / "eval" / "curve.png").exists() and not (tmp_path / "plain" / "eval.csv").exists()
    plain = torch.load(tmp_path / "plain" / "checkpoint" / "ppo.pt", weights_only=True)["policy"]
    evaluated = torch.load(tmp_path / "eval" / "checkpoint" / "ppo.pt", weights_only=True)["policy"]
    assert all(torch.equal(plain[k], evaluated[k]) for k in plain)
    snapshot = tmp_path / "eval" / "evals" / "step-00000128.pt"
    assert json.loads(snapshot.with_suffix(".json").read_text())["steps"] == 128
    assert bench(["--agent", "baselines.ex2", "--agent-option", f"checkpoint={snapshot}", "--split", "val",
                  "--episodes", "1", "--out", str(tmp_path / "bench")]) == 0
    summary = json.loads((tmp_path / "bench" / "results.json").read_text())["summary"]
    for key in ("area", "objects", "surprisal", "explore_surprisal"):
        assert float(rows[1][f"{key}_mean"]) == pytest.approx(summary[key]["mean"]), key
    # a run resumes with evaluations added (or their period changed): the next crossing is scored
    assert main([*common[:-1], "384", "--out", str(tmp_path / "plain"), "--eval-every", "256",
                 "--eval-episodes", "1"]) == 0
    assert [int(r["steps"]) for r in csv.DictReader((tmp_path / "plain" / "eval.csv").open())] == [256, 384]
    with pytest.raises(SystemExit):
        main([*common, "--eval-every", "-1"])


def test_a_packed_checkpoint_travels_small_and_resumes_with_its_moments_estimated_again(tmp_path, capsys):
    """``ex2-train pack`` writes the checkpoint in float16 without Adam's moments or φ (rebuilt
    from its seed); the same command resumes from it, holds the weights still for
    ``MOMENT_ROLLOUTS`` rollouts while Adam's moments fill again, then trains on, and the
    carry is listed in ``run.json`` and the export's manifest."""
    import shutil

    import torch

    from baselines.train import MOMENT_ROLLOUTS, main

    run = tmp_path / "run"
    common = ["--agent", "ex2", "--n-envs", "2", "--n-steps", "64", "--warmup-steps", "16",
              "--checkpoint-every", "128", "--out", str(run)]
    assert main([*common, "--steps", "256"]) == 0
    full = sum(f.stat().st_size for f in (run / "checkpoint").iterdir())
    assert main(["pack", str(run / "checkpoint"), str(tmp_path / "packed")]) == 0
    assert sum(f.stat().st_size for f in (tmp_path / "packed").iterdir()) < full / 5
    before = torch.load(run / "checkpoint" / "ppo.pt", weights_only=True)["policy"]
    shutil.rmtree(run / "checkpoint")
    shutil.copytree(tmp_path / "packed", run / "checkpoint")
    held = 256 + MOMENT_ROLLOUTS * 128  # the weights stay as packed through the last held rollout's update
    assert main([*common, "--steps", str(held)]) == 0
    assert "from a packed checkpoint" in capsys.readouterr().err
    after = torch.load(run / "checkpoint" / "ppo.pt", weights_only=True)
    assert set(after) >= {"optimizer"} and all(
        torch.equal(after["policy"][k], before[k].half().float()) for k in before)
    assert after["optimizer"]["state"], "Adam's moments are estimated again"
    assert main([*common, "--steps", str(held + 256), "--export", str(tmp_path / "p.pt")]) == 0
    trained = torch.load(run / "checkpoint" / "ppo.pt", weights_only=True)["policy"]
    assert not all(torch.equal(trained[k], after["policy"][k]) for k in before), "it trains again after"
    carried = json.loads((run / "run.json").read_text())["carried"]
    assert [c["steps"] for c in carried] == [256]
    assert json.loads((tmp_path / "p.json").read_text())["carried"] == carried
    # φ rebuilt from another seed is not the packed run's: refused, naming the file
    shutil.rmtree(run / "checkpoint")
    shutil.copytree(tmp_path / "packed", run / "checkpoint")
    state = torch.load(run / "checkpoint" / "curiosity.pt", weights_only=True)
    state["phi_sha256"] = "0" * 64
    torch.save(state, run / "checkpoint" / "curiosity.pt")
    with pytest.raises(SystemExit, match="random features"):
        main([*common, "--steps", str(held + 512)])


def test_the_learning_curve_reads_a_run_against_references_on_the_same_episodes(tmp_path, capsys):
    """``benchmark/learning_curve.py`` draws a run's ``eval.csv`` by PPO update (4 envs x 128
    steps each) beside references scored on as many val episodes, and refuses references of
    another episode count, naming both files."""
    import csv
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "learning_curve", Path(__file__).resolve().parent.parent / "benchmark" / "learning_curve.py")
    assert spec is not None and spec.loader is not None
    curve = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(curve)
    COLUMNS, STEPS_PER_UPDATE, main = curve.COLUMNS, curve.STEPS_PER_UPDATE, curve.main

    assert STEPS_PER_UPDATE == 512  # the paper's 10,000 updates are the 5.12M steps of ex2-10k
    evals, refs = tmp_path / "eval.csv", tmp_path / "refs.csv"
    with evals.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for k, steps in enumerate((0, 128_000, 256_000)):
            w.writerow({c: 1.0 for c in COLUMNS} | {"steps": steps, "episodes": 11, "area_mean": 40 + k})
    with refs.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["agent", "episodes", "area_mean", "area_ci95", "surprisal_mean"])
        w.writeheader()
        w.writerow({"agent": "random", "episodes": 11, "area_mean": 50.2, "area_ci95": 13.8, "surprisal_mean": "nan"})
    out = tmp_path / "docs" / "curve.png"
    assert main(["--evals", str(evals), "--references-file", str(refs), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with refs.open("a", newline="") as f:
        f.write("ex2,8,40.0,1.0,80.0\n")
    with pytest.raises(SystemExit, match=rf"{refs}.*\['11', '8'\] episodes.*{evals} 11.*--episodes 11"):
        main(["--evals", str(evals), "--references-file", str(refs), "--out", str(out)])
    with pytest.raises(SystemExit, match=rf"cannot read {tmp_path / 'no.csv'} .*pass a run's eval.csv"):
        main(["--evals", str(tmp_path / "no.csv"), "--references-file", str(refs), "--out", str(out)])
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit, match=r"other.csv has no column steps, episodes, area_mean"):
        main(["--evals", str(tmp_path / "other.csv"), "--references-file", str(refs), "--out", str(out)])
