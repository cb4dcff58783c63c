"""``ex2-bench submit`` and ``ex2-bench score``: leaderboard submissions, packed and replayed.

    ex2-bench submit bench-runs/random-mini -o random-mini.ex2sub
    ex2-bench score random-mini.ex2sub --workers 2

``submit`` packs a finished run (its records) into one file (``ex2_gym.evaluation.submission``).
``score`` checks the file, replays every episode from the stored scene, start pose and seed
with the submitted actions, scores the replay exactly as ``ex2-bench`` scores a run, and
compares what the submission claims with it: the first disagreement (episode, step, field,
both values) rejects the submission, or with ``--rescore`` is reported and the replay's
scores stand, flagged. The replay writes records and results into ``--out`` (default
``bench-runs/score-<name>-<set>``) and resumes when run again; a resumed replay's results say how
many episodes came from records already there (``verification.resumed_episodes``), and such
results never verify a row (``--against``) nor reach the board (``benchmark/publish.py`` replays
into a fresh folder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Literal, NoReturn

from ex2_gym.evaluation.arguments import UsageError
from ex2_gym.schema import Document, parse_json, validate

if TYPE_CHECKING:
    from ex2_gym.evaluation.run import RunSpec


def _fail(parser: argparse.ArgumentParser, msg: str) -> NoReturn:
    """End the command with ``msg`` and exit code 2 (argparse's, for a usage error)."""
    parser.exit(2, f"{parser.prog}: error: {msg}\n")


def _set_of(name: str, split: str | None) -> tuple[dict[str, Any], list[Any]]:
    """The episode set a run or submission names: the shipped set of that name, or ``split``."""
    from ex2_gym.evaluation.episodes import SHIPPED_SETS, EpisodeSetError, load_episode_set

    if split is None and name not in SHIPPED_SETS:
        raise EpisodeSetError(f"episode set {name!r} is not shipped with ex2-gym ({', '.join(SHIPPED_SETS)}); "
                              "pass its file with --split SET.json")
    doc, episodes = load_episode_set(split or name)
    if doc["name"] != name:
        raise EpisodeSetError(f"--split {split!r} holds set {doc['name']!r}, the run is on {name!r}")
    return doc, episodes


class RunResults(Document):
    """What ``ex2-bench submit`` reads of a run's ``results.json``: the row's name and track."""

    name: str | None = None
    track: Literal["standard", "privileged", "noisy", "privileged-noisy"] = "standard"


def _run_results(path: Path) -> RunResults:
    """``path`` read as :class:`RunResults` (a run with no ``results.json`` yet has neither)."""
    from ex2_gym.evaluation.submission import SubmissionError

    if not path.is_file():
        return RunResults()
    fix = "; run the same ex2-bench command again to rewrite it (the records are kept)"
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise SubmissionError(f"{path}: cannot read it ({exc.strerror})") from None
    return validate(RunResults, parse_json(text, str(path), SubmissionError, fix), str(path), SubmissionError, fix,
                    what="a run's results")


def submit_main(argv: list[str]) -> int:
    from ex2_gym.evaluation.arguments import SAFE_NAME
    from ex2_gym.evaluation.episodes import EpisodeSetError
    from ex2_gym.evaluation.records import EpisodeRecordError, read_record, read_run_metadata, record_path
    from ex2_gym.evaluation.submission import SubmissionError, pack, write_submission
    from ex2_gym.paths import output_file_problem

    parser = argparse.ArgumentParser(prog="ex2-bench submit",
                                     description="Pack a finished ex2-bench run into a leaderboard submission.")
    parser.add_argument("run", type=Path, help="the run folder (ex2-bench --out)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="submission file to write (NAME.ex2sub)")
    parser.add_argument("--name", default=None, help="row name (default: the run's)")
    parser.add_argument("--description", default="", help="one line about the agent, shown with its row")
    parser.add_argument("--split", default=None, help="the episode set file, for a set that is not shipped")
    parser.add_argument("--partial", action="store_true", help="submit a run that misses episodes, marked partial")
    parser.add_argument("--no-claims", action="store_true",
                        help="leave out the run's poses and scores (they are recomputed by the replay anyway)")
    args = parser.parse_args(argv)
    problem = output_file_problem(args.output)
    if problem:
        return _fail(parser, problem)
    if args.output.suffix != ".ex2sub":
        return _fail(parser, f"-o {str(args.output)!r}: a submission file ends in .ex2sub, e.g. -o my-agent.ex2sub")
    meta_path = args.run / "run.json"
    if not meta_path.is_file():
        return _fail(parser, f"{args.run}: not an ex2-bench run folder (no run.json); pass the --out of a run")
    try:
        meta = read_run_metadata(meta_path, SubmissionError, "; run the benchmark again into a new --out")
    except SubmissionError as exc:
        return _fail(parser, str(exc))
    set_name = meta["episode_set"]["name"]
    try:
        results = _run_results(args.run / "results.json")
    except SubmissionError as exc:
        return _fail(parser, str(exc))
    name = args.name or results.name
    if not name or not SAFE_NAME.fullmatch(name):
        return _fail(parser, f"--name {name!r}: use letters, digits, '.', '_', '-' and '+' only (it names files)"
                     if name else "the run has no results.json yet; pass --name for its row")
    try:
        set_doc, set_episodes = _set_of(set_name, args.split)
        if meta["episode_set"].get("checksum") != set_doc["checksum"]:
            raise SubmissionError(f"{args.run} ran set {set_name!r} with checksum "
                                  f"{meta['episode_set']['checksum'][:12]}, the set now has "
                                  f"{set_doc['checksum'][:12]}; run the agent on the set again")
        records = [read_record(record_path(args.run, e.id)) for e in set_episodes
                   if record_path(args.run, e.id).exists()]
        if not records:
            raise SubmissionError(f"{args.run}: no episode records; run the benchmark first")
        doc = pack(records, set_doc, set_episodes, name, args.description, results.track,
                   partial=args.partial, claims=not args.no_claims)
    except (EpisodeSetError, EpisodeRecordError, SubmissionError) as exc:
        return _fail(parser, str(exc))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    write_submission(doc, args.output)
    kind = "partial submission" if doc["partial"] else "submission"
    print(f"wrote {args.output}: {kind} of {name!r}, {len(doc['episodes'])} of {len(set_episodes)} episodes of set "
          f"{set_name!r}; score it with: ex2-bench score {args.output}")
    return 0


#: How close a replay's episode scores must be to a board row's to re-verify it: integers and
#: text exactly, numbers to a relative 1e-3, and the area seen also to five 5 cm cells
#: (0.0125 m²). A replay on another CPU is not bit-identical: over the 216 episodes of a row
#: replayed on a different machine, surprisal differed by up to 3.6e-4 of its value and area by
#: at most two cells (docs/reproducing.md).
REPLAY_RTOL: Final[float] = 1e-3
REPLAY_AREA_ATOL: Final[float] = 0.0125


def _same_score(field: str, a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=REPLAY_RTOL, abs_tol=REPLAY_AREA_ATOL if field == "area" else 1e-9)
    return bool(a == b)


def row_disagreement(row: dict[str, Any], doc: dict[str, Any], replayed: dict[str, Any]) -> str | None:
    """Why a replay does not re-verify a board row (``benchmark/results/*.json``), or None: the
    submission must be the row's (its :func:`~ex2_gym.evaluation.submission.content_sha256`, or for a
    row published before that was recorded, the file's SHA-256), each replayed episode's
    scores must equal the row's (numbers within :data:`REPLAY_RTOL`, area also within
    :data:`REPLAY_AREA_ATOL`), and a whole replay must give every field of the row's file
    (:func:`document_difference`): summary, Tables II and III, Spearman, provenance."""
    from ex2_gym.evaluation.submission import content_sha256

    v = row.get("verification") or {}
    if v.get("content_sha256") is None:
        return "the row records no content checksum of its submission (published before benchmark/submissions/)"
    if v["content_sha256"] != content_sha256(doc):
        return (f"the submission's content checksum {content_sha256(doc)[:12]} is not the row's "
                f"{v['content_sha256'][:12]}")
    theirs = {p["episode"]: p for p in row["per_episode"]}
    for p in replayed["per_episode"]:
        q = theirs.get(p["episode"])
        if q is None:
            return f"episode {p['episode']}: not an episode of the row"
        # the row's scores, each (a row of an older results version lacks the newer columns, which
        # only a whole replay reports, as fields only the replay has)
        missing = sorted(set(q) - set(p))
        if missing:
            return f"episode {p['episode']}: the row has {', '.join(missing)}, which the replay lacks"
        field = next((k for k in q if not _same_score(k, p[k], q[k])), None)
        if field is not None:
            return f"episode {p['episode']}: {field} {p[field]!r} from the replay, {q[field]!r} on the row"
    theirs_speech, mine_speech = _speech_by_episode(row), _speech_by_episode(replayed)
    if theirs_speech is not None:  # a row scored before its file held per-episode speech has none to compare
        for episode, cells in (mine_speech or {}).items():
            q = theirs_speech.get(episode, {})
            field = next((k for k in cells if k not in q or not _same_score(k[1], cells[k], q[k])), None)
            if field is not None:
                return (f"episode {episode}: speech {field[0]} {field[1]} {cells[field]!r} from the replay, "
                        f"{q.get(field)!r} on the row")
    if len(replayed["per_episode"]) == len(row["per_episode"]):  # a whole replay: every field of the file
        return document_difference(replayed, row)
    return None


def _speech_by_episode(results: dict[str, Any]) -> dict[str, dict[tuple[str, str], Any]] | None:
    """A captioned results file's per-episode speech scores as ``{episode: {(column, measure):
    value}}`` (``None`` for a file without them)."""
    per = (results.get("speech") or {}).get("per_episode")
    if not per:
        return None
    return {episode: {(col, measure): vs[k] for col, measures in per["columns"].items()
                      for measure, vs in measures.items()}
            for k, episode in enumerate(per["episodes"])}


#: The fields of a results file that a replay may give otherwise: the SHA-256 of the file that
#: was replayed (the committed submission is the claims-free copy; its content checksum is
#: compared instead).
MAY_DIFFER: Final[frozenset[str]] = frozenset({"verification.submission_sha256"})


def document_difference(replayed: Any, row: Any, path: str = "") -> str | None:
    """The first field in which a whole replay's results differ from the row's, or None: every
    key of both files (but :data:`MAY_DIFFER`), lists item by item, numbers as
    :func:`_same_score` compares them (the key names the tolerance), everything else exactly.
    A key only one side has is a difference too: a row scored by an older ex2-gym lacks the
    newer columns, and says so."""
    if path in MAY_DIFFER:
        return None
    if isinstance(replayed, dict) and isinstance(row, dict):
        for key in list(replayed) + [k for k in row if k not in replayed]:
            where = f"{path}.{key}" if path else str(key)
            if where in MAY_DIFFER:
                continue
            if key not in row or key not in replayed:
                side = "the replay" if key in replayed else "the row"
                return (f"field {where}: only {side} has it (the row was scored by another ex2-gym results version: "
                        "replay its submission and publish it again)")
            problem = document_difference(replayed[key], row[key], where)
            if problem:
                return problem
        return None
    if isinstance(replayed, list) and isinstance(row, list):
        if len(replayed) != len(row):
            return f"field {path}: {len(replayed)} entries from the replay, {len(row)} on the row"
        for k, (a, b) in enumerate(zip(replayed, row)):
            problem = document_difference(a, b, f"{path}[{k}]")
            if problem:
                return problem
        return None
    key = path.rsplit(".", 1)[-1].split("[")[0]
    if isinstance(replayed, (int, float)) and isinstance(row, (int, float)) and \
            not isinstance(replayed, bool) and not isinstance(row, bool):
        if path.startswith("spearman"):  # a rank statistic: a replay on another CPU may swap near-ties
            same = math.isclose(replayed, row, rel_tol=REPLAY_RTOL, abs_tol=REPLAY_RTOL)
        elif isinstance(replayed, float) or isinstance(row, float):
            same = _same_score(key, float(replayed), row)
        else:
            same = replayed == row
    else:  # exactly, and a boolean is not the number 0 or 1
        same = replayed == row and isinstance(replayed, bool) == isinstance(row, bool)
    return None if same else f"field {path}: {replayed!r} from the replay, {row!r} on the row"


def _score_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ex2-bench score",
                                     description="Replay a leaderboard submission and score it.")
    parser.add_argument("submission", type=Path, help="the submission file (NAME.ex2sub)")
    parser.add_argument("--split", default=None, help="the episode set file, for a set that is not shipped")
    parser.add_argument("--scene-root", default=None, help="folder of a dataset set's scenes (or $EX2_SCENE_ROOT)")
    parser.add_argument("--out", type=Path, default=None, help="replay folder (default bench-runs/score-<name>-<set>)")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    parser.add_argument("--batch", type=int, default=8, help="episodes replayed in lockstep per worker")
    parser.add_argument("--backend", choices=("process", "ray"), default="process",
                        help="replay in local worker processes (default) or on a Ray cluster")
    parser.add_argument("--ray-address", default=None, help="the Ray cluster for --backend ray")
    parser.add_argument("--device", default="auto",
                        help="where the reference model runs: auto, cpu, cuda or cuda:N (the replay is on the CPU)")
    parser.add_argument("--rescore", action="store_true",
                        help="score a submission whose claims disagree with the replay from the replay, flagged, "
                             "instead of rejecting it")
    parser.add_argument("--episodes", type=int, default=None, metavar="N",
                        help="replay only the submission's first N episodes (a quick re-verification with --against)")
    parser.add_argument("--episode", action="append", default=[], metavar="ID",
                        help="replay only this episode of the submission (repeatable), e.g. --episode test/03#07")
    parser.add_argument("--leaderboard", action="store_true", help=argparse.SUPPRESS)  # moved: benchmark/publish.py
    parser.add_argument("--against", type=Path, default=None, metavar="RESULTS.json",
                        help="re-verify a board row: exit 0 only if this is the row's submission and its replay "
                             "gives the row's results: every field for a whole replay, the per-episode scores of a "
                             "partial one (--against benchmark/results/random-test-216.json)")
    return parser


def _read_row(path: Path) -> dict[str, Any]:
    """The board row ``--against`` names (a results file)."""
    try:
        row = json.loads(path.read_text())
        if not isinstance(row, dict) or not isinstance(row.get("per_episode"), list):
            raise ValueError("no per_episode scores")
    except (OSError, ValueError) as exc:
        raise UsageError(f"--against {str(path)!r}: not a board row's results file ({exc}); "
                         "pass one of benchmark/results/*.json") from None
    return row


def _read_checked(path: Path, split: str | None, scene_root_arg: str | None) -> tuple[Any, ...]:
    """The submission (checked against its episode set), its SHA-256, the set and its scenes' root."""
    from ex2_gym.evaluation.episodes import EpisodeSetError, scene_root
    from ex2_gym.evaluation.submission import SubmissionError, check_header, check_submission, read_submission

    where = str(path)
    try:
        doc, sha = read_submission(path)
        check_header(doc, where)
        es = doc.get("episode_set")
        set_name = es.get("name") if isinstance(es, dict) else None
        if not isinstance(set_name, str):
            raise SubmissionError(f"{where}: field 'episode_set' must name the set the run used")
        set_doc, set_episodes = _set_of(set_name, split)
        check_submission(doc, where, set_doc, set_episodes)
        root = scene_root(set_doc, set_episodes, scene_root_arg)
    except (SubmissionError, EpisodeSetError) as exc:
        raise UsageError(str(exc)) from None
    return doc, sha, set_doc, set_episodes, root


def _chosen(episodes: list[Any], first: int | None, ids: list[str], where: str) -> list[Any]:
    """The submission's episodes that ``--episodes N`` and ``--episode ID`` keep (all without them)."""
    if first is not None and first < 1:
        raise UsageError(f"--episodes {first}: expected a positive number of episodes to replay")
    known = {e.id for e in episodes}
    unknown = [i for i in ids if i not in known]
    if unknown:
        sample = ", ".join(sorted(known)[:3])
        raise UsageError(f"--episode {unknown[0]!r}: {where} holds no such episode (it holds {len(known)}, e.g. "
                         f"{sample})")
    kept = [e for e in episodes if e.id in set(ids)] if ids else episodes
    return kept[:first] if first is not None else kept


def _check_replay_folder(out: Path, run_meta: dict[str, Any]) -> None:
    """``out/run.json`` names this submission (a new folder gets it): a replay resumes only its own."""
    meta_path = out / "run.json"
    if not meta_path.exists():
        meta_path.write_text(json.dumps(run_meta, indent=1) + "\n")
        return
    try:
        old = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        old = None
    if old != run_meta:
        raise UsageError(f"{out} holds the replay of another submission; pass another --out")


def _verified(row: dict[str, Any], doc: dict[str, Any], results: dict[str, Any], against: Path, where: str) -> bool:
    """Print whether the replay re-verifies the board row (:func:`row_disagreement`)."""
    resumed = results["verification"].get("resumed_episodes", 0)
    problem = (f"{resumed} episode(s) were resumed from records already in the replay folder, which this command did "
               "not write; replay into a new --out") if resumed else row_disagreement(row, doc, results)
    if problem:
        print(f"ex2-bench score: not verified against {against}: {problem}", file=sys.stderr)
        return False
    n, total = len(results["per_episode"]), len(row["per_episode"])
    what = ("gives every field of the row's results (summary, Tables I to III, Spearman, provenance; only "
            f"{', '.join(sorted(MAY_DIFFER))} may differ)") if n == total else \
        f"gives the row's scores of those episodes (the summary and Tables II and III need all {total})"
    print(f"verified: {where} is the submission of {against} and its replay of {n} episode{'s' * (n != 1)} {what}")
    return True


def score_main(argv: list[str]) -> int:
    parser = _score_parser()
    args = parser.parse_args(argv)
    try:
        return _score(args)
    except UsageError as exc:
        return _fail(parser, str(exc))


def _check_score_args(args: argparse.Namespace) -> None:
    from ex2_gym.evaluation.arguments import LEADERBOARD_MOVED, workers_problem

    if args.leaderboard:
        raise UsageError(LEADERBOARD_MOVED)
    problem = workers_problem(args.workers, args.batch)
    if problem:
        raise UsageError(problem)
    if args.ray_address and args.backend != "ray":
        raise UsageError(f"--ray-address {args.ray_address!r} does nothing without --backend ray; add it, or "
                         "drop --ray-address to replay in local processes")


def replay_spec(doc: dict[str, Any], set_doc: dict[str, Any], root: str | None, device: str) -> RunSpec:
    """The run that replays the checked submission ``doc``: its agent's spec and options (names
    only: the agent is never imported), each episode's actions and captions and its captioner's
    record block (:class:`~ex2_gym.evaluation.run.Replay`), its speaker period and noise preset,
    and its set's steps and scene loading (format, options, the scenes' root ``root``), on
    ``device``."""
    from ex2_gym.evaluation.run import Replay, RunSpec

    agent = doc["agent"]
    replay = Replay({e["id"]: e["actions"] for e in doc["episodes"]},
                    {e["id"]: [c["text"] for c in e.get("captions") or []] for e in doc["episodes"]},
                    doc["captioner"])
    return RunSpec(agent["spec"], agent["options"], {"name": set_doc["name"], "checksum": set_doc["checksum"]},
                   set_doc["steps"], scene_format=set_doc.get("scene_format"),
                   scene_options=set_doc.get("scene_options") or {}, speaker_period=doc["speaker_period"],
                   scene_root=root, replay=replay, device=device, noise=doc.get("noise") or "none")


def _score(args: argparse.Namespace) -> int:
    """Replay the submission, compare its claims, score it and write the replay's outputs."""
    from ex2_gym.evaluation.arguments import output_folder_problem
    from ex2_gym.evaluation.html import write_run_report
    from ex2_gym.evaluation.records import EpisodeRecordError, read_run_records, split_recorded
    from ex2_gym.evaluation.report import run_markdown, score_records, trajectory_figure
    from ex2_gym.evaluation.run import EpisodeFailedError, run_episodes
    from ex2_gym.evaluation.submission import content_sha256, describe_disagreement, first_disagreement
    from ex2_gym.metrics.speech_records import write_json

    _check_score_args(args)
    where = str(args.submission)
    row = _read_row(args.against) if args.against is not None else None
    try:
        from ex2_gym.device import resolve_device

        device = resolve_device(args.device)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    doc, sha, set_doc, set_episodes, root = _read_checked(args.submission, args.split, args.scene_root)
    agent = doc["agent"]
    name = agent["name"]
    submitted = {e["id"]: e for e in doc["episodes"]}
    episodes = _chosen([e for e in set_episodes if e.id in submitted], args.episodes, args.episode, where)
    spec = replay_spec(doc, set_doc, root, device)
    replay = spec.replay
    assert replay is not None
    out = args.out or Path("bench-runs") / f"score-{name}-{set_doc['name']}"
    problem = output_folder_problem(out)
    if problem:
        raise UsageError(problem)
    _check_replay_folder(out, {"submission_sha256": sha, "agent": agent, "episode_set": spec.episode_set})
    def other_replay(rec: dict[str, Any], ep: Any) -> str | None:
        texts = [d.get("text") for d in rec.get("decisions", [])] if doc["captioner"] else []
        same = rec["actions"] == replay.actions[ep.id] and texts == replay.captions[ep.id]
        return None if same else "not the replay of this submission: other actions or captions"

    try:
        done, todo = split_recorded(out, episodes, {"steps": spec.steps, "episode_set": spec.episode_set,
                                                   "agent": {"spec": agent["spec"], "options": agent["options"]}},
                                    other_replay, fix="pass another --out")
    except EpisodeRecordError as exc:
        raise UsageError(str(exc)) from None
    if done:
        print(f"resuming: {done} of {len(episodes)} episodes already replayed in {out} (records this command did not "
              "write: the results say so, and are never verified against a row or published; a new --out replays "
              "them all)", file=sys.stderr)
    if todo:
        from tqdm import tqdm

        try:
            with tqdm(total=len(episodes), initial=done, unit="ep", desc=f"replay {name}", dynamic_ncols=True) as bar:
                for _ in run_episodes(spec, todo, out, args.workers, args.batch, args.backend, args.ray_address):
                    bar.update(1)
        except EpisodeFailedError as exc:
            raise UsageError(str(exc)) from None
    try:
        records = read_run_records(out, [ep.id for ep in episodes], "ex2-bench score")
    except EpisodeRecordError as exc:
        raise UsageError(str(exc)) from None
    disagreements = [{"episode": ep.id, **d} for ep, rec in zip(episodes, records)
                     if (d := first_disagreement(submitted[ep.id].get("claimed"), rec)) is not None]
    if disagreements and not args.rescore:
        first = disagreements[0]
        raise UsageError(f"{where}: rejected: the replay disagrees with what the submission claims in "
                         f"{len(disagreements)} episode(s); first: {describe_disagreement(first['episode'], first)}. "
                         "Pass --rescore to score it from the replay, flagged as re-scored")
    results = score_records(name, records, agent["track"])
    results["verification"] = {
        "method": "replay", "submission_sha256": sha, "content_sha256": content_sha256(doc),
        "package": doc.get("package"),
        "description": agent.get("description", ""), "partial": len(episodes) < len(set_episodes),
        "rescored": bool(disagreements), "disagreements": disagreements[:20],
        "disagreeing_episodes": len(disagreements)}
    if done:  # taken from the folder, not replayed here: nothing proves this command wrote them
        results["verification"]["resumed_episodes"] = done
    if doc["captioner"]:
        from ex2_gym.evaluation.report import speech_summary

        results["speech"] = speech_summary(records, out)
    write_json(results, out / "results.json")
    md = run_markdown(results, records)
    (out / "table.md").write_text(md + "\n")
    trajectory_figure(records, out / "trajectories.png", load=spec.load_scene)
    report = write_run_report(out, results, records, load=spec.load_scene)
    print(md)
    for d in disagreements[:3]:
        print(f"re-scored from the replay: {describe_disagreement(d['episode'], d)}", file=sys.stderr)
    print(f"\nreplayed {len(episodes)} episodes; wrote {out / 'results.json'}, {out / 'table.md'}, {report}")
    if row is not None and not _verified(row, doc, results, args.against, where):
        return 1
    return 0
