"""Rewrite the shipped episode sets (``ex2_gym/evaluation/sets/``) from the checkout: a tool of the
repository, which writes into the checkout's package folder (the installed library never does).

    python benchmark/shipped_sets.py

Deterministic: a standard set is drawn when its file is missing, otherwise its episodes are kept
and re-checksummed (a version-1 file becomes version 2 after its own checksum is verified);
derived sets (``test-216``) are cut from them.
"""

from __future__ import annotations

import json

from ex2_gym.evaluation.episodes import (
    DERIVED_SETS,
    SETS_DIR,
    STANDARD_SETS,
    check_episode_set,
    derive_set,
    draw_episode_set,
    finish_set,
)


def main() -> None:
    SETS_DIR.mkdir(parents=True, exist_ok=True)
    docs = {}
    for name, (split, per_house, houses, seed) in STANDARD_SETS.items():
        path = SETS_DIR / f"{name}.json"
        if path.exists():
            old = json.loads(path.read_text())
            check_episode_set(old, str(path))
            body = {k: v for k, v in old.items() if k not in ("format", "version", "checksum")}
            doc = finish_set(body)
        else:
            doc = draw_episode_set(name, split, per_house, houses, seed)
        docs[name] = doc
    for name, (parent, per_house) in DERIVED_SETS.items():
        docs[name] = derive_set(name, docs[parent], per_house)
    for name, doc in docs.items():
        (SETS_DIR / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n")
        print(f"{name}: {len(doc['episodes'])} episodes, checksum {doc['checksum'][:12]}")


if __name__ == "__main__":
    main()
