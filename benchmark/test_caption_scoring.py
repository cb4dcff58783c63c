"""Benchmark of issue #3: scoring 10,000 captions (spaCy nouns, GloVe, Hungarian assignment).

    python -m pytest benchmark/test_caption_scoring.py --benchmark-only
"""

from __future__ import annotations

import numpy as np

from ex2_gym.metrics.captions import Caption, EpisodeSpeech, score_episodes, summarise
from ex2_gym.metrics.language import WordVectors, spacy_pipeline
from ex2_gym.taxonomy import SPEAKER_CATEGORIES

ROOMS = ["bedroom", "kitchen", "living room", "bathroom", "hallway", "office", "dining room"]
OBJECTS = ["bed", "chair", "table", "couch", "sofa", "lamp", "picture", "painting", "cabinet",
           "pillow", "plant", "sink", "toilet", "stool", "towel", "television", "bathtub",
           "dresser", "desk", "shelf", "window", "door", "rug", "mirror"]
ADJ = ["large", "small", "white", "wooden", "brown", "blue", "modern", "old", "red", "round"]
TEMPLATES = [
    "a {room} with a {adj} {o1} and a {o2}",
    "there is a {o1} next to the {o2}",
    "a {adj} {o1} in front of a {o2} and {n} {o3}s",
    "a view of a {room} with a {o1}",
    "the {o1} is near a {adj} {o2} in the {room}",
]


def make_episodes(n_captions: int = 10_000, per_episode: int = 50, seed: int = 0) -> list[EpisodeSpeech]:
    rng = np.random.default_rng(seed)
    episodes = []
    for e in range(n_captions // per_episode):
        caps = []
        for k in range(per_episode):
            o = rng.choice(OBJECTS, 3, replace=False)
            text = str(rng.choice(TEMPLATES)).format(
                room=rng.choice(ROOMS), adj=rng.choice(ADJ), o1=o[0], o2=o[1], o3=o[2],
                n=rng.choice(["two", "three", "some"]))
            cats = rng.choice(SPEAKER_CATEGORIES, int(rng.integers(1, 6)), replace=False)
            fr = rng.dirichlet(np.ones(len(cats))) * rng.uniform(0.05, 0.6)
            caps.append(Caption(k * 20, text, {str(c): float(f) for c, f in zip(cats, fr)}))
        episodes.append(EpisodeSpeech(f"bench/{e:03d}", tuple(caps)))
    return episodes


def _cold_score(episodes: list[EpisodeSpeech]) -> None:
    spacy_pipeline.cache_clear()
    WordVectors.glove.cache_clear()
    summarise(score_episodes(episodes))


def test_score_10000_captions_cold(benchmark):
    """Everything included: loading spaCy and GloVe, parsing, assignment, summary."""
    episodes = make_episodes()
    benchmark.pedantic(_cold_score, args=(episodes,), rounds=3, warmup_rounds=0)


def test_score_10000_captions_warm(benchmark):
    """Pipeline and vectors already loaded (the steady state of a scoring service)."""
    episodes = make_episodes()
    vec = WordVectors.glove()
    spacy_pipeline()
    benchmark.pedantic(lambda: summarise(score_episodes(episodes, vectors=vec)), rounds=3)
