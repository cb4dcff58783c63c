"""``baselines/checkpoints/in_training.sh``: trainings in progress carried to a fresh machine."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).parents[1] / "baselines" / "checkpoints" / "in_training.sh"
#: A guard against a hung script, not a timing: packing a state starts torch, which on a machine
#: busy with a training took over 60 s.
HANG_S = 900


def _run(root: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    env = (os.environ if env is None else env) | {"IN_TRAINING_RUNS": "v3-curiosity-depth captions"}
    return subprocess.run(["bash", str(root / "baselines" / "checkpoints" / "in_training.sh"), *args],
                          capture_output=True, text=True, timeout=HANG_S, env=env)


def _commit(root: Path, *paths: Path) -> None:
    """Commit ``paths`` into a repository at ``root``: what a clone of the checkout has."""
    git = ["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    if not (root / ".git").exists():
        subprocess.run(git + ["init", "-q"], check=True)
    subprocess.run(git + ["add", "-f", *map(str, paths)], check=True)
    subprocess.run(git + ["commit", "-q", "-m", "ship"], check=True)


def test_save_then_restore_on_a_fresh_tree_keeps_the_resumable_state(tmp_path):
    (tmp_path / "baselines" / "checkpoints").mkdir(parents=True)
    shutil.copy(SCRIPT, tmp_path / "baselines" / "checkpoints" / "in_training.sh")
    import torch

    run = tmp_path / "runs" / "v3-curiosity-depth"
    (run / "checkpoint").mkdir(parents=True)
    weight = torch.randn(64, 64)
    torch.save({"policy": {"pi.weight": weight, "pi_features.weight": weight}, "optimizer": {"state": {1: weight}},
                "num_timesteps": 40448, "n_updates": 79}, run / "checkpoint" / "ppo.pt")
    torch.save({"curiosity": {"phi.net.0.weight": torch.ones(8), "forward_model.net.0.weight": weight,
                              "eta": torch.tensor(0.5, dtype=torch.float64)},
                "optimizer": {"state": {1: weight}}, "normaliser": {"mode": "ema"}},
               run / "checkpoint" / "curiosity.pt")
    (run / "run.json").write_text('{"steps": 40448}')
    (run / "checkpoint.tmp").mkdir()
    (run / "checkpoint.tmp" / "ppo.pt").write_bytes(b"half-written")
    (run / "evals").mkdir()
    (run / "evals" / "step-00000000.pt").write_bytes(b"a snapshot policy")
    (run / "eval.csv").write_text("steps\n0\n")
    caps = tmp_path / "runs" / "captions"
    (caps / "backbone").mkdir(parents=True)
    (caps / "backbone" / "checkpoint.pt").write_bytes(b"backbone")
    (caps / "regions.pt").write_bytes(b"recomputed")
    (caps / "captioner-L1").mkdir()
    (caps / "captioner-L1" / "checkpoint.pt").write_bytes(b"captioner")
    assert _run(tmp_path, "save").returncode == 0
    keep = tmp_path / "baselines" / "checkpoints" / "in-training"
    # a policy run's state travels packed (ex2-train pack): float16, no moments, no φ; its snapshots stay
    ppo = torch.load(keep / "v3-curiosity-depth" / "checkpoint" / "ppo.pt", weights_only=True)
    assert ppo["packed"] and "optimizer" not in ppo and ppo["num_timesteps"] == 40448
    assert torch.equal(ppo["policy"]["pi.weight"], weight.half())
    curiosity = torch.load(keep / "v3-curiosity-depth" / "checkpoint" / "curiosity.pt", weights_only=True)
    assert set(curiosity["curiosity"]) == {"forward_model.net.0.weight", "eta"} and "optimizer" not in curiosity
    assert curiosity["curiosity"]["eta"].dtype == torch.float64 and curiosity["phi_keys"] == ["phi.net.0.weight"]
    assert not (keep / "v3-curiosity-depth" / "checkpoint.tmp").exists()
    assert not (keep / "v3-curiosity-depth" / "evals").exists()
    assert (keep / "v3-curiosity-depth" / "eval.csv").is_file()
    assert not (keep / "captions" / "regions.pt").exists()
    shutil.rmtree(tmp_path / "runs")  # the next session's fresh machine
    res = _run(tmp_path, "restore")
    assert res.returncode == 0 and "restored" in res.stdout
    assert torch.equal(torch.load(run / "checkpoint" / "ppo.pt", weights_only=True)["policy"]["pi.weight"],
                       weight.half())
    assert (caps / "backbone" / "checkpoint.pt").read_bytes() == b"backbone"
    # a finished backbone travels as its final weights only
    (caps / "backbone" / "backbone.pt").write_bytes(b"final")
    assert _run(tmp_path, "save").returncode == 0
    assert (keep / "captions" / "backbone" / "backbone.pt").read_bytes() == b"final"
    assert not (keep / "captions" / "backbone" / "checkpoint.pt").exists()
    assert (keep / "captions" / "captioner-L1" / "checkpoint.pt").read_bytes() == b"captioner"
    (run / "run.json").write_text('{"steps": 80896}')  # trained further here: restore must not go back
    res = _run(tmp_path, "restore")
    assert "kept runs/v3-curiosity-depth" in res.stdout and (run / "run.json").read_text() == '{"steps": 80896}'
    assert _run(tmp_path, "nonsense").returncode == 2


def test_a_shipped_captioner_is_not_carried_or_restored(tmp_path):
    checkpoints = tmp_path / "baselines" / "checkpoints"
    (checkpoints / "in-training" / "captions" / "captioner-L1").mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    (checkpoints / "in-training" / "captions" / "captioner-L1" / "checkpoint.pt").write_bytes(b"epoch 2")
    (checkpoints / "in-training" / "captions" / "captioner-L1" / "run.json").write_text(_schedule_run("coco-epochs"))
    (checkpoints / "in-training" / "captions" / "house-captions-v1.json.gz").write_bytes(b"data")
    (checkpoints / "captioner-L1.pt").write_bytes(b"shipped")  # its training finished and was exported
    (checkpoints / "captioner-L1.json").write_text(_schedule_manifest("coco-epochs"))
    _commit(tmp_path, checkpoints / "captioner-L1.pt", checkpoints / "captioner-L1.json")
    assert _run(tmp_path, "restore").returncode == 0
    caps = tmp_path / "runs" / "captions"
    assert (caps / "house-captions-v1.json.gz").read_bytes() == b"data"
    assert not (caps / "captioner-L1").exists()  # not trained again from its old state
    (caps / "captioner-L2").mkdir()
    (caps / "captioner-L2" / "checkpoint.pt").write_bytes(b"L2 in training")
    assert _run(tmp_path, "save").returncode == 0
    kept = checkpoints / "in-training" / "captions"
    assert (kept / "captioner-L2" / "checkpoint.pt").read_bytes() == b"L2 in training"
    assert not (checkpoints / "in-training" / "captions" / "captioner-L1").exists()


def _schedule_run(schedule: str) -> str:
    return json.dumps({"args": {"layers": 3, "lr_schedule": schedule}})


def _schedule_manifest(schedule: str) -> str:
    return json.dumps({"format": "ex2-captioner", "training": {"lr_schedule": schedule}})


def test_an_ablation_beside_an_export_of_another_schedule_keeps_travelling(tmp_path):
    """captioner-L3.pt (scaled warm-up) is on this machine, and the 3-layer run in training is the
    coco-epochs ablation: its state travels. The export of the run's own schedule, or an export
    whose manifest cannot be read, decide as their schedules say (the unknown: carried)."""
    checkpoints = tmp_path / "baselines" / "checkpoints"
    checkpoints.mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    run = tmp_path / "runs" / "captions" / "captioner-L3"
    run.mkdir(parents=True)
    (run / "checkpoint.pt").write_bytes(b"ablation, epoch 2")
    (run / "run.json").write_text(_schedule_run("coco-epochs"))
    (checkpoints / "captioner-L3.pt").write_bytes(b"the scaled-warm-up model")
    _commit(tmp_path, checkpoints / "captioner-L3.pt")
    kept = checkpoints / "in-training" / "captions" / "captioner-L3" / "checkpoint.pt"
    for manifest, carried in ((_schedule_manifest("scaled-warmup"), True), ("not json", True),
                              (_schedule_manifest("coco-epochs"), False)):
        (checkpoints / "captioner-L3.json").write_text(manifest)
        assert _run(tmp_path, "save", "captions").returncode == 0
        assert kept.exists() == carried, manifest


def test_an_ablation_with_its_own_export_stops_travelling(tmp_path):
    """The finished coco-epochs 3-layer run exported as captioner-L3-coco-epochs.pt (manifest:
    coco-epochs) stops travelling once that result is kept in the checkout: the export
    committed, or, git-ignored (the 3- and 6-layer weights are not shipped), its board row
    published with its submission. Until then a fresh machine would have neither the export
    nor the run, so the run travels, though captioner-L3.pt beside it is another schedule's."""
    checkpoints = tmp_path / "baselines" / "checkpoints"
    checkpoints.mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    run = tmp_path / "runs" / "captions" / "captioner-L3"
    run.mkdir(parents=True)
    (run / "checkpoint.pt").write_bytes(b"ablation, finished")
    (run / "run.json").write_text(_schedule_run("coco-epochs"))
    (checkpoints / "captioner-L3.pt").write_bytes(b"the scaled-warm-up model")
    (checkpoints / "captioner-L3.json").write_text(_schedule_manifest("scaled-warmup"))
    (checkpoints / "captioner-L3-coco-epochs.json").write_text(_schedule_manifest("coco-epochs"))
    _commit(tmp_path, checkpoints / "captioner-L3.pt", checkpoints / "captioner-L3.json",
            checkpoints / "captioner-L3-coco-epochs.json")
    kept = checkpoints / "in-training" / "captions" / "captioner-L3" / "checkpoint.pt"
    assert _run(tmp_path, "save", "captions").returncode == 0 and kept.exists()  # its weights are not here
    (checkpoints / "captioner-L3-coco-epochs.pt").write_bytes(b"the ablation's export, git-ignored")
    assert _run(tmp_path, "save", "captions").returncode == 0 and kept.exists()  # no row yet
    board = tmp_path / "benchmark"
    (board / "results").mkdir(parents=True)
    (board / "submissions").mkdir()
    (board / "results" / "ex2+transformer-L3-test-216.json").write_text(json.dumps({"name": "ex2+transformer-L3"}))
    (board / "submissions" / "ex2+transformer-L3-test-216.ex2sub").write_bytes(b"the scaled row's captions")
    assert _run(tmp_path, "save", "captions").returncode == 0 and kept.exists()  # another row's
    (board / "results" / "ex2+transformer-L3-coco-epochs-test-216.json").write_text(
        json.dumps({"name": "ex2+transformer-L3-coco-epochs"}))
    assert _run(tmp_path, "save", "captions").returncode == 0 and kept.exists()  # a row without its submission
    (board / "submissions" / "ex2+transformer-L3-coco-epochs-test-216.ex2sub").write_bytes(b"its captions")
    assert _run(tmp_path, "save", "captions").returncode == 0 and not kept.exists()
    kept.parent.mkdir(parents=True)
    kept.write_bytes(b"carried earlier")
    (kept.parent / "run.json").write_text(_schedule_run("coco-epochs"))
    shutil.rmtree(tmp_path / "runs")
    assert _run(tmp_path, "restore").returncode == 0
    assert not (tmp_path / "runs" / "captions" / "captioner-L3").exists()  # not trained again
    (board / "submissions" / "ex2+transformer-L3-coco-epochs-test-216.ex2sub").unlink()
    _commit(tmp_path, checkpoints / "captioner-L3-coco-epochs.pt")  # shipped instead
    run.mkdir(parents=True)
    (run / "run.json").write_text(_schedule_run("coco-epochs"))
    assert _run(tmp_path, "save", "captions").returncode == 0
    assert not (checkpoints / "in-training" / "captions" / "captioner-L3").exists()


