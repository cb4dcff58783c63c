"""Publish a submission to the board, from the checkout: a tool of the repository, which
writes into the checkout (the installed library never does).

    python benchmark/publish.py bench-runs/random-test-216.ex2sub --workers 2

replays the submission itself (``ex2-bench score`` into a fresh folder: no folder or records
handed to it are trusted, and nothing is resumed) and publishes the replay: then
``ex2_gym.evaluation.board.publish`` copies the results into ``benchmark/results/``, the
claims-free submission into ``benchmark/submissions/`` and the replay's ``report.html`` into
``docs/board/reports/``, and regenerates ``leaderboard.md`` and ``docs/board/index.html``; only
complete replays of a shipped set are published, never over a row with more episodes. The replay
folder is a temporary one, or ``--out DIR`` (a new or empty folder) to keep it. Exit status 2 on
anything else, with the reason; nothing is changed then.

    python benchmark/publish.py --withdraw ex2+my-agent-test-216 --why "its submission was lost"

takes a row off the board instead (``ex2_gym.evaluation.board.withdraw``): its results,
submission and report go, and ``leaderboard.md`` lists it, with the reason, under *Withdrawn rows*.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    from ex2_gym.evaluation.board import PublishRefusedError, check_board, publish
    from ex2_gym.evaluation.episodes import EpisodeSetError, load_episode_set
    from ex2_gym.evaluation.submission import Submission, SubmissionError, check_header, read_submission
    from ex2_gym.schema import validate

    parser = argparse.ArgumentParser(prog="benchmark/publish.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("submission", type=Path, nargs="?", help="the submission file (NAME.ex2sub), replayed here")
    parser.add_argument("stale", nargs="?", help=argparse.SUPPRESS)  # the replay folder it once took
    parser.add_argument("--workers", type=int, default=1, help="replay worker processes (ex2-bench score --workers)")
    parser.add_argument("--batch", type=int, default=8, help="episodes replayed in lockstep per worker")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the replay in this new or empty folder (default: a temporary one)")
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
            return refuse("--withdraw takes no submission")
        return _withdraw(args.checkout, args.withdraw, args.why, refuse)
    if args.submission is None:
        return refuse("give the submission (benchmark/publish.py SUB.ex2sub), or --withdraw ROW --why \"...\"")
    if args.stale is not None:
        return refuse(f"{args.stale!r}: publish.py takes no replay folder (a folder can be written by hand); it "
                      f"replays the submission itself: python benchmark/publish.py {args.submission}")
    if args.out is not None and args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        return refuse(f"--out {str(args.out)!r} is not a new or empty folder (publishing never resumes a replay "
                      "from records it did not write); pass a new folder, or leave --out out")
    try:
        doc, sha = read_submission(args.submission)
        check_header(doc, str(args.submission))
        submitted = validate(Submission, doc, str(args.submission), SubmissionError, what="a submission")
        set_doc, set_episodes = load_episode_set(submitted.episode_set.name)
        if len(doc["episodes"]) != len(set_episodes):
            raise PublishRefusedError(f"{args.submission} holds {len(doc['episodes'])} of the {len(set_episodes)} "
                                      f"episodes of {set_doc['name']!r}; only complete runs are published")
        check_board(args.checkout)  # both before a replay of half an hour
    except (SubmissionError, EpisodeSetError, PublishRefusedError) as exc:
        return refuse(str(exc))
    with tempfile.TemporaryDirectory(prefix="ex2-publish-") as tmp:
        out = args.out or Path(tmp) / "replay"
        code = _replay(args.submission, out, args.workers, args.batch)
        if code != 0:
            return refuse(f"the replay of {args.submission} failed (ex2-bench score exit status {code}; its message "
                          "is above)")
        try:
            results, target = _publish_replay(args.checkout, out, sha, set_doc, len(set_episodes), doc, publish)
        except (SubmissionError, PublishRefusedError) as exc:
            return refuse(str(exc))
    print(f"published {results['name']!r} on set {set_doc['name']!r} from its replay; updated {target}")
    return 0


def _replay(submission: Path, out: Path, workers: int, batch: int) -> int:
    """``ex2-bench score SUBMISSION --out OUT``'s exit status (it prints its own messages)."""
    from ex2_gym.evaluation.scoring import score_main

    try:
        return score_main([str(submission), "--out", str(out), "--workers", str(workers), "--batch", str(batch)])
    except SystemExit as exc:  # a usage error: argparse exits
        return exc.code if isinstance(exc.code, int) else 2


def _publish_replay(checkout: Path, out: Path, sha: str, set_doc: dict, set_size: int, doc: dict,
                    publish: Callable[..., Path]) -> tuple[dict, Path]:
    """Publish the replay this command just wrote into ``out`` (checked once more: it is the
    replay of the file with SHA-256 ``sha``, with nothing resumed)."""
    from ex2_gym.evaluation.board import PublishRefusedError
    from ex2_gym.evaluation.submission import SubmissionError
    from ex2_gym.schema import parse_json

    results_path = out / "results.json"
    results = parse_json(results_path.read_bytes(), str(results_path), SubmissionError)
    v = results.get("verification") if isinstance(results, dict) else None
    if not isinstance(v, dict) or v.get("method") != "replay" or v.get("submission_sha256") != sha or \
            v.get("resumed_episodes"):
        raise PublishRefusedError(f"{results_path} is not a whole fresh replay of the submission (SHA-256 {sha[:12]})")
    report = out / "report.html"
    return results, publish(checkout, results_path, results, set_doc, set_size, doc,
                            report if report.is_file() else None)


def _withdraw(checkout: Path, row: str, why: str, refuse: Callable[[str], int]) -> int:
    import datetime

    from ex2_gym.evaluation.board import PublishRefusedError, withdraw

    try:
        target = withdraw(checkout, row, why, datetime.date.today().isoformat())
    except PublishRefusedError as exc:
        return refuse(str(exc))
    print(f"withdrew {row!r} from the board; updated {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
