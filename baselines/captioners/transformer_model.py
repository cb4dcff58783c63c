"""The paper's captioner (eX², Section III-C): a fully-attentive encoder-decoder over image
regions (Vaswani et al., NeurIPS 2017, as in Cornia et al.'s captioning Transformers), with
the visual backbone that gives it regions without an external detector.

- :class:`Backbone`: a half-width ResNet-18 (channels 32-64-128-256) on the RGB view, trained
  from scratch with a per-pixel mpcat40 head (stride 8) and a room-type head, frozen after.
- :func:`regions`: the captioner's input from the backbone: the 4 × 4 grid of the last
  feature map, plus up to :data:`MAX_SEGMENTS` regions of the backbone's own predicted
  segmentation (the largest predicted categories, mask-pooled on the stride-8 features),
  each with its box geometry (x0, y0, x1, y1, area in [0, 1]). The captioner sees the RGB
  image only, never the annotation.
- :class:`CaptionTransformer`: regions projected to d = 512 with their geometry, N encoder
  layers (multi-head self-attention, FFN 2048, dropout 0.1, padding masks), N decoder layers
  (masked self-attention over the words with sinusoidal positions, cross-attention to the
  encoder), a linear word classifier; N = 1, 2, 3 or 6.
- :func:`beam_search`: beam search (size 5 by default; size 1 is greedy decoding) by the sum
  of word log-probabilities, as the paper decodes, with incremental decoding
  (:meth:`CaptionTransformer.decode_next`: each step computes only the new position, from
  each layer's cached keys and values of the earlier words and of the regions).
- :func:`vaswani_lr`: the learning-rate schedule of Eq. 3 of Vaswani et al.,
  d^−0.5 · min(step^−0.5, step · warmup^−1.5), and :func:`xe_lr`, its two scalings to a
  dataset smaller than COCO (:data:`LR_SCHEDULES`).
- :func:`scst_loss`: self-critical sequence training (Rennie et al., CVPR 2017) with the
  mean reward of the beams as the baseline.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

PAD, BOS, EOS, UNK = 0, 1, 2, 3
SPECIALS: tuple[str, ...] = ("<pad>", "<bos>", "<eos>", "<unk>")
MAX_SEGMENTS = 20
GRID = 4
GEOMETRY = 5  # x0, y0, x1, y1, area


class Vocabulary:
    """Words of the training references (every word seen at least ``min_count`` times)."""

    def __init__(self, words: Sequence[str]) -> None:
        self.words = list(SPECIALS) + [w for w in words if w not in SPECIALS]
        self.index = {w: i for i, w in enumerate(self.words)}

    @classmethod
    def from_captions(cls, captions: Sequence[str], min_count: int = 1) -> Vocabulary:
        from collections import Counter

        counts = Counter(w for c in captions for w in c.split())
        return cls(sorted(w for w, n in counts.items() if n >= min_count))

    def __len__(self) -> int:
        return len(self.words)

    def encode(self, caption: str, max_len: int) -> list[int]:
        """``<bos> w1 ... wn <eos>``, cut to ``max_len`` tokens."""
        ids = [self.index.get(w, UNK) for w in caption.split()][: max_len - 2]
        return [BOS, *ids, EOS]

    def decode(self, ids: Sequence[int]) -> str:
        out = []
        for i in ids:
            if i == EOS:
                break
            if i not in (PAD, BOS):
                out.append(self.words[i])
        return " ".join(out)


# ---------------------------------------------------------------- the visual backbone


class _Block(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = (nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))
                     if stride != 1 or c_in != c_out else nn.Identity())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(y)) + self.skip(x))


class Backbone(nn.Module):
    """Half-width ResNet-18 with a per-pixel category head (on stride 8) and a room head."""

    def __init__(self, n_categories: int, n_rooms: int, width: int = 32) -> None:
        super().__init__()
        c = [width, 2 * width, 4 * width, 8 * width]
        self.stem = nn.Sequential(nn.Conv2d(3, c[0], 7, 2, 3, bias=False), nn.BatchNorm2d(c[0]), nn.ReLU(),
                                  nn.MaxPool2d(3, 2, 1))
        self.layer1 = nn.Sequential(_Block(c[0], c[0], 1), _Block(c[0], c[0], 1))
        self.layer2 = nn.Sequential(_Block(c[0], c[1], 2), _Block(c[1], c[1], 1))
        self.layer3 = nn.Sequential(_Block(c[1], c[2], 2), _Block(c[2], c[2], 1))
        self.layer4 = nn.Sequential(_Block(c[2], c[3], 2), _Block(c[3], c[3], 1))
        self.seg_head = nn.Conv2d(c[1] + c[3], n_categories, 1)
        self.room_head = nn.Linear(c[3], n_rooms)
        self.mid_channels, self.out_channels = c[1], c[3]

    @staticmethod
    def normalise(rgb: torch.Tensor) -> torch.Tensor:
        """``uint8 (B, H, W, 3)`` -> ``float (B, 3, H, W)`` centred."""
        return rgb.permute(0, 3, 1, 2).float() / 127.5 - 1.0

    @property
    def region_dim(self) -> int:
        """Channels of :meth:`features`' stride-8 map (what regions are pooled from)."""
        return self.mid_channels + self.out_channels

    def features(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(stride-8 features: layer 2 beside the upsampled layer 4, stride-32 features,
        stride-8 category logits)."""
        x = self.layer1(self.stem(self.normalise(rgb)))
        mid = self.layer2(x)
        top = self.layer4(self.layer3(mid))
        up = F.interpolate(top, size=mid.shape[-2:], mode="bilinear", align_corners=False)
        both = torch.cat([mid, up], dim=1)
        return both, top, self.seg_head(both)

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-pixel category logits at the input resolution and room logits."""
        _, top, seg = self.features(rgb)
        seg = F.interpolate(seg, size=rgb.shape[1:3], mode="bilinear", align_corners=False)
        return seg, self.room_head(top.mean(dim=(2, 3)))


def regions(backbone: Backbone, rgb: torch.Tensor, ignore: Sequence[int] = ()) -> tuple[torch.Tensor, torch.Tensor,
                                                                                     torch.Tensor]:
    """The captioner's regions of a batch of views: ``(features (B, R, C), geometry (B, R, 5),
    padding mask (B, R), True = padding)``, R = 16 grid cells + up to :data:`MAX_SEGMENTS`
    predicted segments, C = ``backbone.region_dim``. ``ignore`` lists categories never made
    into segments (e.g. void). The backbone runs where its weights are; the regions are
    returned on the CPU."""
    both, _, seg = backbone.features(rgb)
    both, seg = both.cpu(), seg.cpu()  # the per-segment pooling below is small and sequential
    b, c = both.shape[:2]
    grid = F.adaptive_avg_pool2d(both, GRID).flatten(2).transpose(1, 2)  # (B, 16, C)
    ys, xs = torch.meshgrid(torch.arange(GRID), torch.arange(GRID), indexing="ij")
    cell = torch.stack([xs / GRID, ys / GRID, (xs + 1) / GRID, (ys + 1) / GRID,
                        torch.full_like(xs, 1.0 / GRID**2, dtype=torch.float32)], dim=-1).reshape(-1, GEOMETRY)
    labels = seg.argmax(dim=1)  # (B, h, w) at stride 8
    h, w = labels.shape[-2:]
    feats = torch.zeros(b, MAX_SEGMENTS, c)
    geom = torch.zeros(b, MAX_SEGMENTS, GEOMETRY)
    pad = torch.ones(b, MAX_SEGMENTS, dtype=torch.bool)
    for i in range(b):
        ids, counts = labels[i].unique(return_counts=True)
        order = [int(k) for k, _ in sorted(zip(ids.tolist(), counts.tolist()), key=lambda p: -p[1])
                 if int(k) not in ignore][:MAX_SEGMENTS]
        for j, k in enumerate(order):
            mask = labels[i] == k
            rows, cols = mask.nonzero(as_tuple=True)
            feats[i, j] = (both[i] * mask).sum(dim=(1, 2)) / mask.sum()
            geom[i, j] = torch.tensor([cols.min() / w, rows.min() / h, (cols.max() + 1) / w, (rows.max() + 1) / h,
                                       mask.float().mean()])
            pad[i, j] = False
    features = torch.cat([grid, feats], dim=1)
    geometry = torch.cat([cell.expand(b, -1, -1), geom], dim=1)
    padding = torch.cat([torch.zeros(b, GRID * GRID, dtype=torch.bool), pad], dim=1)
    return features, geometry, padding


# ---------------------------------------------------------------- the captioner


@dataclass(frozen=True)
class CaptionerConfig:
    vocab_size: int
    region_dim: int = 320  # Backbone.region_dim of the default backbone
    layers: int = 2
    d_model: int = 512
    heads: int = 8
    ffn: int = 2048
    dropout: float = 0.1
    max_len: int = 24

    def to_json(self) -> dict[str, int | float]:
        return asdict(self)


def sinusoid(length: int, d: int) -> torch.Tensor:
    """The sinusoidal position encodings of Vaswani et al. (length, d)."""
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    out = torch.zeros(length, d)
    out[:, 0::2] = torch.sin(pos * div)
    out[:, 1::2] = torch.cos(pos * div)
    return out


class CaptionTransformer(nn.Module):
    """Encoder-decoder Transformer from regions to words (module docstring)."""

    def __init__(self, config: CaptionerConfig) -> None:
        super().__init__()
        self.config = cfg = config
        self.region_in = nn.Sequential(nn.Linear(cfg.region_dim + GEOMETRY, cfg.d_model), nn.ReLU(),
                                       nn.Dropout(cfg.dropout), nn.LayerNorm(cfg.d_model))
        self.encoder = nn.TransformerEncoder(
            nn.TransformerEncoderLayer(cfg.d_model, cfg.heads, cfg.ffn, cfg.dropout, batch_first=True),
            cfg.layers, enable_nested_tensor=False)
        self.embed = nn.Embedding(cfg.vocab_size, cfg.d_model, padding_idx=PAD)
        self.register_buffer("positions", sinusoid(cfg.max_len + 1, cfg.d_model), persistent=False)
        self.decoder = nn.TransformerDecoder(
            nn.TransformerDecoderLayer(cfg.d_model, cfg.heads, cfg.ffn, cfg.dropout, batch_first=True), cfg.layers)
        self.drop = nn.Dropout(cfg.dropout)
        self.out = nn.Linear(cfg.d_model, cfg.vocab_size)

    def encode(self, features: torch.Tensor, geometry: torch.Tensor, padding: torch.Tensor) -> torch.Tensor:
        x = self.region_in(torch.cat([features, geometry], dim=-1))
        return self.encoder(x, src_key_padding_mask=padding)

    def decode(self, memory: torch.Tensor, padding: torch.Tensor, tokens: torch.Tensor,
               rows: torch.Tensor | None = None) -> torch.Tensor:
        """Log-probabilities of the next word after each prefix of ``tokens`` (B, T) -> (B, T, V).
        ``rows (B,)``: the row of ``memory`` / ``padding`` each sequence reads (default: its own),
        so that the 5 references or beams of a view share one projection of its regions."""
        cfg = self.config
        t = tokens.shape[1]
        x = self.drop(self.embed(tokens) * math.sqrt(cfg.d_model) + self.positions[:t])
        causal = torch.ones(t, t, dtype=torch.bool, device=tokens.device).tril()  # True: may attend
        attend_words = causal[None, None] & (tokens != PAD)[:, None, None, :]
        keep = ~padding if rows is None else ~padding[rows]
        attend_regions = keep[:, None, None, :]
        for layer, (mem_k, mem_v) in zip(self.decoder.layers, self._memory_kv(memory)):
            if rows is not None:
                mem_k, mem_v = mem_k[rows], mem_v[rows]
            x, _ = self._layer(layer, x, None, (mem_k, mem_v), attend_words, attend_regions)
        return F.log_softmax(self.out(x), dim=-1)

    def forward(self, features: torch.Tensor, geometry: torch.Tensor, padding: torch.Tensor,
                tokens: torch.Tensor) -> torch.Tensor:
        return self.decode(self.encode(features, geometry, padding), padding, tokens)

    def _memory_kv(self, memory: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Each decoder layer's cross-attention keys and values of the regions (B, heads, S, d / heads)."""
        d, h = self.config.d_model, self.config.heads
        out = []
        for layer in self.decoder.layers:
            ca = layer.multihead_attn
            k, v = F.linear(memory, ca.in_proj_weight[d:], ca.in_proj_bias[d:]).chunk(2, dim=-1)
            out.append((_heads(k, h), _heads(v, h)))
        return out

    def _layer(self, layer: nn.TransformerDecoderLayer, x: torch.Tensor,
               past: tuple[torch.Tensor, torch.Tensor] | None, memory_kv: tuple[torch.Tensor, torch.Tensor],
               attend_words: torch.Tensor, attend_regions: torch.Tensor
               ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """One post-norm decoder layer (Vaswani et al.: masked self-attention, attention over the
        regions, feed-forward; each with dropout, a residual and LayerNorm), computed with the
        layer's own weights. ``past``: the keys and values of earlier words (incremental
        decoding). Returns the output and this layer's word keys and values."""
        d, h = self.config.d_model, self.config.heads
        p = self.config.dropout if self.training else 0.0
        sa, ca = layer.self_attn, layer.multihead_attn
        q, k, v = (_heads(y, h) for y in F.linear(x, sa.in_proj_weight, sa.in_proj_bias).chunk(3, dim=-1))
        if past is not None:
            k, v = torch.cat([past[0], k], dim=2), torch.cat([past[1], v], dim=2)
        a = F.scaled_dot_product_attention(q, k, v, attn_mask=attend_words, dropout_p=p)
        x = layer.norm1(x + layer.dropout1(sa.out_proj(_merge(a))))
        q = _heads(F.linear(x, ca.in_proj_weight[:d], ca.in_proj_bias[:d]), h)
        c = F.scaled_dot_product_attention(q, *memory_kv, attn_mask=attend_regions, dropout_p=p)
        x = layer.norm2(x + layer.dropout2(ca.out_proj(_merge(c))))
        x = layer.norm3(x + layer.dropout3(layer.linear2(layer.dropout(layer.activation(layer.linear1(x))))))
        return x, (k, v)

    def start(self, batch: int) -> DecodeCache:
        """An empty cache for :meth:`decode_next` (incremental decoding)."""
        h = self.config.heads
        dev = self.out.weight.device
        empty = torch.zeros(batch, h, 0, self.config.d_model // h, device=dev)
        return DecodeCache([(empty, empty) for _ in range(self.config.layers)],
                           torch.zeros(batch, 0, dtype=torch.bool, device=dev), None)

    def decode_next(self, memory: torch.Tensor, padding: torch.Tensor, token: torch.Tensor,
                    cache: DecodeCache) -> tuple[torch.Tensor, DecodeCache]:
        """Log-probabilities of the word after ``token (B,)`` given the words in ``cache``: the
        same numbers as :meth:`decode`'s last position (eval mode), computing only the new
        position. The cache holds each layer's projected keys and values: of the earlier words
        (self-attention) and of ``memory`` (cross-attention, projected once, at the first word)."""
        t = cache.pad.shape[1]
        x = self.embed(token)[:, None] * math.sqrt(self.config.d_model) + self.positions[t]
        pad = torch.cat([cache.pad, (token == PAD)[:, None]], dim=1)
        cross = cache.cross if cache.cross is not None else self._memory_kv(memory)
        attend_words = ~pad[:, None, None, :]  # (B, 1, 1, t + 1); True: may attend
        attend_regions = ~padding[:, None, None, :]
        words = []
        for layer, past, memory_kv in zip(self.decoder.layers, cache.words, cross):
            x, kv = self._layer(layer, x, past, memory_kv, attend_words, attend_regions)
            words.append(kv)
        return F.log_softmax(self.out(x[:, 0]), dim=-1), DecodeCache(words, pad, cross)


def _heads(x: torch.Tensor, heads: int) -> torch.Tensor:
    """(B, T, d) -> (B, heads, T, d / heads)."""
    b, t, d = x.shape
    return x.reshape(b, t, heads, d // heads).transpose(1, 2)


def _merge(x: torch.Tensor) -> torch.Tensor:
    """(B, heads, T, d / heads) -> (B, T, d)."""
    b, h, t, e = x.shape
    return x.transpose(1, 2).reshape(b, t, h * e)


@dataclass(frozen=True)
class DecodeCache:
    """Per decoder layer, the projected keys and values ``(B, heads, T, d / heads)`` of the words
    decoded so far and their padding, and of the regions (``None`` before the first word)."""

    words: list[tuple[torch.Tensor, torch.Tensor]]
    pad: torch.Tensor
    cross: list[tuple[torch.Tensor, torch.Tensor]] | None

    def select(self, rows: torch.Tensor) -> DecodeCache:
        """The cache of the sequences ``rows`` (beam search's survivors)."""
        pick = [(k[rows], v[rows]) for k, v in self.words]
        cross = None if self.cross is None else [(k[rows], v[rows]) for k, v in self.cross]
        return DecodeCache(pick, self.pad[rows], cross)


def xe_loss(model: CaptionTransformer, memory: torch.Tensor, padding: torch.Tensor,
            captions: torch.Tensor, rows: torch.Tensor | None = None) -> torch.Tensor:
    """Cross-entropy of the reference words (teacher forcing); ``captions`` (B, T) padded,
    ``rows``: the view of each caption (:meth:`CaptionTransformer.decode`)."""
    logp = model.decode(memory, padding, captions[:, :-1], rows)
    target = captions[:, 1:]
    return F.nll_loss(logp.reshape(-1, logp.shape[-1]), target.reshape(-1), ignore_index=PAD)


def vaswani_lr(step: float, d_model: int = 512, warmup: float = 10_000) -> float:
    """d^−0.5 · min(step^−0.5, step · warmup^−1.5) (Vaswani et al., Eq. 3); ``step`` from 1."""
    step = max(step, 1)
    return d_model ** -0.5 * min(step ** -0.5, step * warmup ** -1.5)


#: The cross-entropy learning-rate schedules of ``ex2-captions train --lr-schedule``, both Eq. 3
#: of Vaswani et al. with the paper's 10,000 warm-up steps scaled to this dataset (``warmup``
#: steps, the same fraction of an epoch as 10,000 steps are of a COCO epoch at batch 50):
#:
#: - ``coco-epochs``: the paper's schedule in epochs, ``vaswani_lr(step · 10,000 / warmup)``
#:   with warm-up 10,000: at each fraction of an epoch the learning rate the paper had at the
#:   same fraction of a COCO epoch (peak d^−0.5 · 10,000^−0.5 = 4.4e-4 for d = 512).
#: - ``scaled-warmup``: Eq. 3 with ``warmup`` itself, which is sqrt(10,000 / warmup) times
#:   higher at every epoch (peak 1.35e-3 with the 1,077 warm-up steps here); the shipped 1-,
#:   2- and 3-layer captioners trained with it, and the 6-layer model diverged under it.
LR_SCHEDULES: tuple[str, ...] = ("coco-epochs", "scaled-warmup")
PAPER_WARMUP = 10_000


def xe_lr(schedule: str, step: int, d_model: int, warmup: int) -> float:
    """The learning rate of cross-entropy step ``step`` (from 1) under ``schedule``
    (:data:`LR_SCHEDULES`), with the warm-up ``warmup`` scaled to the dataset."""
    if schedule == "coco-epochs":
        return vaswani_lr(step * PAPER_WARMUP / warmup, d_model, PAPER_WARMUP)
    if schedule == "scaled-warmup":
        return vaswani_lr(step, d_model, warmup)
    raise ValueError(f"lr schedule {schedule!r}: expected one of {', '.join(LR_SCHEDULES)}")


@torch.no_grad()
def beam_search(model: CaptionTransformer, memory: torch.Tensor, padding: torch.Tensor, beam: int = 5,
                max_len: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Beam search by summed log-probability: ``(tokens (B, beam, T), logp (B, beam))``, best
    first; finished beams keep their score. ``beam=1`` is greedy decoding."""
    max_len = max_len or model.config.max_len
    b = memory.shape[0]
    mem = memory.repeat_interleave(beam, dim=0)
    pad = padding.repeat_interleave(beam, dim=0)
    dev = memory.device
    tokens = torch.full((b * beam, 1), BOS, dtype=torch.long, device=dev)
    scores = torch.zeros(b, beam, device=dev)
    scores[:, 1:] = float("-inf")  # all beams start as the same <bos>
    done = torch.zeros(b * beam, dtype=torch.bool, device=dev)
    cache = model.start(b * beam)
    for _ in range(max_len - 1):
        logp, cache = model.decode_next(mem, pad, tokens[:, -1], cache)  # (B*beam, V)
        v = logp.shape[-1]
        logp = torch.where(done[:, None], torch.full_like(logp, float("-inf")), logp)
        logp[done, PAD] = 0.0  # a finished beam only extends by padding, at no cost
        total = (scores.reshape(-1, 1) + logp).reshape(b, beam * v)
        scores, flat = total.topk(beam, dim=1)
        origin = flat // v + torch.arange(b, device=dev)[:, None] * beam
        word = flat % v
        tokens = torch.cat([tokens[origin.reshape(-1)], word.reshape(-1, 1)], dim=1)
        cache = cache.select(origin.reshape(-1))
        done = done[origin.reshape(-1)] | (word.reshape(-1) == EOS) | (word.reshape(-1) == PAD)
        if bool(done.all()):
            break
    return tokens.reshape(b, beam, -1), scores


def sequence_logp(model: CaptionTransformer, memory: torch.Tensor, padding: torch.Tensor,
                  tokens: torch.Tensor, rows: torch.Tensor | None = None) -> torch.Tensor:
    """Summed log-probability of each sequence ``tokens`` (N, T) (starting with <bos>, with
    grad), up to and including its <eos>; ``rows``: the view of each sequence."""
    logp = model.decode(memory, padding, tokens[:, :-1], rows).gather(-1, tokens[:, 1:, None])[..., 0]
    target = tokens[:, 1:]
    ended = (target == EOS).long().cumsum(dim=1)
    keep = (target != PAD) & ((ended == 0) | ((ended == 1) & (target == EOS)))
    return (logp * keep).sum(dim=1)


def scst_loss(model: CaptionTransformer, memory: torch.Tensor, padding: torch.Tensor, tokens: torch.Tensor,
              rewards: torch.Tensor) -> torch.Tensor:
    """Self-critical loss of the beams ``tokens (B, K, T)`` with ``rewards (B, K)``: the mean
    reward of an image's beams is the baseline of each of them."""
    b, k, t = tokens.shape
    rows = torch.arange(b, device=memory.device).repeat_interleave(k)
    logp = sequence_logp(model, memory, padding, tokens.reshape(b * k, t), rows).reshape(b, k)
    advantage = rewards - rewards.mean(dim=1, keepdim=True)
    return -(advantage.detach() * logp).mean()


__all__ = [
    "BOS",
    "EOS",
    "LR_SCHEDULES",
    "PAD",
    "PAPER_WARMUP",
    "UNK",
    "Backbone",
    "CaptionTransformer",
    "CaptionerConfig",
    "DecodeCache",
    "Vocabulary",
    "beam_search",
    "regions",
    "scst_loss",
    "sequence_logp",
    "sinusoid",
    "vaswani_lr",
    "xe_loss",
    "xe_lr",
]
