"""Recompute the shipped speaker scale (``ex2_gym/metrics/reference/speaker-scale-v1.json``) from
a random-agent run on ``val``: a tool of the checkout, which writes into the checkout's package
folder (the installed library never does).

    ex2-bench --agent baselines.random --split val --out bench-runs/random-val
    python benchmark/speaker_scale.py bench-runs/random-val
"""

from __future__ import annotations

import sys
from pathlib import Path

from ex2_gym.evaluation.records import read_record
from ex2_gym.speaker import SCALE_PATH, calibrate, write_scale


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python benchmark/speaker_scale.py RUN_FOLDER (an ex2-bench run of baselines.random on val)",
              file=sys.stderr)
        return 2
    records = [read_record(p) for p in sorted(Path(args[0], "records").glob("*.json"))]
    if not records or any(r["agent"]["spec"] != "baselines.random" for r in records):
        print(f"{args[0]}: expected the records of an ex2-bench run of baselines.random", file=sys.stderr)
        return 2
    doc = calibrate(records)
    print(f"wrote {write_scale(doc, SCALE_PATH)}: factor {doc['factor']:.6f} from {doc['decisions']} decisions")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