def test_save_takes_the_named_runs_only(tmp_path):
    checkpoints = tmp_path / "baselines" / "checkpoints"
    checkpoints.mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    for run in ("v3-curiosity-depth", "captions"):
        (tmp_path / "runs" / run).mkdir(parents=True)
        (tmp_path / "runs" / run / "run.json").write_text(run)
    assert _run(tmp_path, "save", "v3-curiosity-depth").returncode == 0
    assert (checkpoints / "in-training" / "v3-curiosity-depth" / "run.json").read_text() == "v3-curiosity-depth"
    assert not (checkpoints / "in-training" / "captions").exists()
    res = _run(tmp_path, "save", "../elsewhere")
    assert res.returncode == 2 and "is not one of" in res.stderr


def test_a_state_too_large_for_one_submission_stays_here_and_says_why(tmp_path):
    checkpoints = tmp_path / "baselines" / "checkpoints"
    checkpoints.mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    run = tmp_path / "runs" / "captions" / "captioner-L3"
    run.mkdir(parents=True)
    (run / "attention-maps.npz").write_bytes(b"x" * 5000)
    (run / "run.json").write_text("{}")
    res = _run(tmp_path, "save", "captions", env=os.environ | {"MAX_BYTES": "4000"})
    assert res.returncode == 0 and "left out runs/captions/captioner-L3/attention-maps.npz" in res.stderr
    assert "finish its training on this machine" in res.stderr
    kept = checkpoints / "in-training" / "captions" / "captioner-L3"
    assert (kept / "run.json").exists() and not (kept / "attention-maps.npz").exists()


