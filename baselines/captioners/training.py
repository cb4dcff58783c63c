"""Training the captioner in three resumable phases (``ex2-captions backbone|regions|train``).

1. ``backbone``: the half-width ResNet-18 (:class:`~baselines.captioners.transformer_model.Backbone`)
   from scratch on the train views of the house-captions dataset: per-pixel mpcat40
   cross-entropy (void ignored) plus room-type cross-entropy, Adam, horizontal flips. Writes
   ``backbone.pt`` (weights only) and its manifest. Trained once, shared by every captioner.
2. ``regions``: the frozen backbone's regions of every view of every split (float16).
3. ``train --layers N``: the Transformer with N layers: cross-entropy epochs with the Vaswani
   schedule (its 10,000 warm-up steps on COCO are about 0.9 of an epoch there; the same
   fraction of an epoch here, written to ``run.json``), batches of 10 views x 5 references
   with the encoder run once per view; then self-critical epochs (CIDEr-D reward with
   document frequencies frozen from the train references, beam 5, baseline = the mean
   reward of the beams, Adam at a fixed 5e-6, 10 views per batch). Validation CIDEr-D (beam
   5) after every epoch. ``export`` writes the shipped, weights-only captioner.

Every phase folder holds ``run.json`` (the arguments: a rerun with other arguments is
refused, naming them), ``progress.csv``, a ``checkpoint.pt`` written every
``checkpoint_every_s`` seconds, at the end of each epoch and when the run is stopped with
SIGINT (Ctrl-C) or SIGTERM (after the batch in progress; a second signal stops at once),
weights and plain values read back with ``weights_only=True``; rerunning the same command
resumes. The checkpoint at the
end of the cross-entropy epochs holds the weights without Adam's moments (SCST starts a new
Adam), a third of the size of the others. Any checkpoint is carried to another machine as
:func:`pack_checkpoint` writes it (``ex2-captions pack``: float16 weights, no moments, a sixth
of the size mid-phase); a run resumed from a packed checkpoint in the middle of a phase
re-estimates Adam's moments on the next batches with the weights held still
(:func:`reestimate_moments`) and records the carry in ``run.json`` and the export's manifest.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from baselines.captioners.dataset import RESOLUTION, ViewRenderer, load
from baselines.captioners.house_captions import ROOM_WORDS
from baselines.captioners.transformer_model import (
    PAD,
    PAPER_WARMUP,
    Backbone,
    CaptionerConfig,
    CaptionTransformer,
    Vocabulary,
    beam_search,
    regions,
    scst_loss,
    xe_loss,
    xe_lr,
)
from baselines.stopping import TrainingStopped, stop_requests
from ex2_gym.metrics.ngrams import CiderD, bleu

ROOMS: tuple[str, ...] = tuple(ROOM_WORDS)
COCO_WARMUP_EPOCHS = PAPER_WARMUP / (113_287 * 5 / 50)  # Vaswani's warm-up on COCO Karpathy train, batch 50


class TrainingError(ValueError):
    """A run that cannot start or resume: names the folder, the argument and the fix."""


@dataclass
class CaptionArgs:
    dataset: str = "runs/captions/house-captions-v1.json.gz"
    """the house-captions dataset (ex2-captions build)"""
    root: str = "runs/captions"
    """where the backbone, the regions and the captioner runs live"""
    layers: int = 2
    """Transformer layers (encoder and decoder each): 1, 2, 3 or 6"""
    seed: int = 0
    backbone_epochs: int = 8
    xe_epochs: int = 4
    scst_epochs: int = 1
    views_per_batch: int = 10
    """views per batch; each brings its 5 references (XE) or its 5 beams (SCST)"""
    lr_schedule: str = "coco-epochs"
    """cross-entropy learning rate: ``coco-epochs`` (the paper's schedule per epoch) or
    ``scaled-warmup`` (Eq. 3 with the scaled warm-up: 3x higher; the shipped 1- to 3-layer
    models). See ``baselines.captioners.transformer_model.LR_SCHEDULES``"""
    checkpoint_every_s: int = 900
    threads: int = 1
    limit_views: int = 0
    """use only the first N views of each split (0: all; for smoke tests)"""
    device: str = "auto"
    """where the networks train: ``auto`` (a CUDA GPU when torch sees one), ``cpu``, ``cuda`` or
    ``cuda:N``; views render on the CPU. A phase may resume on another device"""


# --------------------------------------------------------------------- run folders


#: What a run folder made before an argument existed ran with (its ``run.json`` lacks the key).
LEGACY_ARGS: dict[str, Any] = {"lr_schedule": "scaled-warmup"}


def _prepare(folder: Path, args: dict[str, Any]) -> dict[str, Any]:
    """``folder/run.json`` with ``args``; refuses a folder made with other arguments."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "run.json"
    if path.exists():
        old = json.loads(path.read_text())
        before = LEGACY_ARGS | old.get("args", {})
        differing = {k: (before.get(k), v) for k, v in args.items() if before.get(k) != v}
        if differing:
            shown = ", ".join(f"{k} (was {a!r}, now {b!r})" for k, (a, b) in differing.items())
            raise TrainingError(f"{folder} was started with other arguments: {shown}; rerun with the same ones to "
                                f"resume it. To start another run in its place, move it aside first (mv {folder} "
                                f"{folder}.old), having exported it if it is a finished captioner (ex2-captions "
                                "export reads the run from this folder)")
        return old
    meta = {"args": args, "wall_s": 0.0}
    path.write_text(json.dumps(meta, indent=1) + "\n")
    return meta


def _save(folder: Path, state: dict[str, Any], meta: dict[str, Any]) -> None:
    tmp = folder / f"checkpoint.pt.tmp{os.getpid()}"
    torch.save(state, tmp)
    os.replace(tmp, folder / "checkpoint.pt")
    (folder / "run.json").write_text(json.dumps(meta, indent=1) + "\n")


MOMENT_BATCHES = 50
"""Batches (at most an epoch's) whose gradients re-estimate Adam's moments after a packed checkpoint."""


def pack_checkpoint(src: Path, out: Path) -> Path:
    """Write ``out``: the captioner training checkpoint ``src`` small enough to carry to another
    machine: its weights in float16 and without Adam's moments (in the middle of a phase a sixth
    of the size: 90 MB instead of 540 MB for 6 layers), marked ``packed``. Resuming from it,
    :func:`train_captioner` loads the weights back into float32, re-estimates the moments with
    :func:`reestimate_moments` before its next step, and writes the carry into ``run.json``
    (``carried``: where, and on how many batches) and so into the export's manifest."""
    from ex2_gym.schema import load_weights

    state = load_weights(src, TrainingError, "; pass the checkpoint.pt of a captioner run "
                                             "(runs/captions/captioner-L<N>/)")
    keys = {"model", "optimizer", "epoch", "pos", "step"}
    if not isinstance(state, dict) or not keys <= state.keys():
        raise TrainingError(f"{src}: not a captioner training checkpoint (it needs {', '.join(sorted(keys))}); "
                            "pass the checkpoint.pt of a captioner run (runs/captions/captioner-L<N>/)")
    packed = state | {"model": {k: v.half() if v.is_floating_point() else v for k, v in state["model"].items()},
                      "optimizer": None, "packed": True}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    torch.save(packed, tmp)
    os.replace(tmp, out)
    return out


def reestimate_moments(opt: torch.optim.Optimizer, losses: list[Callable[[], torch.Tensor]]) -> None:
    """Rebuild Adam's first and second moments (Kingma & Ba, Alg. 1: m and v) lost with a packed
    checkpoint: one optimiser step per loss at a learning rate of 0, so that the moments and their
    bias correction follow those gradients while the weights stay where they are; then the
    learning rates are put back. Without it the first steps after a carry would move every
    weight by the full learning rate (m / sqrt(v) = +-1 after one gradient)."""
    rates = [g["lr"] for g in opt.param_groups]
    for g in opt.param_groups:
        g["lr"] = 0.0
    try:
        for loss_of in losses:
            loss = loss_of()
            opt.zero_grad()
            loss.backward()
            opt.step()
    finally:
        for g, lr in zip(opt.param_groups, rates):
            g["lr"] = lr


def _resume(folder: Path) -> dict[str, Any] | None:
    """The run's ``checkpoint.pt`` (``None`` before its first), refused with the fix when it is
    not a captioner training checkpoint."""
    from ex2_gym.schema import load_weights

    path = folder / "checkpoint.pt"
    if not path.exists():
        return None
    fix = ("; move it away to train this phase from its start, or put back the checkpoint of this run "
           "(baselines/checkpoints/in_training.sh restore)")
    state = load_weights(path, TrainingError, fix)
    keys = {"model", "optimizer", "epoch", "pos", "step"}
    if not isinstance(state, dict) or not keys <= state.keys():
        raise TrainingError(f"{path}: not a captioner training checkpoint (it needs {', '.join(sorted(keys))}){fix}")
    return state


def _device(a: CaptionArgs) -> str:
    from ex2_gym.device import resolve_device

    try:
        return resolve_device(a.device)
    except ValueError as exc:
        raise TrainingError(str(exc)) from None


def _cpu(state: dict[str, Any]) -> dict[str, Any]:
    """A state dict with its tensors on the CPU (files that load on any machine)."""
    return {k: v.cpu() if isinstance(v, torch.Tensor) else v for k, v in state.items()}


def _log(folder: Path, row: dict[str, Any]) -> None:
    path = folder / "progress.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --------------------------------------------------------------------- views


def render_split(doc: dict[str, Any], split: str, limit: int = 0) -> dict[str, np.ndarray]:
    """RGB, category map and room index of each view of a split (rendered again from poses)."""
    from tqdm import tqdm

    from ex2_gym.scenes import load_scene

    views = doc["splits"][split][: limit or None]
    rgb = np.zeros((len(views), RESOLUTION[1], RESOLUTION[0], 3), np.uint8)
    cat = np.zeros((len(views), RESOLUTION[1], RESOLUTION[0]), np.int64)
    room = np.full(len(views), -1, np.int64)
    render = ViewRenderer()
    for i, v in enumerate(tqdm(views, desc=f"render {split}", unit="view", leave=False)):
        frame = render(load_scene(v["house"]), v["pose"])
        rgb[i], cat[i] = frame.rgb, frame.category
        room[i] = ROOMS.index(v["room"]) if v["room"] in ROOMS else -1
    return {"rgb": rgb, "category": cat, "room": room}


# --------------------------------------------------------------------- phase 1: backbone


def train_backbone(a: CaptionArgs) -> Path:
    from tqdm import tqdm

    from ex2_gym.taxonomy import MPCAT40

    torch.set_num_threads(a.threads)
    dev = _device(a)
    folder = Path(a.root) / "backbone"
    doc = load(Path(a.dataset))
    meta = _prepare(folder, {"dataset": doc["checksum"], "epochs": a.backbone_epochs, "seed": a.seed,
                             "limit_views": a.limit_views})
    done = folder / "backbone.pt"
    if done.exists() and meta.get("sha256") == sha256(done):  # trained: its final weights are all it needs
        return folder
    torch.manual_seed(a.seed)
    model = Backbone(len(MPCAT40), len(ROOMS)).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    state = _resume(folder)
    epoch, pos = 0, 0
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        epoch, pos = int(state["epoch"]), int(state["pos"])
    if epoch >= a.backbone_epochs:
        return folder
    train = render_split(doc, "train", a.limit_views)
    val = render_split(doc, "val", a.limit_views)
    n, bs = len(train["rgb"]), 32
    t0, last = time.perf_counter(), time.perf_counter()
    with stop_requests() as stop:
        while epoch < a.backbone_epochs:
            order = np.random.default_rng(a.seed + epoch).permutation(n)
            model.train()
            bar = tqdm(total=n, initial=pos, desc=f"backbone epoch {epoch + 1}/{a.backbone_epochs}", unit="view")
            while pos < n:
                idx = order[pos:pos + bs]
                rgb = torch.as_tensor(train["rgb"][idx]).to(dev)
                cat = torch.as_tensor(train["category"][idx]).to(dev)
                if np.random.default_rng(a.seed * 7919 + epoch * 100_003 + pos).random() < 0.5:
                    rgb, cat = rgb.flip(2), cat.flip(2)
                seg, room_logits = model(rgb)
                loss = F.cross_entropy(seg, cat, ignore_index=0) + F.cross_entropy(
                    room_logits, torch.as_tensor(train["room"][idx]).to(dev), ignore_index=-1)
                opt.zero_grad()
                loss.backward()
                opt.step()
                pos += len(idx)
                bar.update(len(idx))
                bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
                if stop or time.perf_counter() - last > a.checkpoint_every_s:
                    meta["wall_s"] += time.perf_counter() - last
                    last = time.perf_counter()
                    _save(folder, {"model": _cpu(model.state_dict()), "optimizer": opt.state_dict(), "epoch": epoch,
                                   "pos": pos}, meta)
                    if stop:
                        bar.close()
                        raise TrainingStopped(folder / "checkpoint.pt", stop[0])
            bar.close()
            epoch, pos = epoch + 1, 0
            acc, room_acc = _backbone_accuracy(model, val)
            meta["wall_s"] += time.perf_counter() - last
            last = time.perf_counter()
            _log(folder, {"epoch": epoch, "wall_s": round(meta["wall_s"], 1), "loss": round(float(loss.detach()), 4),
                          "val_pixel_accuracy": round(acc, 4), "val_room_accuracy": round(room_acc, 4)})
            _save(folder, {"model": _cpu(model.state_dict()), "optimizer": opt.state_dict(), "epoch": epoch, "pos": 0},
                  meta)
    torch.save(_cpu(model.state_dict()), folder / "backbone.pt")
    meta |= {"epochs": epoch, "views": n, "elapsed_this_call_s": round(time.perf_counter() - t0, 1),
             "sha256": sha256(folder / "backbone.pt")}
    (folder / "run.json").write_text(json.dumps(meta, indent=1) + "\n")
    return folder


@torch.no_grad()
def _backbone_accuracy(model: Backbone, views: dict[str, np.ndarray]) -> tuple[float, float]:
    model.eval()
    dev = next(model.parameters()).device
    right = total = room_right = room_total = 0
    for s in range(0, len(views["rgb"]), 64):
        seg, room = model(torch.as_tensor(views["rgb"][s:s + 64]).to(dev))
        cat = torch.as_tensor(views["category"][s:s + 64]).to(dev)
        keep = cat != 0
        right += int(((seg.argmax(1) == cat) & keep).sum())
        total += int(keep.sum())
        truth = torch.as_tensor(views["room"][s:s + 64]).to(dev)
        room_right += int(((room.argmax(1) == truth) & (truth >= 0)).sum())
        room_total += int((truth >= 0).sum())
    return right / max(total, 1), room_right / max(room_total, 1)


def load_backbone(folder: Path) -> Backbone:
    from ex2_gym.taxonomy import MPCAT40

    meta = json.loads((folder / "run.json").read_text())
    path = folder / "backbone.pt"
    if not path.exists() or meta.get("sha256") != sha256(path):
        raise TrainingError(f"{path}: missing or not the backbone its run.json describes; run ex2-captions backbone")
    model = Backbone(len(MPCAT40), len(ROOMS))
    model.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return model.eval()


# --------------------------------------------------------------------- phase 2: regions


@torch.no_grad()
def compute_regions(a: CaptionArgs) -> Path:
    torch.set_num_threads(a.threads)
    root = Path(a.root)
    backbone = load_backbone(root / "backbone").to(_device(a))
    dev = next(backbone.parameters()).device
    doc = load(Path(a.dataset))
    out: dict[str, Any] = {"dataset": doc["checksum"], "backbone": sha256(root / "backbone" / "backbone.pt")}
    path = root / "regions.pt"
    if path.exists():  # already computed from this dataset and backbone: nothing to do
        done = torch.load(path, weights_only=True)
        if (done.get("dataset"), done.get("backbone")) == (out["dataset"], out["backbone"]):
            return path
    for split in doc["splits"]:
        views = render_split(doc, split, a.limit_views)
        parts = [regions(backbone, torch.as_tensor(views["rgb"][s:s + 64]).to(dev), ignore=(0,))
                 for s in range(0, len(views["rgb"]), 64)]
        out[split] = {"features": torch.cat([p[0] for p in parts]).half(),
                      "geometry": torch.cat([p[1] for p in parts]).half(),
                      "padding": torch.cat([p[2] for p in parts])}
    torch.save(out, path.with_suffix(".tmp"))
    os.replace(path.with_suffix(".tmp"), path)
    return path


# --------------------------------------------------------------------- phase 3: the captioner


def _batches(n: int, size: int, seed: int) -> list[np.ndarray]:
    order = np.random.default_rng(seed).permutation(n)
    return [order[i:i + size] for i in range(0, n, size)]


def _tokens(vocab: Vocabulary, captions: list[str], max_len: int) -> torch.Tensor:
    enc = [vocab.encode(c, max_len) for c in captions]
    width = max(len(e) for e in enc)
    return torch.tensor([e + [PAD] * (width - len(e)) for e in enc])


@torch.no_grad()
def evaluate(model: CaptionTransformer, vocab: Vocabulary, data: dict[str, torch.Tensor],
             refs: list[list[str]], beam: int = 5) -> dict[str, float]:
    """CIDEr-D (document frequencies from ``refs``, as the COCO evaluation) and BLEU-4 of
    beam-search captions."""
    model.eval()
    dev = next(model.parameters()).device
    captions = []
    for s in range(0, len(refs), 50):
        f, g, p = ((data[k][s:s + 50].float() if k != "padding" else data[k][s:s + 50]).to(dev)
                   for k in ("features", "geometry", "padding"))
        tok, _ = beam_search(model, model.encode(f, g, p), p, beam=beam)
        captions += [vocab.decode(t[0].tolist()) for t in tok]
    cider, _ = CiderD(refs).corpus(captions, refs)
    return {"cider_d": cider, "bleu4": bleu(captions, refs)[3], "captions": captions}  # type: ignore[dict-item]


def train_captioner(a: CaptionArgs) -> Path:
    from tqdm import tqdm

    torch.set_num_threads(a.threads)
    dev = _device(a)
    root = Path(a.root)
    doc = load(Path(a.dataset))
    data = torch.load(root / "regions.pt", map_location="cpu", weights_only=True)
    if data["dataset"] != doc["checksum"]:
        raise TrainingError(f"{root / 'regions.pt'} was computed on another dataset; run ex2-captions regions again")
    train_refs = [v["references"] for v in doc["splits"]["train"]][: a.limit_views or None]
    val_refs = [v["references"] for v in doc["splits"]["val"]][: a.limit_views or None]
    vocab = Vocabulary.from_captions([r for refs in train_refs for r in refs])
    cfg = CaptionerConfig(len(vocab), region_dim=int(data["train"]["features"].shape[-1]), layers=a.layers)
    steps_per_epoch = math.ceil(len(train_refs) / a.views_per_batch)
    warmup = max(1, round(COCO_WARMUP_EPOCHS * steps_per_epoch))
    moment_batches = min(MOMENT_BATCHES, steps_per_epoch)  # batches a packed resume re-estimates Adam on
    folder = root / f"captioner-L{a.layers}"
    meta = _prepare(folder, {"dataset": doc["checksum"], "regions_backbone": data["backbone"], "layers": a.layers,
                             "seed": a.seed, "xe_epochs": a.xe_epochs, "scst_epochs": a.scst_epochs,
                             "views_per_batch": a.views_per_batch, "limit_views": a.limit_views,
                             "lr_schedule": a.lr_schedule})
    meta |= {"warmup_steps": warmup, "peak_lr": xe_lr(a.lr_schedule, warmup, cfg.d_model, warmup),
             "steps_per_epoch": steps_per_epoch, "vocabulary": vocab.words,
             "config": cfg.to_json()}
    torch.manual_seed(a.seed)
    model = CaptionTransformer(cfg).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=1.0, betas=(0.9, 0.98))
    state = _resume(folder)
    epoch, pos, step = 0, 0, 0
    reestimate = False  # a packed checkpoint mid-phase: Adam's moments are re-estimated first
    if state is not None:
        model.load_state_dict(state["model"])  # a packed checkpoint's float16 weights load as float32
        if state["optimizer"] is not None:  # None at the end of cross-entropy: SCST starts a new Adam
            opt.load_state_dict(state["optimizer"])
        epoch, pos, step = int(state["epoch"]), int(state["pos"]), int(state["step"])
        if state.get("packed"):
            reestimate = (epoch, pos) != (a.xe_epochs, 0)
            meta.setdefault("carried", []).append(
                {"epoch": epoch, "pos": pos, "step": step, "weights": "float16",
                 "moments_reestimated_on_batches": moment_batches if reestimate else 0})
    scorer = CiderD(train_refs)  # SCST reward: frozen document frequencies
    tr = {k: v[: a.limit_views or None] for k, v in data["train"].items()}
    va = {k: v[: a.limit_views or None] for k, v in data["val"].items()}
    total_epochs = a.xe_epochs + a.scst_epochs

    def batch_loss(idx: torch.Tensor, scst: bool) -> tuple[torch.Tensor, dict[str, float]]:
        """One batch's loss: teacher-forced cross-entropy over 5 references per view, or the
        self-critical loss of its 5 beams (the mean reward of a view's beams as the baseline)."""
        f, g = tr["features"][idx].float().to(dev), tr["geometry"][idx].float().to(dev)
        p = tr["padding"][idx].to(dev)
        memory = model.encode(f, g, p)
        if not scst:
            refs = [r for i in idx.tolist() for r in train_refs[i][:5]]
            per = [min(5, len(train_refs[i])) for i in idx.tolist()]
            rows = torch.arange(len(per)).repeat_interleave(torch.tensor(per)).to(dev)  # each view's references
            loss = xe_loss(model, memory, p, _tokens(vocab, refs, cfg.max_len).to(dev), rows)
            return loss, {"loss": float(loss.detach())}
        model.eval()
        beams, _ = beam_search(model, memory.detach(), p, beam=5)
        model.train()
        texts = [[vocab.decode(t.tolist()) for t in view] for view in beams]
        rewards = torch.tensor([[scorer.score(c, train_refs[i]) for c in view]
                                for i, view in zip(idx.tolist(), texts)], device=dev)
        return scst_loss(model, memory, p, beams, rewards), {"reward": float(rewards.mean())}

    last = time.perf_counter()
    with stop_requests() as stop:
        while epoch < total_epochs:
            scst = epoch >= a.xe_epochs
            if scst and not any(g.get("scst") for g in opt.param_groups):
                opt = torch.optim.Adam(model.parameters(), lr=5e-6)
                for g in opt.param_groups:
                    g["scst"] = True
            batches = _batches(len(train_refs), a.views_per_batch, a.seed + epoch)
            bar = tqdm(total=len(batches), initial=pos, desc=f"L{a.layers} {'scst' if scst else 'xe'} epoch "
                       f"{epoch + 1}/{total_epochs}", unit="batch")
            model.train()
            if reestimate:  # the batches that come next, as the uninterrupted run had just seen batches like them
                ahead = [torch.as_tensor(batches[(pos + j) % len(batches)])
                         for j in range(moment_batches)]
                print(f"{folder}: resumed from a packed checkpoint: re-estimating Adam's moments on "
                      f"{len(ahead)} batches with the weights held still", file=sys.stderr, flush=True)
                reestimate_moments(opt, [lambda idx=idx, scst=scst: batch_loss(idx, scst)[0] for idx in ahead])
                reestimate = False
            for b in range(pos, len(batches)):
                idx = torch.as_tensor(batches[b])
                if not scst:
                    step += 1
                    for group in opt.param_groups:
                        group["lr"] = xe_lr(a.lr_schedule, step, cfg.d_model, warmup)
                loss, shown = batch_loss(idx, scst)
                opt.zero_grad()
                loss.backward()
                opt.step()
                bar.update(1)
                bar.set_postfix({k: f"{v:.3f}" for k, v in shown.items()})
                if stop or time.perf_counter() - last > a.checkpoint_every_s:
                    meta["wall_s"] += time.perf_counter() - last
                    last = time.perf_counter()
                    _save(folder, {"model": _cpu(model.state_dict()), "optimizer": opt.state_dict(), "epoch": epoch,
                                   "pos": b + 1, "step": step}, meta)
                    if stop:
                        bar.close()
                        raise TrainingStopped(folder / "checkpoint.pt", stop[0])
            bar.close()
            epoch, pos = epoch + 1, 0
            scores = evaluate(model, vocab, va, val_refs)
            meta["wall_s"] += time.perf_counter() - last
            last = time.perf_counter()
            _log(folder, {"epoch": epoch, "phase": "scst" if scst else "xe", "step": step,
                          "wall_s": round(meta["wall_s"], 1), **{k: round(v, 4) for k, v in shown.items()},
                          "val_cider_d": round(scores["cider_d"], 4), "val_bleu4": round(scores["bleu4"], 4)})
            meta.setdefault("val", []).append({"epoch": epoch, "cider_d": scores["cider_d"], "bleu4": scores["bleu4"]})
            # at the end of cross-entropy the state is the weights alone (a third of the size, so that
            # it can travel to another machine between the phases): SCST starts with a new Adam
            _save(folder, {"model": _cpu(model.state_dict()),
                           "optimizer": None if epoch == a.xe_epochs else opt.state_dict(), "epoch": epoch, "pos": 0,
                           "step": step}, meta)
    return folder


