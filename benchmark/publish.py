"""Publish a replayed submission to the board, from the checkout: a tool of the repository, which
writes into the checkout (the installed library never does).

    ex2-bench score bench-runs/random-test-216.ex2sub --out bench-runs/score-random-test-216
    python benchmark/publish.py bench-runs/random-test-216.ex2sub bench-runs/score-random-test-216

The replay folder must be ``ex2-bench score``'s replay of that very file (its ``results.json``
records the file's SHA-256). Then ``ex2_gym.evaluation.report.publish`` copies the results into
``benchmark/results/``, the claims-free submission into ``benchmark/submissions/`` and the replay's
``report.html`` into ``docs/board/reports/``, and regenerates ``leaderboard.md`` and
``docs/board/index.html``; only complete replays of a shipped set are published, never over a
row with more episodes. Exit status 2 on anything else, with the reason; nothing is changed then.

    python benchmark/publish.py --withdraw ex2+my-agent-test-216 --why "its submission was lost"

takes a row off the board instead (``ex2_gym.evaluation.report.withdraw``): its results,
submission and report go, and ``leaderboard.md`` lists it, with the reason, under *Withdrawn rows*.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    from ex2_gym.evaluation.episodes import EpisodeSetError, load_episode_set
    from ex2_gym.evaluation.report import PublishRefusedError, publish
    from ex2_gym.evaluation.submission import Submission, SubmissionError, check_header, read_submission
    from ex2_gym.schema import parse_json, validate

    parser = argparse.ArgumentParser(prog="benchmark/publish.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("submission", type=Path, nargs="?", help="the submission file that was replayed (NAME.ex2sub)")
    parser.add_argument("replay", type=Path, nargs="?", help="its replay folder (ex2-bench score --out)")
    parser.add_argument("--checkout", type=Path, default=CHECKOUT, help="the ex2-gym checkout (default: this one)")
    parser.add_argument("--withdraw", metavar="ROW", help="take the row ROW (<name>-<set>, its results file's stem) "
                        "off the board instead, recording --why on it")
    parser.add_argument("--why", default="", help="with --withdraw: the reason, shown on the board")
    args = parser.parse_args(argv)

    def refuse(why: str) -> int:
        print(f"benchmark/publish.py: error: {why}; the board is unchanged", file=sys.stderr)
        return 2

    if args.withdraw is not None:
        if args.submission is not None:
            return refuse("--withdraw takes no submission or replay folder")
        return _withdraw(args.checkout, args.withdraw, args.why, refuse)
    if args.submission is None or args.replay is None:
        return refuse("give the submission and its replay folder (benchmark/publish.py SUB.ex2sub REPLAY_DIR), "
                      "or --withdraw ROW --why \"...\"")
    results_path = args.replay / "results.json"
    try:
        doc, sha = read_submission(args.submission)
        check_header(doc, str(args.submission))
        submitted = validate(Submission, doc, str(args.submission), SubmissionError, what="a submission")
        if not results_path.is_file():
            return refuse(f"{args.replay}: no results.json; replay the submission first: ex2-bench score "
                          f"{args.submission} --out {args.replay}")
        results = parse_json(results_path.read_bytes(), str(results_path), SubmissionError)
        verification = results.get("verification") if isinstance(results, dict) else None
        if not isinstance(verification, dict) or verification.get("method") != "replay" or \
                verification.get("submission_sha256") != sha:
            return refuse(f"{results_path} is not the replay of {args.submission} (SHA-256 {sha[:12]}); the board "
                          f"takes only replayed rows: ex2-bench score {args.submission} --out {args.replay}")
        set_doc, set_episodes = load_episode_set(submitted.episode_set.name)
        report = args.replay / "report.html"
        target = publish(args.checkout, results_path, results, set_doc, len(set_episodes), doc,
                         report if report.is_file() else None)
    except (SubmissionError, EpisodeSetError, PublishRefusedError) as exc:
        return refuse(str(exc))
    print(f"published {results['name']!r} on set {set_doc['name']!r}; updated {target}")
    return 0


def _withdraw(checkout: Path, row: str, why: str, refuse: Callable[[str], int]) -> int:
    import datetime

    from ex2_gym.evaluation.report import PublishRefusedError, withdraw

    try:
        target = withdraw(checkout, row, why, datetime.date.today().isoformat())
    except PublishRefusedError as exc:
        return refuse(str(exc))
    print(f"withdrew {row!r} from the board; updated {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
