"""The learned captioner (``--captioner baselines.captioners.transformer``): the paper's
Transformer on the regions of its own backbone, from the RGB view only (see
:mod:`baselines.captioners.transformer_model` and :mod:`baselines.captioners.training`).

``--captioner-option layers=N`` picks a shipped model (``baselines/checkpoints/captioner-L<N>.pt``
and its manifest; by default the 2-layer one, :data:`DEFAULT_LAYERS`); ``checkpoint=PATH``
loads another export (``ex2-captions export``). Loading checks the manifest: its format, its
SHA-256 against the weights, and that the layer count and vocabulary agree with the weights;
the weights are read with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from ex2_gym.captioning import CaptionerError, View
from ex2_gym.schema import Document, Fraction, Positive, parse_json, validate

#: The layer count ``--captioner baselines.captioners.transformer`` loads without options: the
#: 2-layer model, which covers best in Table II (the paper's finding, and this benchmark's).
#: A fixed default, not the deepest file present, so exporting a 3- or 6-layer model into
#: ``baselines/checkpoints/`` (``LAYERS="3 6" train_captioners.sh``) does not change it.
DEFAULT_LAYERS = 2


class ModelConfig(Document):
    """``config``: the Transformer's sizes (``CaptionerConfig``)."""

    vocab_size: Positive
    region_dim: Positive = 320
    layers: Positive = 2
    d_model: Positive = 512
    heads: Positive = 8
    ffn: Positive = 2048
    dropout: Fraction = 0.1
    max_len: Positive = 24


class CaptionerManifest(Document):
    """What loading an exported captioner reads of its ``captioner-L<N>.json`` (the rest is
    provenance: training steps, schedule, wall time, commands)."""

    layers: Positive
    config: ModelConfig
    vocabulary: Annotated[list[str], Field(min_length=5)]  # <pad> <bos> <eos> <unk>, then the words
    sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]


class TransformerCaptioner:
    privileged = False
    uses_depth = False

    def __init__(self, path: Path, beam: int = 5, device: str = "cpu") -> None:
        import torch

        from baselines.captioners.training import CAPTIONER_FORMAT, CAPTIONER_VERSION, ROOMS
        from baselines.captioners.transformer_model import (
            Backbone,
            CaptionerConfig,
            CaptionTransformer,
            Vocabulary,
        )
        from ex2_gym.device import resolve_device
        from ex2_gym.taxonomy import MPCAT40

        manifest_path = path.with_suffix(".json")
        if manifest_path.is_file() and not path.is_file():
            from baselines.policy import CHECKPOINTS

            made = json.loads(manifest_path.read_text())
            layers = made.get("layers")
            how = (f"LAYERS={layers} baselines/checkpoints/train_captioners.sh"
                   if path.resolve() == (CHECKPOINTS / f"captioner-L{layers}.pt").resolve()
                   else "the commands in its manifest: " + " && ".join(made.get("training", {}).get("commands", [])))
            raise CaptionerError(f"{path}: not here, only its manifest {manifest_path.name} (the {layers}-layer "
                                 f"weights are not shipped, to keep the checkout small); make them with {how}, "
                                 "or pass checkpoint=PATH")
        if not path.is_file() or not manifest_path.is_file():
            missing = "weights" if not path.is_file() else f"manifest {manifest_path.name}"
            n = path.stem[len("captioner-L"):] if path.stem[len("captioner-L"):].isdigit() else "N"
            shipped = ", ".join(map(str, shipped_layers())) or "none"
            raise CaptionerError(f"{path}: the captioner's {missing} not found; train and export one with "
                                 f"ex2-captions train --layers {n} && ex2-captions export --layers {n} -o {path}, "
                                 f"or pass layers=N for one of those shipped ({shipped})")
        fix = "; export the captioner again with ex2-captions export"
        manifest = parse_json(manifest_path.read_bytes(), str(manifest_path), CaptionerError, fix)
        if not isinstance(manifest, dict) or manifest.get("format") != CAPTIONER_FORMAT or \
                manifest.get("version") != CAPTIONER_VERSION:
            raise CaptionerError(f"{manifest_path}: not an {CAPTIONER_FORMAT} version {CAPTIONER_VERSION} manifest")
        checked = validate(CaptionerManifest, manifest, str(manifest_path), CaptionerError, fix,
                           what="a captioner manifest")
        if hashlib.sha256(path.read_bytes()).hexdigest() != manifest.get("sha256"):
            raise CaptionerError(f"{path}: SHA-256 does not match its manifest; the weights were changed or belong to "
                                 "another export: export them again with ex2-captions export")
        cfg = CaptionerConfig(**{k: getattr(checked.config, k) for k in ModelConfig.model_fields})
        vocab = Vocabulary(manifest["vocabulary"][4:])
        if len(vocab) != cfg.vocab_size or cfg.layers != manifest.get("layers"):
            raise CaptionerError(f"{manifest_path}: vocabulary of {len(vocab)} words / {cfg.layers} layers disagree "
                                 f"with its configuration ({cfg.vocab_size} words, layers={manifest.get('layers')})")
        state = torch.load(path, map_location="cpu", weights_only=True)
        backbone = Backbone(len(MPCAT40), len(ROOMS))
        model = CaptionTransformer(cfg)
        try:
            backbone.load_state_dict({k[9:]: v.float() if v.is_floating_point() else v
                                      for k, v in state.items() if k.startswith("backbone.")})
            model.load_state_dict({k[10:]: v.float() if v.is_floating_point() else v
                                   for k, v in state.items() if k.startswith("captioner.")})
        except RuntimeError as exc:
            raise CaptionerError(f"{path}: the weights do not fit the manifest's model ({str(exc)[:200]}); export "
                                 "them again with ex2-captions export") from None
        self.device = resolve_device(device, "device=")
        self.backbone, self.model, self.vocab = backbone.eval().to(self.device), model.eval().to(self.device), vocab
        self.resolution = tuple(manifest["resolution"])
        self.beam = int(beam)
        self.manifest = manifest
        training = manifest.get("training", {})
        val = training.get("val") or [{}]
        #: What produced these weights, from the manifest (written into the bench's records and
        #: shown beside the Table II rows on the leaderboard).
        self.provenance = {
            "weights_sha256": manifest["sha256"], "layers": cfg.layers,
            "epochs": training.get("epochs"), "xe_steps": training.get("xe_steps"),
            "scst_steps": training.get("scst_steps"),
            "wall_s": training.get("wall_s"), "backbone_wall_s": training.get("backbone_wall_s"),
            "val_cider_d": val[-1].get("cider_d"), "commands": training.get("commands", []),
        }

    def describe(self, views: list[View]) -> list[str]:
        import torch

        from baselines.captioners.transformer_model import beam_search, regions

        with torch.no_grad():
            rgb = torch.as_tensor(np.stack([v.rgb for v in views])).to(self.device)
            feats, geom, pad = (x.to(self.device) for x in regions(self.backbone, rgb, ignore=(0,)))
            memory = self.model.encode(feats, geom, pad)
            tokens, _ = beam_search(self.model, memory, pad, beam=self.beam)
        return [self.vocab.decode(t[0].tolist()) for t in tokens]


