#!/usr/bin/env bash
# Reproduce the shipped checkpoints (fixed seed 0), one after the other, each with the recipe and
# steps it shipped with (baselines/checkpoints/README.md). Each run resumes if interrupted: run
# this script again. Wall times are recorded in each checkpoint's .json.
set -euo pipefail
cd "$(dirname "$0")/../.."
V3=(--recipe v3 --steps 1000000 --seed 0 --threads 1 --checkpoint-every 40000)
ex2-train --agent ex2 --modality rgbd "${V3[@]}" --out runs/v3-ex2-rgbd --export baselines/checkpoints/ex2.pt
ex2-train --agent curiosity --modality rgbd "${V3[@]}" --out runs/v3-curiosity-rgbd \
  --export baselines/checkpoints/curiosity-rgbd.pt
for m in rgb depth; do  # still the first recipe's until their v3 runs (README, "In training") finish
  ex2-train --recipe v1 --agent curiosity --modality "$m" --steps 100000 --seed 0 --out "runs/curiosity-$m" \
    --export "baselines/checkpoints/curiosity-$m.pt"
done
