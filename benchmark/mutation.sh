#!/usr/bin/env bash
# Mutation testing as the measure of the suite (issue 43), not part of .ci/run: mutmut mutates
# the scorers ([tool.mutmut] only_mutate in pyproject.toml: ex2_gym/metrics/,
# evaluation/scoring.py, compare.py, submission.py and the speaker) one change at a time and
# runs the tests that reach the changed function (pytest_add_cli_args_test_selection); a mutant
# that no test fails "survived". Then it prints the tally, a table of each module's mutants
# (checked, killed, the score of those checked: docs/development.md records it) and the mutation
# score (killed over killed + survived + timeouts; mutants no test reaches count as survived).
#   benchmark/mutation.sh                                  # every named module (hours; JOBS=2)
#   MUTANTS="ex2_gym.metrics.stats*" benchmark/mutation.sh # only these mutants (mutmut's names)
#   mutmut show NAME; mutmut browse                        # a survivor, and all of them
# mutmut keeps its state in mutants/ (git-ignored): a run resumes; rm -rf mutants/ starts afresh.
# Each run ends by packing its verdicts (mutants/**/*.meta and mutmut-stats.json, 0.1 MB gzipped) into
# benchmark/mutation-state.tar.gz, committed: the record behind docs/development.md's figures,
# and what a fresh machine resumes from (with no mutants/, the run unpacks it first; mutmut then
# keeps each verdict whose function and tests are unchanged, and re-tests the rest).
# Subprocess tests never see a mutant (they import the installed package), so only in-process
# tests kill mutants; that is why the selection leaves test_bad_input's command runs out.
set -euo pipefail
cd "$(dirname "$0")/.."
python -c "import mutmut" 2>/dev/null || pip install "mutmut==3.10.0"
STATE=benchmark/mutation-state.tar.gz
if [ ! -d mutants ] && [ -f "$STATE" ]; then
  mkdir mutants && tar -xzf "$STATE" -C mutants && echo "resuming from the verdicts in $STATE"
fi
# shellcheck disable=SC2086
OMP_NUM_THREADS=1 mutmut run --max-children "${JOBS:-2}" ${MUTANTS:-} || true
if [ -d mutants ]; then  # mutmut may stop before making it; then the committed verdicts stay as they are
  (cd mutants && find . \( -name '*.meta' -o -name mutmut-stats.json \) | LC_ALL=C sort |
    tar --owner=0 --group=0 --mtime=@0 -cf - -T - | gzip -n -9) > "$STATE.tmp" && mv "$STATE.tmp" "$STATE"
fi
mutmut export-cicd-stats >/dev/null
python - <<'PY'
import json
from collections import Counter
from pathlib import Path

stats = json.loads(Path("mutants/mutmut-cicd-stats.json").read_text())
print(json.dumps(stats, indent=1))
killed = stats.get("killed", 0)
survived = stats.get("survived", 0) + stats.get("no_tests", 0) + stats.get("timeout", 0) + stats.get("suspicious", 0)
total = killed + survived
# by module, from mutmut's state (exit code 1: killed; None: not checked yet; any other: not killed)
print("| module | mutants | checked | killed | not killed | score of those checked |\n|---|---|---|---|---|---|")
for meta in sorted(Path("mutants/ex2_gym").rglob("*.meta")):
    codes = Counter(json.loads(meta.read_text())["exit_code_by_key"].values())
    n, k, checked = sum(codes.values()), codes.get(1, 0), sum(codes.values()) - codes.get(None, 0)
    if n:
        print(f"| `{meta.relative_to('mutants/ex2_gym').with_suffix('')}` | {n} | {checked} | {k} | {checked - k} | "
              f"{100 * k / max(checked, 1):.1f} % |")
print(f"mutation score: {killed} of {total} killed ({100 * killed / max(total, 1):.1f} %); "
      f"{stats.get('total', 0) - total} not checked yet")
PY
