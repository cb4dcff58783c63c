#!/usr/bin/env bash
# Carry the long trainings from one machine to the next. A session may start on a fresh machine,
# where runs/ (git-ignored) is empty, so at the end of a session `save` copies the resumable
# state of each training in progress into baselines/checkpoints/in-training/ (committed), and at
# the start of the next `restore` copies it back into runs/; rerunning the same training command
# then resumes where it stopped. Files that the trainings recompute (the captioner's regions.pt)
# are left out, and so is a finished backbone's training checkpoint (its backbone.pt is what
# the later phases read), and so is a captioner whose result is kept (captioner-L<N>: the
# baselines/checkpoints/captioner-L<N>.pt or an ablation's captioner-L<N>-<what>.pt, when that
# export's manifest names the run's --lr-schedule and the export is committed, or, for a
# git-ignored export such as the 3- and 6-layer models', when its board row
# ex2+transformer-L<N>[-<what>] is published, its captions in benchmark/submissions/; a run
# under another schedule, or whose git-ignored export has no row yet, keeps travelling, since a
# fresh machine has neither the export nor the run), and so is a file over MAX_BYTES. A captioner's checkpoint over PACK_BYTES (in the middle of a phase it holds Adam's
# moments, 540 MB for 6 layers) travels packed instead, and its training resumes from that
# (baselines/captioners/training.py: pack_checkpoint); so does a policy run's checkpoint/, always
# (ex2-train pack: baselines/train.py), without its evals/ snapshots. A finished policy training
# leaves RUNS when its export is shipped. A run folder already in runs/ is never overwritten
# by `restore`.
#   baselines/checkpoints/in_training.sh save [RUN...]|restore|list    (save: all of RUNS, or the named)
#   IN_TRAINING_RUNS="v4-ex2-rgbd captions" baselines/checkpoints/in_training.sh save   (another set of runs)
set -euo pipefail
cd "$(dirname "$0")/../.."
KEEP=baselines/checkpoints/in-training
MAX_BYTES=${MAX_BYTES:-200000000}  # a submission carries at most 256 MiB of diffs, binaries base85-encoded (x1.25)
# a file replaced in a later submission counts twice (old and new: x2.5), so a captioner's state
# over PACK_BYTES travels packed (ex2-captions pack: float16 weights, no Adam moments; 90 MB for 6 layers)
PACK_BYTES=${PACK_BYTES:-100000000}
# the trainings in progress (IN_TRAINING_RUNS="a b" overrides): the captioners' folder and curiosity
# RGB-D at the paper's 10,000 updates (issue 45; a policy run's checkpoint travels packed by
# ex2-train pack); finished and shipped: v3-coverage-rgbd
# (coverage.pt), v3-ex2-novelty-rgbd (ex2-novelty.pt), v3-ex2-rgbd, v3-curiosity-rgbd, v3-curiosity-rgb,
# v3-curiosity-depth (ex2.pt, curiosity-<modality>.pt), v3-ex2-10k (ex2-10k.pt, issue 45)
read -ra RUNS <<< "${IN_TRAINING_RUNS:-captions v3-curiosity-rgbd-10k}"
exported() {  # exported RUN_DIR N: the run's result is kept (header): an export beside it
  # (captioner-L<N>.pt, or an ablation's captioner-L<N>-<what>.pt) whose manifest names the run's
  # own schedule, committed, or git-ignored with its board row published
  python - "$1/run.json" baselines/checkpoints/captioner-L"$2".json baselines/checkpoints/captioner-L"$2"-*.json <<'PY'
import glob, json, os, subprocess, sys
try:
    run = json.load(open(sys.argv[1]))["args"].get("lr_schedule")
except (OSError, ValueError, KeyError, TypeError, AttributeError):
    sys.exit(1)  # unsure: carry the run
def committed(path):
    return subprocess.run(["git", "ls-files", "--error-unmatch", path], capture_output=True).returncode == 0
def published(row):
    for results in glob.glob("benchmark/results/*.json"):
        try:
            doc = json.load(open(results))
            sub = os.path.join("benchmark/submissions", os.path.basename(results)[: -len(".json")] + ".ex2sub")
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and doc.get("name") == row and os.path.isfile(sub):
            return True
    return False
for manifest in sys.argv[2:]:
    try:
        shipped = json.load(open(manifest))["training"].get("lr_schedule")
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        continue  # unreadable: not this run's export
    weights = manifest[: -len(".json")] + ".pt"
    row = "ex2+transformer-" + os.path.basename(weights)[len("captioner-"): -len(".pt")]
    if shipped == run and os.path.isfile(weights) and (committed(weights) or published(row)):
        sys.exit(0)
sys.exit(1)
PY
}
copy() {  # copy FROM TO: the folder's files, less what is recomputed or half-written
  mkdir -p "$2"
  (cd "$1" && find . -type f ! -name regions.pt ! -path '*.tmp*' ! -path '*/checkpoint.old/*' ! -path './tb/*' -print0) |
    while IFS= read -r -d '' f; do
      case "$f" in
        ./evals/*) continue ;;  # a policy run's evaluated snapshots (7 MB each) stay here; its eval.csv travels
        ./quality-*.json) continue ;;  # held-out evaluations (ex2-captions evaluate): kept in benchmark/captioners/
        ./checkpoint/curiosity.pt) continue ;;  # packed with ppo.pt, below
        ./checkpoint/ppo.pt)  # a policy run's state: float16, no Adam moments, no φ (ex2-train pack; 6.4 MB for eX²)
          if ! ex2-train pack "$1/checkpoint" "$2/checkpoint" >&2; then
            echo "in_training.sh: left out $1/checkpoint: it could not be packed (above)" >&2
          fi
          continue ;;
        ./backbone/checkpoint.pt) [ -f "$1/backbone/backbone.pt" ] && continue ;;
        ./captioner-L*/*) layers=${f#./captioner-L}; exported "$1/captioner-L${layers%%/*}" "${layers%%/*}" && continue ;;
      esac
      mkdir -p "$2/$(dirname "$f")"
      size=$(stat -c %s "$1/$f")
      if [[ "$f" == ./captioner-L*/checkpoint.pt && "$size" -gt "$PACK_BYTES" ]]; then
        # float16 weights without Adam's moments; the training re-estimates them when it resumes
        if ! ex2-captions pack "$1/$f" -o "$2/$f" >&2; then
          echo "in_training.sh: left out $1/${f#./}: it could not be packed (above)" >&2
        elif [ "$(stat -c %s "$2/$f")" -gt "$MAX_BYTES" ]; then
          rm -f "$2/$f"; echo "in_training.sh: left out $1/${f#./}: over MAX_BYTES=$MAX_BYTES even packed" >&2
        fi
        continue
      fi
      if [ "$size" -gt "$MAX_BYTES" ]; then  # it would not fit in one submission
        echo "in_training.sh: left out $1/${f#./} ($size bytes, over MAX_BYTES=$MAX_BYTES):" \
          "it cannot travel; finish its training on this machine" >&2
        continue
      fi
      cp -p "$1/$f" "$2/$f"
    done
}
case "${1:-}" in
  save)
    shift; picked=("$@"); [ ${#picked[@]} -gt 0 ] || picked=("${RUNS[@]}")
    for r in "${picked[@]}"; do
      [[ " ${RUNS[*]} " == *" $r "* ]] || { echo "in_training.sh save: $r is not one of: ${RUNS[*]}" >&2; exit 2; }
      if [ -d "runs/$r" ]; then rm -rf "${KEEP:?}/$r"; copy "runs/$r" "$KEEP/$r"; echo "saved runs/$r -> $KEEP/$r"; fi
    done ;;
  restore)
    for r in "${RUNS[@]}"; do
      if [ -d "$KEEP/$r" ]; then
        if [ -e "runs/$r" ]; then echo "kept runs/$r (already here; not overwritten)"
        else copy "$KEEP/$r" "runs/$r"; echo "restored $KEEP/$r -> runs/$r"; fi
      fi
    done ;;
  list) for r in "${RUNS[@]}"; do [ -d "$KEEP/$r" ] && du -sh "$KEEP/$r"; done; true ;;
  *) echo "usage: $0 save [RUN...]|restore|list" >&2; exit 2 ;;
esac