def shipped_layers() -> list[int]:
    """The layer counts of the captioners shipped in ``baselines/checkpoints/`` (``captioner-L<N>.pt``)."""
    from baselines.policy import CHECKPOINTS

    return sorted(int(p.stem[len("captioner-L"):]) for p in CHECKPOINTS.glob("captioner-L*.pt")
                  if p.stem[len("captioner-L"):].isdigit())


#: The layer counts of the paper's Table II, the ones ``ex2-captions train --layers`` trains.
PAPER_LAYERS: tuple[int, ...] = (1, 2, 3, 6)


def make_captioner(layers: int | None = None, checkpoint: str | None = None, beam: int = 5,
                   device: str = "cpu") -> TransformerCaptioner:
    """The shipped ``layers``-layer captioner (default :data:`DEFAULT_LAYERS`), or the export at
    ``checkpoint``; ``device``: where it runs (``ex2-bench --device``)."""
    from baselines.policy import CHECKPOINTS

    if isinstance(beam, bool) or not isinstance(beam, int) or not 1 <= beam <= 50:
        raise CaptionerError(f"beam={beam!r}: expected a beam width from 1 (greedy) to 50 (the paper's is 5)")
    if layers is not None and layers not in PAPER_LAYERS:
        raise CaptionerError(f"layers={layers!r}: the paper's captioners have {', '.join(map(str, PAPER_LAYERS))} "
                             f"layers (shipped here: {', '.join(map(str, shipped_layers())) or 'none'})")
    if checkpoint is None and layers is None:
        layers = DEFAULT_LAYERS
        if not (CHECKPOINTS / f"captioner-L{layers}.pt").is_file():
            shipped = shipped_layers()
            offer = (f"pass --captioner-option layers=N for one of those present ({', '.join(map(str, shipped))})"
                     if shipped else "train and export one (baselines/checkpoints/train_captioners.sh)")
            raise CaptionerError(f"{CHECKPOINTS / f'captioner-L{layers}.pt'}: the default {layers}-layer captioner "
                                 f"is not there; {offer}, or pass checkpoint=PATH")
    path = Path(checkpoint) if checkpoint else CHECKPOINTS / f"captioner-L{int(layers)}.pt"
    captioner = TransformerCaptioner(path, beam, device)
    if not checkpoint and captioner.manifest["layers"] != int(layers):
        raise CaptionerError(f"{path}: holds a {captioner.manifest['layers']}-layer captioner, not {layers}")
    return captioner


__all__ = ["DEFAULT_LAYERS", "PAPER_LAYERS", "TransformerCaptioner", "make_captioner", "shipped_layers"]
