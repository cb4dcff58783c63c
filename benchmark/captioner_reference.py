"""The training-house statistics of the constant and noun-list captioners, written to
``baselines/captioners/reference.json``: a tool of the checkout, which writes into the
checkout's package folder (the installed library never does).

    python benchmark/captioner_reference.py

Recipe: in each of the 61 train houses, one uniform-random episode of 400 steps from a start
drawn with seed 0; at every 20th step the 128×128 view is captioned by the oracle and the
speaker categories covering ≥ 1 % of it are counted. The most common caption of the views that
show at least one such object (most views show none, and the most common caption overall
would then name no object at all) and the categories by how many views show them are frozen
into the file with this recipe.
"""

from __future__ import annotations

import collections
import json
import sys

import numpy as np

from baselines.captioners.phrases import REFERENCE_PATH

STEPS, PERIOD, SEED = 400, 20, 0


def derive() -> dict[str, object]:
    import gymnasium as gym

    import ex2_gym  # noqa: F401
    from baselines.captioners.oracle import OracleCaptioner
    from ex2_gym.captioning import View
    from ex2_gym.scenes import house_names
    from ex2_gym.taxonomy import MPCAT40, speaker_category_indices

    oracle = OracleCaptioner()
    speaker = list(speaker_category_indices())
    rng = np.random.default_rng(SEED)
    captions: collections.Counter[str] = collections.Counter()
    seen: collections.Counter[str] = collections.Counter()
    env = gym.make("ExploreExplain-v0", scene="train", width=128, height=128,
                   sensors=("rgb", "semantic", "instance"), max_episode_steps=None)
    views = 0
    for name in house_names("train"):
        obs, _ = env.reset(seed=int(rng.integers(2**31)), options={"scene": name})
        for t in range(1, STEPS + 1):
            obs, *_ = env.step(int(rng.integers(3)))
            if t % PERIOD:
                continue
            views += 1
            frac = np.bincount(obs["semantic"].ravel(), minlength=len(MPCAT40)) / obs["semantic"].size
            shown = [MPCAT40[c] for c in speaker if frac[c] >= 0.01]
            seen.update(shown)
            if shown:
                captions[oracle.caption(View(obs["rgb"], semantic=obs["semantic"], instance=obs["instance"]))] += 1
        print(f"{name}: {views} views", file=sys.stderr)
    return {
        "most_common_caption": captions.most_common(1)[0][0],
        "most_frequent_categories": [c for c, _ in seen.most_common()],
        "category_views": dict(seen.most_common()), "caption_counts": dict(captions.most_common(10)),
        "views": views, "views_with_objects": sum(captions.values()),
        "recipe": next(p for p in __doc__.split("\n\n") if p.startswith("Recipe:")).replace("\n", " "),
        "command": "python benchmark/captioner_reference.py",
    }


def main() -> int:
    doc = derive()
    REFERENCE_PATH.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {REFERENCE_PATH}: {doc['most_common_caption']!r}; {doc['most_frequent_categories'][:7]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
