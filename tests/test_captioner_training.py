"""The captioner's training command end to end on a tiny dataset: phases, resume, export, plugin."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from baselines.captioners.cli import main as captions


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from baselines.captioners.dataset import build, write

    root = tmp_path_factory.mktemp("cap")
    data = root / "d.json.gz"
    write(build(("train", "val"), houses=1, progress=False, agents=("baselines.random",)), data)
    common = ["--dataset", str(data), "--root", str(root), "--limit-views", "30", "--threads", "1"]
    assert captions(["backbone", *common, "--backbone-epochs", "1"]) == 0
    assert captions(["regions", *common]) == 0
    small = ["--layers", "1", "--xe-epochs", "1", "--scst-epochs", "1"]
    assert captions(["train", *common, *small]) == 0
    out = root / "export" / "captioner-L1.pt"
    assert captions(["export", *common, *small, "-o", str(out)]) == 0
    return root, common, small, out


def test_phases_log_validation_scores_and_resume(trained, capsys):
    root, common, small, _ = trained
    rows = (root / "captioner-L1" / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("epoch,phase,step") and len(rows) == 3  # one XE epoch, one SCST epoch
    assert "val_cider_d" in rows[0]
    meta = json.loads((root / "captioner-L1" / "run.json").read_text())
    assert meta["warmup_steps"] >= 1 and len(meta["val"]) == 2
    # rerunning the finished command resumes and does nothing; other arguments are refused
    assert captions(["train", *common, *small]) == 0
    with pytest.raises(SystemExit):
        captions(["train", *common, "--layers", "1", "--xe-epochs", "2", "--scst-epochs", "1"])
    err = capsys.readouterr().err
    assert "xe_epochs (was 1, now 2)" in err and f"mv {root / 'captioner-L1'} " in err  # and how to start another
    assert captions(["train", *common, *small, "--device", "cpu"]) == 0  # the device may change on resume
    # a run made before --lr-schedule existed ran the scaled warm-up, and resumes only with it
    run_json = root / "captioner-L1" / "run.json"
    saved = run_json.read_text()
    legacy = json.loads(saved)
    assert legacy["args"].pop("lr_schedule") == "coco-epochs"
    run_json.write_text(json.dumps(legacy))
    try:
        with pytest.raises(SystemExit):
            captions(["train", *common, *small])
        assert "lr_schedule (was 'scaled-warmup', now 'coco-epochs')" in capsys.readouterr().err
        assert captions(["train", *common, *small, "--lr-schedule", "scaled-warmup"]) == 0
    finally:
        run_json.write_text(saved)
    with pytest.raises(SystemExit):
        captions(["train", *common, *small, "--lr-schedule", "constant"])
    assert "--lr-schedule 'constant': expected coco-epochs or scaled-warmup" in capsys.readouterr().err
    # a finished backbone is its final weights: without its training checkpoint it is not trained again
    weights = (root / "backbone" / "backbone.pt").read_bytes()
    (root / "backbone" / "checkpoint.pt").unlink()
    assert captions(["backbone", *common, "--backbone-epochs", "1"]) == 0
    assert (root / "backbone" / "backbone.pt").read_bytes() == weights
    assert not (root / "backbone" / "checkpoint.pt").exists()
    with pytest.raises(SystemExit):
        captions(["train", *common, *small, "--device", "tpu"])
    assert "--device 'tpu': expected auto, cpu, cuda or cuda:N" in capsys.readouterr().err


def _fresh_root(trained, tmp_path):
    """A root holding only the trained fixture's regions, and the common arguments pointing at it."""
    root, common, small, _ = trained
    fresh = tmp_path / "cap"
    fresh.mkdir()
    shutil.copy(root / "regions.pt", fresh / "regions.pt")
    return fresh, [a if a != str(root) else str(fresh) for a in common], small


