"""``ex2-bench compare``: paired comparisons of runs, episode by episode.

    ex2-bench compare benchmark/results/frontier-test-216.json --against benchmark/results/random-test-216.json

Two runs of the same episode set start every episode from the same house, pose and seed, so
their per-episode scores pair up. The mean of the per-episode differences, with its 95 %
confidence interval (Student t over the episodes), says far more than two overlapping
intervals of the means: a difference whose interval excludes 0 is one the episode set
resolves. The table also gives in how many episodes the run scored higher.

Exploration surprisal is compared only between results of scoring version 3 or later (older
results have no such column, ``ex2_gym.evaluation.report``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Final

from ex2_gym.metrics.stats import mean_ci95

#: The measures compared, with the board's names and the scale they are shown at.
COMPARED: Final[tuple[tuple[str, str, float], ...]] = (
    ("area", "area seen (m²)", 1.0), ("objects", "objects seen (%)", 100.0),
    ("explore_surprisal", "exploration surprisal", 1.0), ("surprisal", "surprisal (paper's)", 1.0))


class CompareError(ValueError):
    """Two results that cannot be paired: names both files and why."""


def paired_difference(run: dict[str, Any], base: dict[str, Any], measure: str) -> dict[str, Any] | None:
    """``run − base`` on ``measure`` over the episodes both scored: ``mean``, ``ci95``, ``n`` and
    ``wins`` (episodes where the run scored higher); ``None`` when the measure is missing from
    either. Raises :class:`CompareError` when the runs are not of the same episode set."""
    for key in ("episode_set", "steps", "reference"):
        if run.get(key) != base.get(key):
            raise CompareError(f"{run.get('name')!r} and {base.get('name')!r} differ in {key!r} "
                               f"({run.get(key)!r} against {base.get(key)!r}): only runs of one episode set pair up")
    if measure == "explore_surprisal" and min(run.get("version", 1), base.get("version", 1)) < 3:
        return None
    theirs = {p["episode"]: p.get(measure) for p in base["per_episode"]}
    diffs = [p[measure] - theirs[p["episode"]] for p in run["per_episode"]
             if p.get(measure) is not None and theirs.get(p["episode"]) is not None]
    if not diffs:
        return None
    s = mean_ci95(diffs)
    return {"mean": s.mean, "ci95": s.ci95, "n": s.n, "wins": sum(d > 0 for d in diffs)}


def _cell(d: dict[str, Any] | None, scale: float) -> str:
    if d is None:
        return "–"
    ci = f" ± {d['ci95'] * scale:.2f}" if d["ci95"] is not None else ""
    return f"{d['mean'] * scale:+.2f}{ci} ({d['wins']}/{d['n']})"


def compare_table(runs: list[dict[str, Any]], bases: list[dict[str, Any]]) -> str:
    """A Markdown table: a row per (run, base) pair, the paired difference on each measure."""
    head = ("| run | against | " + " | ".join(f"Δ {label}" for _, label, _ in COMPARED) + " |\n|---|---|"
            + "---|" * len(COMPARED))
    rows = [head]
    for run in runs:
        for base in bases:
            if run is base or (run.get("name"), run.get("agent")) == (base.get("name"), base.get("agent")):
                continue  # a run against itself
            cells = [_cell(paired_difference(run, base, m), scale) for m, _, scale in COMPARED]
            rows.append(f"| {run['name']} | {base['name']} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _read(path: str) -> dict[str, Any]:
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as exc:
        raise CompareError(f"{path}: cannot read it ({exc.strerror}); pass a results.json of ex2-bench") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise CompareError(f"{path}: not valid JSON ({type(exc).__name__}); pass a results.json of ex2-bench") from None
    from ex2_gym.evaluation.report import RESULTS_FORMAT

    if not isinstance(doc, dict) or doc.get("format") != RESULTS_FORMAT or not isinstance(doc.get("per_episode"), list):
        raise CompareError(f"{path}: not an {RESULTS_FORMAT!r} file with 'per_episode'; pass a results.json of "
                           "ex2-bench or a file of benchmark/results/")
    fix = "; pass a results.json that ex2-bench wrote, or a file of benchmark/results/"
    if not isinstance(doc.get("name"), str) or isinstance(doc.get("version"), bool) or \
            not isinstance(doc.get("version"), int):
        raise CompareError(f"{path}: field 'name' must be a string and 'version' an integer (they are "
                           f"{doc.get('name')!r:.40} and {doc.get('version')!r:.40}){fix}")
    for k, p in enumerate(doc["per_episode"]):
        if not isinstance(p, dict) or not isinstance(p.get("episode"), str):
            raise CompareError(f"{path}: per_episode[{k}] is {p!r:.60}, not an episode's scores{fix}")
        bad = next((m for m, _, _ in COMPARED if m in p and p[m] is not None and (
            isinstance(p[m], bool) or not isinstance(p[m], (int, float)) or not math.isfinite(p[m]))), None)
        if bad is not None:
            raise CompareError(f"{path}: per_episode[{k}].{bad} is {p[bad]!r:.40}; expected a finite number "
                               f"or null{fix}")
    return doc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ex2-bench compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RESULTS.json", help="results files of the runs to compare")
    parser.add_argument("--against", action="append", required=True, metavar="RESULTS.json",
                        help="a run to compare each with (repeatable), e.g. the random agent's")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        runs = [_read(p) for p in args.runs]
        bases = [_read(p) for p in args.against]
        print("Paired by episode: mean difference ± 95 % interval (episodes where the run scored higher / "
              "episodes paired).\n")
        print(compare_table(runs, bases))
    except CompareError as exc:
        parser.exit(2, f"ex2-bench compare: error: {exc}\n")
    return 0
