#!/usr/bin/env bash
# Rebuild the leaderboard from replays: every Table I row on the shipped set test-216 (12 start
# poses in each of the 18 test houses), each run packed into a submission, which
# benchmark/publish.py replays afresh and publishes from its replay (rows marked `replayed`);
# then Table II: the shipped eX² agent with each reference captioner and each shipped Transformer captioner
# (baselines/checkpoints/captioner-L<N>.pt, row ex2+transformer-L<N>; an ablation
# captioner-L<N>-<what differs>.pt, row ex2+transformer-L<N>-<what differs>). Every step resumes when
# the script is run again (a row's run resumes; its replay starts afresh).
#   WORKERS=2 SET=test-216 benchmark/make_board.sh
#   ROWS="random spin" benchmark/make_board.sh    # only these rows (names as below)
#   BATCH=8 ROWS=coverage benchmark/make_board.sh  # a policy's episodes in lockstep, run and replay (same records)
#   REPLAY="ex2+oracle" benchmark/make_board.sh    # replay these rows' committed submissions again and publish
#                                                  # (new columns for an old row, without running its agent)
set -euo pipefail
cd "$(dirname "$0")/.."
SET=${SET:-test-216}
WORKERS=${WORKERS:-2}
ROWS=${ROWS:-}
BATCH=${BATCH:-}
replay() {  # replay NAME: its committed submission replayed by this checkout and published
  local sub="benchmark/submissions/$1-$SET.ex2sub"
  cp "$sub" "bench-runs/$1-$SET.ex2sub"
  python benchmark/publish.py "bench-runs/$1-$SET.ex2sub" --workers "$WORKERS" ${BATCH:+--batch "$BATCH"}
}
if [ -n "${REPLAY:-}" ]; then
  mkdir -p bench-runs
  for name in $REPLAY; do replay "$name"; done
  exit 0
fi
row() {  # row NAME ex2-bench-arguments...
  local name=$1; shift
  if [ -n "$ROWS" ] && [[ " $ROWS " != *" $name "* ]]; then return 0; fi
  ex2-bench "$@" --split "$SET" --workers "$WORKERS" ${BATCH:+--batch "$BATCH"} --name "$name" --out "bench-runs/$name-$SET"
  ex2-bench submit "bench-runs/$name-$SET" -o "bench-runs/$name-$SET.ex2sub"
  python benchmark/publish.py "bench-runs/$name-$SET.ex2sub" --workers "$WORKERS" ${BATCH:+--batch "$BATCH"}
}
row random --agent baselines.random
for control in spin alternate edge_jitter bump circle; do
  row "$control" --agent "baselines.controls:$control"
done
row frontier --agent baselines.frontier
for m in rgb depth rgbd; do
  row "curiosity-$m" --agent baselines.curiosity --agent-option "modality=$m"
done
row coverage --agent baselines.coverage
row ex2 --agent baselines.ex2
# eX² at the paper's 10,000 PPO updates (issue 45: 5.12M steps with 4 envs), beside the 1M-step row
row ex2-10k --agent baselines.ex2 --agent-option checkpoint=baselines/checkpoints/ex2-10k.pt
# a named variant beyond the paper (an episodic novelty bonus), never reported as eX²
row ex2-novelty --agent baselines.ex2 --agent-option checkpoint=baselines/checkpoints/ex2-novelty.pt
for cap in oracle constant noun_list; do
  row "ex2+$cap" --agent baselines.ex2 --captioner "baselines.captioners.$cap"
done
for weights in baselines/checkpoints/captioner-L*.pt; do
  [ -e "$weights" ] || continue
  tag=${weights##*captioner-L}; tag=${tag%.pt}  # 3, or 3-coco-epochs for an ablation (its own file)
  if [[ "$tag" =~ ^[0-9]+$ ]]; then option="layers=$tag"; else option="checkpoint=$weights"; fi
  row "ex2+transformer-L$tag" --agent baselines.ex2 --captioner baselines.captioners.transformer \
    --captioner-option "$option"
done
# Table III, the explore-and-explain track (issue 42): agents that explore, each with the shipped
# 2-layer Transformer; the frontier planner with the oracle (the captioner's upper bound) and
# with the noun-list and constant captioners; and the control that never leaves its start.
# (eX² itself with the Transformer is the row ex2+transformer-L2 above.)
TRANSFORMER=(--captioner baselines.captioners.transformer --captioner-option layers=2)
row "frontier+transformer-L2" --agent baselines.frontier "${TRANSFORMER[@]}"
row "edge_jitter+transformer-L2" --agent baselines.controls:edge_jitter "${TRANSFORMER[@]}"
row "random+transformer-L2" --agent baselines.random "${TRANSFORMER[@]}"
row "coverage+transformer-L2" --agent baselines.coverage "${TRANSFORMER[@]}"
row "ex2-novelty+transformer-L2" --agent baselines.ex2 --agent-option checkpoint=baselines/checkpoints/ex2-novelty.pt \
  "${TRANSFORMER[@]}"
for cap in oracle noun_list constant; do
  row "frontier+$cap" --agent baselines.frontier --captioner "baselines.captioners.$cap"
done
# The noisy track (issue 46): the exploration field's noisy setting (ex2_gym.sim.noise, the LoCoBot
# actuation, depth and pose noise), a track of its own, never ranked against the rows above.
NOISE=(--noise locobot)
row random-noisy --agent baselines.random "${NOISE[@]}"
row bump-noisy --agent baselines.controls:bump "${NOISE[@]}"
row frontier-noisy --agent baselines.frontier "${NOISE[@]}"
# the planner with the map-reset recovery (baselines/frontier.py: recovery), for drift's false walls
row frontier-reset-noisy --agent baselines.frontier --agent-option recovery=reset "${NOISE[@]}"
row coverage-noisy --agent baselines.coverage "${NOISE[@]}"
row ex2-noisy --agent baselines.ex2 "${NOISE[@]}"
