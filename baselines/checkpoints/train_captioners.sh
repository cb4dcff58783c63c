#!/usr/bin/env bash
# Reproduce the shipped captioners (seed 0): the house-captions dataset, the backbone, the
# regions, then the 1- and 2-layer Transformers (LAYERS="1 2 6" for Table II's by-layer rows,
# with the 3-layer one from its own commands below; LAYERS=3 remakes captioner-L3.pt).
# Every phase resumes when interrupted: run this script again. Steps and wall times are
# written into each export's manifest (captioner-L<layers>.json).
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
DATA=runs/captions/house-captions-v1.json.gz
[ -f "$DATA" ] || ex2-captions build -o "$DATA"
ex2-captions backbone --threads 1
ex2-captions regions --threads 1
# Each layer count under the schedule its shipped or published file was trained with: the
# paper's learning rate per epoch (--lr-schedule coco-epochs, the default) for 1, 2 and 6
# layers; the scaled warm-up (Eq. 3 with 1,077 warm-up steps: 3x the paper's learning rate per
# epoch) for the 3-layer file captioner-L3.pt, the first one trained (its row ex2+transformer-L3,
# published before the ablation showed that the schedule matters, was withdrawn when its weights
# were lost). Table II's 3-layer model is the one under coco-epochs, captioner-L3-coco-epochs:
# `ex2-captions train --layers 3 && ex2-captions export --layers 3 -o
# baselines/checkpoints/captioner-L3-coco-epochs.pt`. The scaled-warm-up 1- and
# 2-layer files are `git show 384895a:baselines/checkpoints/captioner-L1.pt` and
# `git show 69bbbbb:baselines/checkpoints/captioner-L2.pt` (rows ex2+transformer-L<N>-scaled-warmup).
# See baselines/checkpoints/README.md.
for layers in ${LAYERS:-1 2}; do
  schedule=coco-epochs
  case "$layers" in 3) schedule=scaled-warmup ;; esac
  ex2-captions train --layers "$layers" --threads 1 --lr-schedule "$schedule"
  ex2-captions export --layers "$layers" -o "baselines/checkpoints/captioner-L$layers.pt"
done
