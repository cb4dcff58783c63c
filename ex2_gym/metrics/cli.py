"""``ex2-score-captions``: score a file of speech records and print the paper's Table II row, and
Table III's (the house told about) for version-2 speech records."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ex2_gym.interrupts import one_line_interrupt
from ex2_gym.metrics.captions import CaptionScoring, coverage_key, score_episodes, summarise
from ex2_gym.metrics.house import TABLE_THREE, has_house, score_houses, summarise_houses
from ex2_gym.metrics.speech_records import RecordError, load_speech_records, scores_document, write_json
from ex2_gym.metrics.stats import Summary


def table_row(summary: dict[str, Summary], scoring: CaptionScoring, name: str = "") -> str:
    """A Markdown table in the layout of the paper's Table II: Cov>1/3/5/10%, Div (in %), Loq."""
    keys = [coverage_key(t) for t in scoring.thresholds] + ["div"]
    head = "| speaker | " + " | ".join(k.replace("cov", "Cov").replace("div", "Div") for k in keys) + " | Loq |"
    sep = "|---" * (len(keys) + 2) + "|"

    row = f"| {name} | " + " | ".join(_cell(summary[k]) for k in keys) + \
        f" | {_cell(summary['loquacity'], 1.0)} |"
    return "\n".join([head, sep, row])


def _cell(s: Summary, scale: float = 100.0) -> str:
    if s.mean is None:
        return "–"
    return f"{s.mean * scale:.1f}" + (f" ± {s.ci95 * scale:.1f}" if s.ci95 is not None else "")


@one_line_interrupt("ex2-score-captions", "nothing was written")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ex2-score-captions", description=__doc__)
    parser.add_argument("records", type=Path, help="speech records JSON (ex2-speech-records v1 or v2)")
    parser.add_argument("-o", "--out", type=Path, help="write the caption-scores JSON here")
    parser.add_argument("--categories", choices=("speaker", "all"), default="speaker",
                        help="c* from the 15 speaker categories (default) or every object category")
    parser.add_argument("--profit-threshold", type=float, default=None,
                        help="similarities below this give no profit (default: clip at 0)")
    parser.add_argument("--name", default="", help="row label in the printed table")
    args = parser.parse_args(argv)
    if args.profit_threshold is not None and not -1.0 <= args.profit_threshold <= 1.0:
        parser.error(f"--profit-threshold {args.profit_threshold}: expected a cosine in [-1, 1]")
    if args.out is not None and args.out.resolve() == args.records.resolve():
        parser.error(f"-o {str(args.out)!r} is the speech records being scored; write the scores to another file")
    from ex2_gym.paths import output_file_problem

    problem = output_file_problem(args.out) if args.out is not None else None
    if problem:
        parser.exit(2, f"{parser.prog}: error: {problem}\n")
    scoring = CaptionScoring() if args.categories == "speaker" else CaptionScoring.all_objects()
    if args.profit_threshold is not None:
        scoring = CaptionScoring(scoring.categories, scoring.thresholds, args.profit_threshold)
    try:
        episodes = load_speech_records(args.records)
    except RecordError as exc:
        parser.exit(2, f"ex2-score-captions: error: {exc}\n")
    scores = score_episodes(episodes, scoring)
    summary = summarise(scores, scoring)
    houses = score_houses(episodes) if has_house(episodes) else None
    house_summary = summarise_houses(houses) if houses is not None else None
    if args.out:
        write_json(scores_document(scores, summary, scoring, houses, house_summary), args.out)
    print(table_row(summary, scoring, args.name or args.records.stem))
    if house_summary is not None:
        print("\nTable III, the house told about (%):\n")
        print("| speaker | " + " | ".join(k.replace("_", " ") for k in TABLE_THREE) + " |\n"
              + "|---" * (len(TABLE_THREE) + 1) + "|\n"
              + f"| {args.name or args.records.stem} | "
              + " | ".join(_cell(house_summary[k]) for k in TABLE_THREE) + " |")
    skipped = {k: sum(s.skipped[k] for s in scores) for k in scores[0].skipped} if scores else {}
    print(f"\n{len(episodes)} episodes, {sum(s.loquacity for s in scores)} captions; "
          "captions without a category in view, left out of coverage: "
          + ", ".join(f"{k} {v}" for k, v in skipped.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
