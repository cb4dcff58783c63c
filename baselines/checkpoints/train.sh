#!/usr/bin/env bash
# Reproduce the shipped checkpoints (fixed seed 0), one after the other, each with the recipe and
# steps it shipped with (baselines/checkpoints/README.md). Each run resumes if interrupted: run
# this script again. Wall times are recorded in each checkpoint's .json.
set -euo pipefail
cd "$(dirname "$0")/../.."
V3=(--recipe v3 --steps 1000000 --seed 0 --threads 1 --checkpoint-every 40000)
ex2-train --agent ex2 --modality rgbd "${V3[@]}" --out runs/v3-ex2-rgbd --export baselines/checkpoints/ex2.pt
for m in rgbd rgb depth; do
  ex2-train --agent curiosity --modality "$m" "${V3[@]}" --out "runs/v3-curiosity-$m" \
    --export "baselines/checkpoints/curiosity-$m.pt"
done
# issue 28: the stack's sanity check (eX²'s network and PPO settings on the coverage reward), and the
# named novelty variant (eX² plus an episodic count bonus b / sqrt(n), b = 0.02; never reported as eX²)
ex2-train --agent coverage --modality rgbd "${V3[@]}" --out runs/v3-coverage-rgbd --export baselines/checkpoints/coverage.pt
ex2-train --agent ex2 --modality rgbd "${V3[@]}" --curiosity-options novelty_bonus=0.02 --out runs/v3-ex2-novelty-rgbd \
  --export baselines/checkpoints/ex2-novelty.pt
# issue 45: eX² at the paper's budget, 10,000 PPO updates of 4 envs x 128 steps (5.12M steps),
# evaluated on val every 128k steps (eval.csv and the curve); about 9 hours on one core
ex2-train --agent ex2 --modality rgbd --recipe v3 --steps 5120000 --seed 0 --threads 1 --checkpoint-every 40000 \
  --eval-every 128000 --out runs/v3-ex2-10k --export baselines/checkpoints/ex2-10k.pt
# issue 45: the 10k-update agent moves unlike the 1M one (fewer forward steps, more turns back), so
# curiosity without the penalty (RGB-D) is trained to the same budget, to keep the paper's pair
ex2-train --agent curiosity --modality rgbd --recipe v3 --steps 5120000 --seed 0 --threads 1 --checkpoint-every 40000 \
  --eval-every 128000 --out runs/v3-curiosity-rgbd-10k --export baselines/checkpoints/curiosity-rgbd-10k.pt