def test_a_captioner_state_mid_phase_travels_packed(tmp_path):
    """A captioner's checkpoint with Adam's moments (540 MB for 6 layers) goes as float16
    weights alone, which the training resumes from; what cannot be read is left out, saying so."""
    import torch

    checkpoints = tmp_path / "baselines" / "checkpoints"
    checkpoints.mkdir(parents=True)
    shutil.copy(SCRIPT, checkpoints / "in_training.sh")
    run = tmp_path / "runs" / "captions" / "captioner-L6"
    run.mkdir(parents=True)
    layer = torch.nn.Linear(64, 64)
    opt = torch.optim.Adam(layer.parameters())
    layer(torch.randn(2, 64)).sum().backward()
    opt.step()
    torch.save({"model": layer.state_dict(), "optimizer": opt.state_dict(), "epoch": 1, "pos": 7, "step": 1227},
               run / "checkpoint.pt")
    (run / "run.json").write_text("{}")
    (tmp_path / "runs" / "captions" / "captioner-L3").mkdir()
    (tmp_path / "runs" / "captions" / "captioner-L3" / "checkpoint.pt").write_bytes(b"x" * 5000)
    res = _run(tmp_path, "save", "captions", env=os.environ | {"PACK_BYTES": "4000"})
    assert res.returncode == 0, res.stderr
    kept = checkpoints / "in-training" / "captions"
    state = torch.load(kept / "captioner-L6" / "checkpoint.pt", weights_only=True)
    assert state["packed"] and state["optimizer"] is None
    assert (state["epoch"], state["pos"], state["step"]) == (1, 7, 1227)
    assert state["model"]["weight"].dtype == torch.float16
    assert torch.equal(state["model"]["weight"], layer.weight.detach().half())
    assert (kept / "captioner-L6" / "checkpoint.pt").stat().st_size < (run / "checkpoint.pt").stat().st_size
    assert "left out runs/captions/captioner-L3/checkpoint.pt: it could not be packed" in res.stderr
    assert not (kept / "captioner-L3" / "checkpoint.pt").exists()