def test_between_the_phases_the_state_is_the_weights_alone_and_resumes(trained, tmp_path, monkeypatch):
    """The checkpoint after cross-entropy (what travels between machines) holds no optimiser
    state; training goes on from it into SCST and ends as an uninterrupted run does."""
    import torch

    from baselines.captioners import training

    fresh, args, small = _fresh_root(trained, tmp_path)
    real, calls = training.evaluate, []

    def stop_after_cross_entropy(*a, **k):  # the session ends during the SCST epoch's validation
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(training, "evaluate", stop_after_cross_entropy)
    assert captions(["train", *args, *small]) == 130  # Ctrl-C: one line, the checkpoint kept
    state = torch.load(fresh / "captioner-L1" / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 1 and state["pos"] == 0 and state["optimizer"] is None
    monkeypatch.setattr(training, "evaluate", real)
    assert captions(["train", *args, *small]) == 0
    state = torch.load(fresh / "captioner-L1" / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and state["optimizer"] is not None
    assert len(json.loads((fresh / "captioner-L1" / "run.json").read_text())["val"]) == 2


def _stopped_in_the_second_batch(monkeypatch, args, small) -> int:
    """Train with a SIGTERM arriving in the second cross-entropy batch; the exit code."""
    import os
    import signal

    from baselines.captioners import training

    real, calls = training.xe_loss, []

    def terminated_in_the_second_batch(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(*a, **k)

    monkeypatch.setattr(training, "xe_loss", terminated_in_the_second_batch)
    try:
        with pytest.raises(SystemExit) as stopped:
            captions(["train", *args, *small])
    finally:
        monkeypatch.setattr(training, "xe_loss", real)
    return stopped.value.code


def test_sigterm_saves_the_batch_in_progress_and_the_same_command_resumes(trained, tmp_path, monkeypatch, capsys):
    """A session's end (SIGTERM) or Ctrl-C mid-epoch loses nothing: the loop finishes its batch,
    writes the checkpoint there, exits with the signal's shell code and names how to resume."""
    import signal

    import torch

    fresh, args, small = _fresh_root(trained, tmp_path)
    before = signal.getsignal(signal.SIGTERM)
    assert _stopped_in_the_second_batch(monkeypatch, args, small) == 128 + signal.SIGTERM
    assert "rerun the same command to resume" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) == before  # the handler lives only as long as the loop
    state = torch.load(fresh / "captioner-L1" / "checkpoint.pt", weights_only=True)
    assert (state["epoch"], state["pos"], state["step"]) == (0, 2, 2) and state["optimizer"] is not None
    assert captions(["train", *args, *small]) == 0
    state = torch.load(fresh / "captioner-L1" / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and state["step"] == 3  # the XE epoch's 3 batches, none twice


def test_a_packed_checkpoint_resumes_with_adams_moments_re_estimated(trained, tmp_path, monkeypatch, capsys):
    """``ex2-captions pack`` (what carries a run mid-phase to another machine): the same command
    resumes from it, re-estimates Adam's moments without moving the weights, trains no batch
    twice, and the carry is written into run.json and the export's manifest."""
    import torch

    from baselines.captioners import training

    fresh, args, small = _fresh_root(trained, tmp_path)
    _stopped_in_the_second_batch(monkeypatch, args, small)
    checkpoint = fresh / "captioner-L1" / "checkpoint.pt"
    before = checkpoint.stat().st_size
    carried = tmp_path / "carried.pt"  # packed elsewhere, then put back as the next machine gets it
    assert captions(["pack", str(checkpoint), "-o", str(carried)]) == 0
    assert "the same training command resumes from it" in capsys.readouterr().out
    carried.replace(checkpoint)
    assert checkpoint.stat().st_size < before / 4
    packed = torch.load(checkpoint, weights_only=True)
    moved = []
    real_reestimate = training.reestimate_moments

    def watched(opt, losses):
        weights = [p.detach().clone() for g in opt.param_groups for p in g["params"]]
        real_reestimate(opt, losses)
        moved.append(any(not torch.equal(w, p) for w, p in zip(weights, (p for g in opt.param_groups
                                                                        for p in g["params"]))))
        assert all("exp_avg_sq" in opt.state[p] for g in opt.param_groups for p in g["params"] if p.grad is not None)

    monkeypatch.setattr(training, "reestimate_moments", watched)
    assert captions(["train", *args, *small]) == 0
    assert moved == [False]  # once, before the first step after the carry, and the weights stayed
    state = torch.load(checkpoint, weights_only=True)
    assert state["epoch"] == 2 and state["step"] == 3 and "packed" not in state  # the XE epoch's 3 batches
    carried = json.loads((fresh / "captioner-L1" / "run.json").read_text())["carried"]
    assert carried == [{"epoch": packed["epoch"], "pos": 2, "step": 2, "weights": "float16",
                        "moments_reestimated_on_batches": 3}]  # at most an epoch's batches
    shutil.copytree(trained[0] / "backbone", fresh / "backbone")  # what the export bundles
    out = tmp_path / "captioner-L1.pt"
    assert captions(["export", *args, *small, "-o", str(out)]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["training"]["carried"] == carried
    # what is not a captioner's training checkpoint is refused, naming it
    backbone = trained[0] / "backbone" / "backbone.pt"
    with pytest.raises(SystemExit) as refused:
        captions(["pack", str(backbone), "-o", str(tmp_path / "x.pt")])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert str(backbone) in err and "not a captioner training checkpoint" in err and not (tmp_path / "x.pt").exists()


def test_re_estimating_the_moments_leaves_the_weights_and_learning_rate_alone():
    import torch

    from baselines.captioners.training import reestimate_moments

    torch.manual_seed(0)
    layer = torch.nn.Linear(8, 4)
    opt = torch.optim.Adam(layer.parameters(), lr=3e-4)
    weights = {k: v.clone() for k, v in layer.state_dict().items()}
    batches = [torch.randn(5, 8) for _ in range(4)]
    reestimate_moments(opt, [lambda x=x: layer(x).pow(2).mean() for x in batches])
    assert all(torch.equal(v, layer.state_dict()[k]) for k, v in weights.items())
    assert opt.param_groups[0]["lr"] == 3e-4
    state = opt.state[layer.weight]
    assert int(state["step"]) == 4 and float(state["exp_avg_sq"].sum()) > 0
    opt.zero_grad()
    layer(batches[0]).pow(2).mean().backward()
    opt.step()  # a first step from empty moments moves every weight by the learning rate; this one, less
    assert float((layer.weight.detach() - weights["weight"]).abs().mean()) < 3e-4


def test_the_export_loads_as_a_captioner_and_refuses_tampering(trained, tmp_path):
    from baselines.captioners.transformer import make_captioner
    from ex2_gym.captioning import CaptionerError, View

    _, _, _, out = trained
    cap = make_captioner(layers=1, checkpoint=str(out), beam=3)
    rgb = np.random.default_rng(0).integers(0, 256, (2, *cap.resolution[::-1], 3), dtype=np.uint8)
    texts = cap.describe([View(r) for r in rgb])
    assert len(texts) == 2 and all(isinstance(t, str) for t in texts)
    manifest = json.loads(out.with_suffix(".json").read_text())
    assert manifest["layers"] == 1 and manifest["training"]["commands"][-1].startswith("ex2-captions export")
    # the train command names the arguments that differ from the defaults; the steps of each phase
    train = manifest["training"]["commands"][-2]
    # --root is where the run was stored, not how it was made: the commands reproduce it in the default one
    assert train == "ex2-captions train --layers 1 --xe-epochs 1 --limit-views 30", train
    assert manifest["training"]["commands"][-1] == f"ex2-captions export --layers 1 -o {out}"
    assert manifest["training"]["lr_schedule"] == "coco-epochs"
    assert manifest["training"]["peak_lr"] == pytest.approx(512 ** -0.5 * 10_000 ** -0.5)
    steps = json.loads((out.parents[1] / "captioner-L1" / "run.json").read_text())["steps_per_epoch"]
    assert manifest["training"]["xe_steps"] == steps and manifest["training"]["scst_steps"] == steps
    assert cap.provenance == {"weights_sha256": manifest["sha256"], "layers": 1, "epochs": 2, "xe_steps": steps,
                              "scst_steps": steps, "wall_s": manifest["training"]["wall_s"],
                              "backbone_wall_s": manifest["training"]["backbone_wall_s"],
                              "val_cider_d": manifest["training"]["val"][-1]["cider_d"],
                              "commands": manifest["training"]["commands"]}
    bad = tmp_path / "c.pt"
    bad.write_bytes(out.read_bytes() + b"\0")
    bad.with_suffix(".json").write_text(out.with_suffix(".json").read_text())
    with pytest.raises(CaptionerError, match="SHA-256 does not match"):
        make_captioner(checkpoint=str(bad))
    wrong = json.loads(out.with_suffix(".json").read_text())
    wrong["vocabulary"] = wrong["vocabulary"][:-1]
    (tmp_path / "w.pt").write_bytes(out.read_bytes())
    (tmp_path / "w.json").write_text(json.dumps(wrong))
    with pytest.raises(CaptionerError, match="vocabulary"):
        make_captioner(checkpoint=str(tmp_path / "w.pt"))


def test_exporting_a_run_again_elsewhere_gives_the_same_file(trained, tmp_path):
    """A manifest's SHA-256 identifies the weights, whatever the export was named."""
    _, common, small, out = trained
    again = tmp_path / "elsewhere" / "captioner-L1-copy.pt"
    assert captions(["export", *common, *small, "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()
    assert json.loads(again.with_suffix(".json").read_text())["sha256"] == json.loads(
        out.with_suffix(".json").read_text())["sha256"]


def test_without_options_the_2_layer_captioner_loads_whatever_else_is_there(trained, tmp_path, monkeypatch):
    import baselines.policy
    from baselines.captioners.transformer import DEFAULT_LAYERS, make_captioner
    from ex2_gym.captioning import CaptionerError

    _, _, _, out = trained  # a 1-layer export
    assert DEFAULT_LAYERS == 2
    monkeypatch.setattr(baselines.policy, "CHECKPOINTS", tmp_path)
    with pytest.raises(CaptionerError, match=r"captioner-L2\.pt: the default 2-layer captioner is not there; train"):
        make_captioner()
    for suffix in (".pt", ".json"):
        shutil.copy(out.with_suffix(suffix), tmp_path / f"captioner-L1{suffix}")
    with pytest.raises(CaptionerError, match=r"layers=N for one of those present \(1\)"):
        make_captioner()
    assert make_captioner(layers=1).manifest["layers"] == 1
    with pytest.raises(CaptionerError, match=r"captioner-L3\.pt: the captioner's weights not found; train and export "
                                             r"one with ex2-captions train --layers 3 && ex2-captions export "
                                             r"--layers 3 .* one of those shipped \(1\)"):
        make_captioner(layers=3)  # not exported here
    # a manifest without its weights names what makes them: the script for a layer count's own file,
    # else (an ablation, another name) the manifest's commands
    shutil.copy(out.with_suffix(".json"), tmp_path / "captioner-L1-other.json")
    with pytest.raises(CaptionerError, match=r"only its manifest captioner-L1-other\.json .* make them with the "
                                             r"commands in its manifest: ex2-captions build && .* && ex2-captions "
                                             r"train --layers 1 --xe-epochs 1"):
        make_captioner(checkpoint=str(tmp_path / "captioner-L1-other.pt"))
    (tmp_path / "captioner-L1.pt").unlink()
    with pytest.raises(CaptionerError, match=r"only its manifest captioner-L1\.json .* make them with LAYERS=1 "
                                             r"baselines/checkpoints/train_captioners\.sh"):
        make_captioner(layers=1)
    for suffix in (".pt", ".json"):  # a deeper model beside it does not become the default
        shutil.copy(out.with_suffix(suffix), tmp_path / f"captioner-L6{suffix}")
    with pytest.raises(CaptionerError, match="the default 2-layer captioner is not there"):
        make_captioner()


def test_evaluate_scores_a_captioner_on_held_out_views(trained, tmp_path, capsys):
    from baselines.captioners.quality import normalise

    root, common, _, out = trained
    data = common[common.index("--dataset") + 1]
    res = tmp_path / "q.json"
    assert captions(["evaluate", "--captioner", "baselines.captioners.transformer", "--captioner-option",
                     f"checkpoint={out}", "--captioner-option", "layers=1", "--dataset", data, "--split", "val",
                     "--limit-views", "8", "-o", str(res)]) == 0
    doc = json.loads(res.read_text())
    assert doc["views"] == 8 and len(doc["captions"]) == 8 and 0 <= doc["bleu4"] <= 1 and doc["cider_d"] >= 0
    assert set(doc["speech"]) >= {"cov>1%", "p>1%", "f1>1%"}
    assert "| baselines.captioners.transformer" in capsys.readouterr().out
    # the oracle reads the true view: it covers what is there far better than a constant caption
    scores = {}
    for cap in ("oracle", "constant"):
        assert captions(["evaluate", "--captioner", f"baselines.captioners.{cap}", "--dataset", data, "--split",
                         "val", "--limit-views", "8", "-o", str(tmp_path / f"{cap}.json")]) == 0
        scores[cap] = json.loads((tmp_path / f"{cap}.json").read_text())
    assert scores["oracle"]["privileged"] and not scores["constant"]["privileged"]
    assert scores["oracle"]["speech"]["cov>5%"]["mean"] > scores["constant"]["speech"]["cov>5%"]["mean"]
    assert normalise("A sofa, and the TV's left.") == "a sofa and the tv's left"
    with pytest.raises(SystemExit):
        captions(["evaluate", "--captioner", "baselines.captioners.oracle", "--dataset", data, "--split", "test"])
    assert "--split 'test'" in capsys.readouterr().err


def test_each_shipped_manifest_names_the_command_that_reproduces_it():
    """A reader reruns a manifest's train command to get its model: the schedule and steps it ran."""
    from baselines.captioners.training import CaptionArgs
    from baselines.captioners.transformer_model import LR_SCHEDULES
    from baselines.policy import CHECKPOINTS

    manifests = sorted(CHECKPOINTS.glob("captioner-L*.json"))
    assert manifests
    for path in manifests:
        training = json.loads(path.read_text())["training"]
        train = next(c for c in training["commands"] if c.startswith("ex2-captions train"))
        assert training["lr_schedule"] in LR_SCHEDULES, path
        named = f"--lr-schedule {training['lr_schedule']}" in train
        assert named == (training["lr_schedule"] != CaptionArgs().lr_schedule), (path, train)
        steps = training["xe_steps"] + training["scst_steps"]  # every epoch, XE or SCST, is one pass over the views
        assert training["scst_steps"] > 0 and steps % training["epochs"] == 0, path
