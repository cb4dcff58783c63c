"""The docs' learning curve of a long training (issue 45): area seen and the paper's surprisal
on the run's val episodes (``ex2-train --eval-every``: its ``eval.csv``) against the PPO updates,
read against agents scored on the same episodes by the same engine (random, and the shipped
1M-step eX²).

    python benchmark/learning_curve.py                      # draws docs/curve-ex2-10k.png
    python benchmark/learning_curve.py --references         # first scores the reference agents again

The run's ``eval.csv`` is kept beside its export (``baselines/checkpoints/ex2-10k-eval.csv``);
the references' rows are in ``baselines/checkpoints/val-references.csv`` (same columns, plus
the agent), written by ``--references`` (about 20 s an agent on one core).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from baselines.train import Args
from baselines.train_eval import COLUMNS, evaluate_agent

ROOT = Path(__file__).resolve().parent.parent
CHECKPOINTS = ROOT / "baselines" / "checkpoints"
#: one PPO update per rollout of ``n_steps`` (128) in each of the ``n_envs`` (4) environments
STEPS_PER_UPDATE = Args().n_envs * Args().n_steps
#: the agents the curve is read against: (label, ex2-bench agent, its options)
REFERENCES = [("random", "baselines.random", {}),
              ("ex2.pt (1M steps)", "baselines.ex2", {"checkpoint": str(CHECKPOINTS / "ex2.pt")})]


def _rows(path: Path, needs: list[str]) -> list[dict[str, str]]:
    """The rows of the CSV file ``path``, which must have rows and the columns ``needs``."""
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SystemExit(f"learning_curve: cannot read {path} ({exc}); pass a run's eval.csv "
                         "(ex2-train --eval-every writes it)") from None
    missing = [c for c in needs if not rows or c not in rows[0]]
    if missing:
        raise SystemExit(f"learning_curve: {path} has {'no rows' if not rows else 'no column ' + ', '.join(missing)}; "
                         "pass a run's eval.csv (ex2-train --eval-every writes it) and its references")
    return rows


def score_references(path: Path, episodes: int) -> None:
    """Score each of :data:`REFERENCES` on the first ``episodes`` val episodes; write ``path``."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["agent"] + [c for c in COLUMNS if c not in ("steps", "wall_s")])
        writer.writeheader()
        for label, module, options in REFERENCES:
            row = evaluate_agent(module, options, episodes)
            writer.writerow({"agent": label} | {k: ("nan" if v is None else v) for k, v in row.items()})
            print(f"{label}: area {row['area_mean']:.1f} ± {row['area_ci95']:.1f} m², "
                  f"paper's surprisal {row['surprisal_mean']:.1f} ± {row['surprisal_ci95']:.1f}")


def draw(evals: Path, references: Path, out: Path, title: str, label: str) -> None:
    """Two panels, area seen and the paper's surprisal (Section IV-C) by PPO update, each a mean
    over the val episodes with its 95 % interval, the references as dashed lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _rows(evals, ["steps", "episodes", "area_mean", "area_ci95", "surprisal_mean", "surprisal_ci95"])
    refs = _rows(references, ["agent", "episodes", "area_mean", "surprisal_mean"])
    if {r["episodes"] for r in refs} != {rows[-1]["episodes"]}:
        raise SystemExit(f"learning_curve: {references} scores {sorted({r['episodes'] for r in refs})} episodes, "
                         f"{evals} {rows[-1]['episodes']}; rerun with --references --episodes {rows[-1]['episodes']}")
    updates = np.array([int(r["steps"]) / STEPS_PER_UPDATE for r in rows])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, key, measure in ((axes[0], "area", "area seen (m²)"), (axes[1], "surprisal", "paper's surprisal")):
        mean = np.array([float(r[f"{key}_mean"]) for r in rows])
        half = np.nan_to_num(np.array([float(r[f"{key}_ci95"]) for r in rows]))
        ax.plot(updates, mean, "o-", color="C0", label=label, markersize=3)
        ax.fill_between(updates, mean - half, mean + half, alpha=0.2, color="C0")
        for k, ref in enumerate(refs):
            value = float(ref[f"{key}_mean"])
            if not math.isnan(value):
                ax.axhline(value, linestyle="--", color=f"C{k + 1}", label=f"{ref['agent']}: {value:.1f}")
        ax.set_xlabel("PPO updates (4 environments x 128 steps each)")
        ax.set_title(f"val, {rows[-1]['episodes']} episodes: {measure}, 95 % CI")
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evals", type=Path, default=CHECKPOINTS / "ex2-10k-eval.csv", help="the run's eval.csv")
    parser.add_argument("--references-file", type=Path, default=CHECKPOINTS / "val-references.csv")
    parser.add_argument("--references", action="store_true", help="score the reference agents again first")
    parser.add_argument("--episodes", type=int, default=11, help="val episodes the references are scored on")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "curve-ex2-10k.png")
    parser.add_argument("--label", default="eX², v3, seed 0", help="the run's name in the legend")
    parser.add_argument("--title", default="eX² trained to the paper's 10,000 PPO updates (5.12M steps): "
                                           "val evaluations every 128k steps")
    args = parser.parse_args(argv)
    if args.references:
        score_references(args.references_file, args.episodes)
    draw(args.evals, args.references_file, args.out, args.title, args.label)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
