"""The Transformer captioner: decoding, learning, self-critical training, the backbone's regions."""

from __future__ import annotations

import pytest
import torch

from baselines.captioners.transformer_model import (
    BOS,
    EOS,
    PAD,
    Backbone,
    CaptionerConfig,
    CaptionTransformer,
    Vocabulary,
    beam_search,
    regions,
    scst_loss,
    sequence_logp,
    vaswani_lr,
    xe_loss,
)

torch.set_num_threads(1)


def _small(vocab: int, layers: int = 1, dropout: float = 0.1) -> CaptionTransformer:
    torch.manual_seed(0)
    return CaptionTransformer(CaptionerConfig(vocab, region_dim=12, layers=layers, d_model=32, heads=4, ffn=64,
                                              dropout=dropout, max_len=10))


def _regions(b: int, r: int = 6, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    padding = torch.zeros(b, r, dtype=torch.bool)
    padding[:, -2:] = True  # two padding regions in every view
    return torch.randn(b, r, 12, generator=g), torch.rand(b, r, 5, generator=g), padding


def test_beam_one_is_greedy_and_beam_five_is_never_worse():
    model = _small(20).eval()
    feats, geom, pad = _regions(6)
    memory = model.encode(feats, geom, pad)
    tokens, scores = beam_search(model, memory, pad, beam=1)
    # greedy by hand
    seq = torch.full((6, 1), BOS)
    done = torch.zeros(6, dtype=torch.bool)
    total = torch.zeros(6)
    with torch.no_grad():
        for _ in range(9):
            logp = model.decode(memory, pad, seq)[:, -1]
            word = logp.argmax(-1)
            word = torch.where(done, torch.full_like(word, PAD), word)
            total += torch.where(done, torch.zeros(6), logp.gather(1, word[:, None])[:, 0])
            seq = torch.cat([seq, word[:, None]], dim=1)
            done |= word == EOS
    width = min(tokens.shape[-1], seq.shape[1])
    assert torch.equal(tokens[:, 0, :width], seq[:, :width])
    torch.testing.assert_close(scores[:, 0], total)
    _, five = beam_search(model, memory, pad, beam=5)
    assert torch.all(five[:, 0] >= scores[:, 0] - 1e-5)
    assert torch.all(five[:, :-1] >= five[:, 1:] - 1e-6)  # best first


def test_incremental_decoding_gives_the_full_decoders_numbers():
    model = _small(20, layers=2).eval()
    feats, geom, pad = _regions(3)
    memory = model.encode(feats, geom, pad)
    tokens = torch.tensor([[BOS, 5, 6, 7, EOS, PAD], [BOS, 9, 9, 4, 8, EOS], [BOS, 4, EOS, PAD, PAD, PAD]])
    cache = model.start(3)
    with torch.no_grad():
        full = model.decode(memory, pad, tokens)
        for t in range(tokens.shape[1]):
            step, cache = model.decode_next(memory, pad, tokens[:, t], cache)
            real = tokens[:, t] != PAD  # a padded query position is never used
            torch.testing.assert_close(step[real], full[real, t], rtol=1e-5, atol=1e-5)


def test_decoding_is_torchs_transformer_decoder():
    """The decoder computed layer by layer (shared region projections, cached keys) is the
    standard post-norm nn.TransformerDecoder with the same weights."""
    import math

    model = _small(20, layers=2).eval()
    feats, geom, pad = _regions(3)
    memory = model.encode(feats, geom, pad)
    tokens = torch.tensor([[BOS, 5, 6, 7, EOS, PAD], [BOS, 9, 9, 4, 8, EOS], [BOS, 4, EOS, PAD, PAD, PAD]])
    t = tokens.shape[1]
    with torch.no_grad():
        x = model.embed(tokens) * math.sqrt(model.config.d_model) + model.positions[:t]
        y = model.decoder(x, memory, tgt_mask=torch.triu(torch.ones(t, t, dtype=torch.bool), diagonal=1),
                          tgt_key_padding_mask=tokens == PAD, memory_key_padding_mask=pad)
        reference = torch.log_softmax(model.out(y), dim=-1)
        real = tokens != PAD
        torch.testing.assert_close(model.decode(memory, pad, tokens)[real], reference[real], rtol=1e-5, atol=1e-5)


def test_sequences_sharing_a_views_regions_get_the_numbers_of_a_repeated_memory():
    model = _small(20, layers=2).eval()
    feats, geom, pad = _regions(3)
    memory = model.encode(feats, geom, pad)
    tokens = torch.randint(4, 20, (6, 7))
    tokens[:, 0] = BOS
    rows = torch.tensor([0, 0, 1, 2, 2, 2])
    with torch.no_grad():
        torch.testing.assert_close(model.decode(memory, pad, tokens, rows),
                                   model.decode(memory[rows], pad[rows], tokens), rtol=1e-5, atol=1e-5)


def test_padding_regions_change_nothing():
    model = _small(20).eval()
    feats, geom, pad = _regions(2)
    other = feats.clone()
    other[:, -2:] = 100.0  # whatever sits in a padding slot
    tok = torch.tensor([[BOS, 5, 6, EOS]] * 2)
    with torch.no_grad():
        a = model(feats, geom, pad, tok)
        b = model(other, geom, pad, tok)
    torch.testing.assert_close(a, b)


def test_one_layer_model_overfits_twenty_pairs():
    captions = [f"a {c} {r} with {n} {o}" for c, r, n, o in zip(
        ["white", "red", "blue", "green"] * 5, ["bedroom", "kitchen", "office", "hall", "bathroom"] * 4,
        ["one", "two", "three", "four"] * 5, ["chair", "bed", "table", "sofa", "plant"] * 4)]
    vocab = Vocabulary.from_captions(captions)
    model = _small(len(vocab), dropout=0.0)
    feats, geom, pad = _regions(20, seed=3)
    tokens = torch.tensor([vocab.encode(c, 10) + [PAD] * (10 - len(vocab.encode(c, 10))) for c in captions])
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(300):
        loss = xe_loss(model, model.encode(feats, geom, pad), pad, tokens)
        first = first if first is not None else float(loss.detach())
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.05 * first
    model.eval()
    out, _ = beam_search(model, model.encode(feats, geom, pad), pad, beam=3)
    decoded = [vocab.decode(t[0].tolist()) for t in out]
    assert sum(d == c for d, c in zip(decoded, captions)) >= 18


def test_one_scst_step_raises_the_mean_reward():
    """Reward: the share of words that are ``target``; a self-critical step on the beams must
    make the beams' mean reward rise (the same beams, rescored, on a small model)."""
    torch.manual_seed(0)
    model = _small(12, dropout=0.0)
    feats, geom, pad = _regions(8, seed=5)
    target = 7

    def reward(tok: torch.Tensor) -> torch.Tensor:
        body = tok[..., 1:]
        real = (body != PAD) & (body != EOS)
        return ((body == target) & real).sum(-1).float() / real.sum(-1).clamp_min(1)

    model.eval()
    memory = model.encode(feats, geom, pad)
    beams, _ = beam_search(model, memory, pad, beam=5)
    r = reward(beams)
    model.train()
    before = sequence_logp(model, memory.repeat_interleave(5, 0), pad.repeat_interleave(5, 0),
                           beams.reshape(40, -1)).reshape(8, 5)
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    loss = scst_loss(model, model.encode(feats, geom, pad), pad, beams, r)
    opt.zero_grad()
    loss.backward()
    opt.step()
    after = sequence_logp(model, model.encode(feats, geom, pad).repeat_interleave(5, 0),
                          pad.repeat_interleave(5, 0), beams.reshape(40, -1)).reshape(8, 5)
    # probability mass moves towards the better beams of each view
    adv = r - r.mean(dim=1, keepdim=True)
    assert float((adv * (after - before)).sum().detach()) > 0
    expected_before = (before.softmax(1) * r).sum(1).mean()
    expected_after = (after.softmax(1) * r).sum(1).mean()
    assert float(expected_after.detach()) > float(expected_before.detach())


def test_vaswani_schedule_warms_up_then_decays():
    assert vaswani_lr(1, 512, 100) < vaswani_lr(100, 512, 100)
    assert vaswani_lr(100, 512, 100) == pytest.approx(512 ** -0.5 * 100 ** -0.5)
    assert vaswani_lr(400, 512, 100) == pytest.approx(vaswani_lr(100, 512, 100) / 2)


def test_the_coco_epochs_schedule_is_the_papers_per_epoch_and_scaled_warmup_is_higher():
    from baselines.captioners.transformer_model import xe_lr

    warmup = 1077  # this dataset's: 0.88 of an epoch of 1,220 steps
    peak = xe_lr("coco-epochs", warmup, 512, warmup)
    assert peak == pytest.approx(512 ** -0.5 * 10_000 ** -0.5)  # the paper's peak, at the same fraction of an epoch
    assert max(xe_lr("coco-epochs", s, 512, warmup) for s in range(1, 5000)) == pytest.approx(peak)
    for step in (2 * warmup, 4880):  # after the warm-up, Eq. 3 with the scaled warm-up is sqrt(10,000 / 1,077) higher
        assert xe_lr("scaled-warmup", step, 512, warmup) / xe_lr("coco-epochs", step, 512, warmup) == pytest.approx(
            (10_000 / warmup) ** 0.5)
    assert xe_lr("scaled-warmup", 300, 512, warmup) == vaswani_lr(300, 512, warmup)
    with pytest.raises(ValueError, match="expected one of coco-epochs, scaled-warmup"):
        xe_lr("constant", 1, 512, warmup)


def test_backbone_regions_come_from_its_own_segmentation():
    torch.manual_seed(0)
    backbone = Backbone(n_categories=42, n_rooms=8, width=8).eval()
    rgb = torch.randint(0, 256, (2, 64, 64, 3), dtype=torch.uint8)
    seg, room = backbone(rgb)
    assert seg.shape == (2, 42, 64, 64) and room.shape == (2, 8)
    feats, geom, pad = regions(backbone, rgb)
    assert feats.shape[:2] == geom.shape[:2] == pad.shape and feats.shape[2] == backbone.region_dim
    assert not pad[:, :16].any()  # the grid is always there
    real = ~pad
    assert torch.all((geom[real][:, :4] >= 0) & (geom[real][:, :4] <= 1))
    assert torch.all(geom[real][:, 2] > geom[real][:, 0]) and torch.all(geom[real][:, 3] > geom[real][:, 1])
    with torch.no_grad():
        labels = backbone.features(rgb)[2].argmax(1)
    assert int(real[0, 16:].sum()) == min(20, len(labels[0].unique()))


def test_vocabulary_round_trip():
    vocab = Vocabulary.from_captions(["a bed in a room", "two chairs"])
    ids = vocab.encode("a bed near two chairs", 12)
    assert ids[0] == BOS and ids[-1] == EOS
    assert vocab.decode(ids) == "a bed <unk> two chairs"
