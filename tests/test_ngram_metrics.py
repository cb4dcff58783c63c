"""CIDEr-D and BLEU agree with the COCO caption evaluation (pycocoevalcap) on the same tokens."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ex2_gym.metrics.ngrams import CiderD, bleu, cider_d

WORDS = ["a", "the", "chair", "bed", "table", "sofa", "in", "room", "two", "with", "on", "left", "white"]
sentence = st.lists(st.sampled_from(WORDS), min_size=1, max_size=12).map(" ".join)
corpus = st.lists(st.tuples(sentence, st.lists(sentence, min_size=1, max_size=5)), min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(corpus)
def test_cider_d_and_bleu_match_pycocoevalcap(data):
    from pycocoevalcap.bleu.bleu import Bleu  # a dev dependency: the reference implementation
    from pycocoevalcap.cider.cider import Cider

    cands = [c for c, _ in data]
    refs = [r for _, r in data]
    gts = {str(i): r for i, r in enumerate(refs)}
    res = {str(i): [c] for i, c in enumerate(cands)}
    theirs, per_image = Cider().compute_score(gts, res)
    mine, mine_per = cider_d(cands, refs)
    assert mine == pytest.approx(theirs, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(mine_per, per_image, rtol=1e-9, atol=1e-9)
    their_bleu, _ = Bleu(4).compute_score(gts, res, verbose=0)
    np.testing.assert_allclose(bleu(cands, refs), their_bleu, rtol=1e-9, atol=1e-12)


def test_frozen_document_frequencies_make_a_caption_score_independent_of_the_batch():
    train = [["a bed in a room", "a white bed"], ["a sofa and a table", "two chairs"]]
    scorer = CiderD(train)
    refs = ["a bed in the room", "a white bed on the left"]
    alone = scorer.score("a white bed", refs)
    assert alone == scorer.corpus(["a white bed", "a sofa"], [refs, ["a sofa"]])[1][0]
    assert scorer.score(refs[0], refs) > scorer.score("two chairs", refs) >= 0.0


def test_bleu_up_to_two_grams_by_hand():
    """BLEU-1 and -2 alone (``n_max=2``): candidate "a red chair" against "a red sofa" and "the
    red chair": unigrams 3 of 3 match (clipped by the best reference), bigrams 2 of 2 ("a red"
    from one reference, "red chair" from the other); lengths equal, so no brevity penalty."""
    b1, b2 = bleu(["a red chair"], [["a red sofa", "the red chair"]], n_max=2)
    assert b1 == pytest.approx(1.0) and b2 == pytest.approx(1.0)
    # "a chair" against "a red chair": unigrams 2/2, bigrams 0/1; brevity penalty exp(1 − 3/2)
    b1, b2 = bleu(["a chair"], [["a red chair"]], n_max=2)
    bp = math.exp(1 - 3 / 2)
    assert b1 == pytest.approx(bp) and b2 == pytest.approx(bp * math.sqrt(1e-15 / 1), rel=1e-3)


def test_a_caption_without_references_scores_zero():
    """An image with no reference captions gives CIDEr-D 0 (no mean over an empty set)."""
    assert CiderD([["a bed"]]).score("a bed", []) == 0.0
    assert CiderD([]).corpus([], []) == (0.0, [])


def test_cider_d_by_hand_with_the_coco_length_penalty():
    """Two images, references "a bed" and "a sofa" (N = 2; "a" is in both, so it weighs
    log 2 − log 2 = 0). Candidate "bed" for the first: its unigram vector (bed: log 2) matches
    the reference's exactly (cosine 1); it has no bigram. The length penalty counts bigrams, as
    the COCO code does: 0 against 1, exp(−1 / 2σ²) with σ = 6. Score 10 · 1 · penalty / 4."""
    scorer = CiderD([["a bed"], ["a sofa"]])
    assert scorer.score("bed", ["a bed"]) == pytest.approx(10 * math.exp(-1 / 72) / 4)
    assert scorer.score("a sofa", ["a sofa"]) == pytest.approx(10 * 2 / 4)  # n = 1 and 2 match; "a" weighs 0