def export_captioner(a: CaptionArgs, out: Path) -> Path:
    """Write the shipped captioner: ``out`` (``.pt``: the backbone's and the Transformer's
    weights in float16, a plain state dict) and ``out.json`` (its manifest: configuration,
    vocabulary, SHA-256, how it was trained)."""
    root = Path(a.root)
    folder = root / f"captioner-L{a.layers}"
    state = _resume(folder)
    if state is None:
        raise TrainingError(f"{folder}: no checkpoint; run ex2-captions train --layers {a.layers} first")
    meta = json.loads((folder / "run.json").read_text())
    backbone = load_backbone(root / "backbone")
    weights = {f"backbone.{k}": v.half() if v.is_floating_point() else v for k, v in backbone.state_dict().items()}
    weights |= {f"captioner.{k}": v.half() if v.is_floating_point() else v for k, v in state["model"].items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".pt.tmp"), "wb") as f:  # through a handle, torch names the archive's folder
        torch.save(weights, f)  # "archive", not after the file: the same run exports the same bytes anywhere
    os.replace(out.with_suffix(".pt.tmp"), out)
    backbone_meta = json.loads((root / "backbone" / "run.json").read_text())
    run_args, defaults = LEGACY_ARGS | meta["args"], CaptionArgs()
    train = f"ex2-captions train --layers {a.layers}" + "".join(
        f" --{k.replace('_', '-')} {run_args[k]}" for k in ("seed", "xe_epochs", "scst_epochs", "views_per_batch",
                                                             "limit_views", "lr_schedule")
        if k in run_args and run_args[k] != getattr(defaults, k))
    xe_epochs = int(run_args.get("xe_epochs", defaults.xe_epochs))
    manifest = {"format": CAPTIONER_FORMAT, "version": CAPTIONER_VERSION, "layers": a.layers,
                "config": meta["config"], "vocabulary": meta["vocabulary"], "rooms": list(ROOMS),
                "resolution": list(RESOLUTION), "sha256": sha256(out), "dataset": meta["args"]["dataset"],
                "training": {"epochs": int(state["epoch"]), "xe_steps": int(state["step"]),
                             "scst_steps": max(0, int(state["epoch"]) - xe_epochs) * int(meta["steps_per_epoch"]),
                             "warmup_steps": meta["warmup_steps"], "lr_schedule": run_args["lr_schedule"],
                             "peak_lr": meta.get("peak_lr") or xe_lr(run_args["lr_schedule"], meta["warmup_steps"],
                                                                     meta["config"]["d_model"], meta["warmup_steps"]),
                             "wall_s": round(meta["wall_s"], 1), "carried": meta.get("carried", []),
                             "val": meta.get("val", []), "backbone_wall_s": round(backbone_meta["wall_s"], 1),
                             "backbone_epochs": backbone_meta.get("epochs"),
                             "commands": ["ex2-captions build", "ex2-captions backbone", "ex2-captions regions",
                                          train,
                                          f"ex2-captions export --layers {a.layers} -o {out}"]}}
    out.with_suffix(".json").write_text(json.dumps(manifest, indent=1) + "\n")
    return out


CAPTIONER_FORMAT = "ex2-captioner"
CAPTIONER_VERSION = 1

__all__ = ["CAPTIONER_FORMAT", "CAPTIONER_VERSION", "MOMENT_BATCHES", "CaptionArgs", "TrainingError", "TrainingStopped",
           "compute_regions", "evaluate", "export_captioner", "load_backbone", "pack_checkpoint", "reestimate_moments",
           "train_backbone", "train_captioner"]
