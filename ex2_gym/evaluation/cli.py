"""``ex2-bench``: run an agent on a fixed episode set, record every episode, score the run;
pack a run into a leaderboard submission and score submissions by replaying them.

    ex2-bench --agent baselines.ex2 --split mini          run and score an agent
    ex2-bench submit RUN_DIR -o NAME.ex2sub               pack a finished run
    ex2-bench score NAME.ex2sub                           replay a submission and score it
    ex2-bench compare RUN.json --against BASE.json        paired differences, episode by episode

A run writes into ``--out`` (default ``bench-runs/<name>-<split>``): ``records/`` (one record per
finished episode, written as it finishes), ``results.json``, ``table.md`` (the paper's Table I
layout) and ``trajectories.png``. Running the same command again resumes: finished episodes
are read back, not rerun. The board takes only replayed submissions (``ex2-bench score``),
published from the checkout by ``benchmark/publish.py``; the installed package writes only
into the folders it is given (``ex2_gym.evaluation.submission`` documents the file and what is
verified).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

if TYPE_CHECKING:
    from ex2_gym.evaluation.run import RunSpec

from ex2_gym.evaluation.arguments import (
    SAFE_NAME,
    UsageError,
    output_folder_problem,
    parse_options,
    round_robin,
    workers_problem,
)

#: The longest ``--step-timeout`` (s, about 11.6 days): the interval timer holds no more than that
#: on every platform, and a longer wait is no limit at all (0 says so).
MAX_STEP_TIMEOUT: Final[int] = 1_000_000


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a batch scheduler's end of job), handled as Ctrl-C is."""


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    """``ex2-bench`` (and its subcommands); Ctrl-C ends it with one line and exit code 130, and
    SIGTERM the same way with exit code 143 (the records written so far are kept)."""
    import signal
    import threading

    from ex2_gym.plugins import PluginExit, exit_cause, exits_refused

    handles_term = threading.current_thread() is threading.main_thread() and \
        signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    previous = signal.signal(signal.SIGTERM, _terminate) if handles_term else None
    try:
        with exits_refused():
            return _main(argv)
    except PluginExit as exc:  # plugin code outside the guarded calls (an agent's close, a thread's atexit)
        print(f"ex2-bench: error: plugin code {exit_cause(exc)}; a plugin must not end the process. The records "
              "written so far are kept", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        print(f"ex2-bench: {how}; the episode records written so far are kept, and the same command "
              "resumes from them", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    finally:
        if handles_term:
            signal.signal(signal.SIGTERM, previous)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ex2-bench", description=__doc__.split("\n\n")[0],
                                     epilog="subcommands: 'ex2-bench submit RUN_DIR -o NAME.ex2sub' packs a finished "
                                            "run into a leaderboard submission; 'ex2-bench score NAME.ex2sub' replays "
                                            "and scores one; 'ex2-bench compare RUN.json --against BASE.json' "
                                            "pairs two runs episode by episode (each has --help)")
    parser.add_argument("--agent", required=True, help="agent module (baselines.ex2) or module:factory")
    parser.add_argument("--agent-option", action="append", default=[], metavar="KEY=VALUE",
                        help="keyword passed to the agent's factory (repeatable), e.g. modality=rgb")
    parser.add_argument("--split", default="test", help="episode set: test, test-216, val, mini, or a set file")
    parser.add_argument("--scene-root", default=None,
                        help="folder a dataset episode set's scene paths are relative to (default: $EX2_SCENE_ROOT)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="run N episodes: the first N taken round-robin over the set's houses")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes (or Ray actors)")
    parser.add_argument("--backend", choices=("process", "ray"), default="process",
                        help="run episodes in local worker processes (default) or on a Ray cluster")
    parser.add_argument("--ray-address", default=None,
                        help="the Ray cluster to use with --backend ray (default: $RAY_ADDRESS, else a local instance)")
    parser.add_argument("--batch", type=int, default=8,
                        help="episodes run in lockstep per worker (one agent call per step for all of them "
                             "when the agent has act_batch); records do not depend on it")
    parser.add_argument("--captioner", default=None,
                        help="captioner module (baselines.captioners.oracle) or module:factory: caption the view "
                             "at every speaker decision and print Table II")
    parser.add_argument("--captioner-option", action="append", default=[], metavar="KEY=VALUE",
                        help="keyword passed to the captioner's factory (repeatable)")
    parser.add_argument("--speaker-period", type=int, default=20,
                        help="steps between the speaker's decisions (default 20, the paper's window)")
    parser.add_argument("--device", default="auto",
                        help="where the agents' networks and the reference model run: auto (a CUDA GPU when "
                             "torch sees one), cpu, cuda or cuda:N; the renderer stays on the CPU")
    parser.add_argument("--step-timeout", type=float, default=60.0, metavar="SECONDS",
                        help="end the run when one call of the agent's act (or the captioner's describe) takes "
                             f"longer (default 60; 0: no limit; at most {MAX_STEP_TIMEOUT:,})")
    parser.add_argument("--noise", choices=("none", "locobot"), default="none",
                        help="the noisy setting (ex2_gym.sim.noise): actuation, depth and pose noise of the "
                             "LoCoBot preset, seeded from each episode; its rows are the board's noisy track")
    parser.add_argument("--out", type=Path, default=None, help="run folder")
    parser.add_argument("--name", default=None, help="row name in tables (default from the agent)")
    parser.add_argument("--leaderboard", action="store_true", help=argparse.SUPPRESS)  # moved: benchmark/publish.py
    return parser


def _check_counts(args: argparse.Namespace) -> None:
    """The numeric arguments and the flags that need another."""
    problem = workers_problem(args.workers, args.batch)
    if problem:
        raise UsageError(problem)
    if args.ray_address and args.backend != "ray":
        raise UsageError(f"--ray-address {args.ray_address!r} does nothing without --backend ray; add it, or drop "
                         "--ray-address to run in local processes")
    if str(args.out) in ("", "."):
        raise UsageError(f"--out {str(args.out)!r}: name the run's own folder (an empty value, e.g. an unset "
                         "variable, would write the run into the current folder)")
    if args.speaker_period < 1:
        raise UsageError(f"--speaker-period {args.speaker_period}: expected a positive number of steps")
    if args.episodes is not None and args.episodes < 1:
        raise UsageError(f"--episodes {args.episodes}: expected at least 1")
    if not 0 <= args.step_timeout <= MAX_STEP_TIMEOUT:  # NaN and inf too
        raise UsageError(f"--step-timeout {args.step_timeout}: expected seconds from 0 to {MAX_STEP_TIMEOUT:,} "
                         "(0: no limit)")
    if args.name is not None and not SAFE_NAME.fullmatch(args.name):
        raise UsageError(f"--name {args.name!r}: use letters, digits, '.', '_', '-' and '+' only (it names files), "
                         "e.g. --name my-agent")


def _run_meta(args: argparse.Namespace, spec: Any, options: dict[str, Any], cap_options: dict[str, Any]
              ) -> dict[str, Any]:
    """What a run folder's ``run.json`` records of the run (a resume must match it)."""
    meta = {"agent": args.agent, "agent_options": options, "episode_set": spec.episode_set,
            "steps": spec.steps, "resolution": spec.resolution}
    if args.captioner:
        meta |= {"captioner": args.captioner, "captioner_options": cap_options}
    if args.speaker_period != 20:
        meta["speaker_period"] = args.speaker_period
    if args.noise != "none":
        meta["noise"] = args.noise
    return meta


def _track(privileged: bool, noise: str) -> str:
    """The board track of a run: ``standard`` or ``privileged``, ``-noisy`` under a noise preset
    (``noisy`` for a standard agent), so that noisy rows are never ranked against noise-free ones."""
    base = "privileged" if privileged else "standard"
    if noise == "none":
        return base
    return "noisy" if base == "standard" else f"{base}-noisy"


def _row_name(args: argparse.Namespace, options: dict[str, Any], track: str) -> str:
    """``--name``, or one derived from the agent, its options, the track and the captioner."""
    from ex2_gym.plugins import spec_name

    if args.name:
        return str(args.name)
    derived = spec_name(args.agent) + "".join(f"-{v}" for v in options.values())
    name = re.sub(r"[^A-Za-z0-9._+-]", "_", derived).lstrip(".")
    if track.startswith("privileged"):
        name += "-privileged"
    if track.endswith("noisy"):
        name += "-noisy"
    if args.captioner:
        name += "+" + spec_name(args.captioner)
    return name


def _check_run_folder(out: Path, run_meta: dict[str, Any]) -> None:
    """``out/run.json`` is this run's (a new folder gets it): a run resumes only into its own folder."""
    meta_path = out / "run.json"
    if not meta_path.exists():
        meta_path.write_text(json.dumps(run_meta, indent=1) + "\n")
        return
    from ex2_gym.evaluation.records import read_run_metadata

    old = read_run_metadata(meta_path, UsageError, "; delete it to continue the run (the records beside it are "
                            "checked against this run and kept), or pass another --out")
    if old != run_meta:
        raise UsageError(f"{out} holds a run of {old['agent']} on {old['episode_set']['name']} with other "
                         "settings; pass another --out")


def _main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("submit", "score"):
        from ex2_gym.evaluation import scoring

        return scoring.submit_main(argv[1:]) if argv[0] == "submit" else scoring.score_main(argv[1:])
    if argv and argv[0] == "compare":
        from ex2_gym.evaluation import compare

        return compare.main(argv[1:])
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.leaderboard:
            from ex2_gym.evaluation.arguments import LEADERBOARD_MOVED

            raise UsageError(LEADERBOARD_MOVED)
        return _run(args)
    except UsageError as exc:
        parser.exit(2, f"ex2-bench: error: {exc}\n")
        return 2


def _run(args: argparse.Namespace) -> int:
    """Run (or resume) the agent on the episode set and write the run's outputs."""
    from ex2_gym.agents import AgentLoadError, is_privileged, load_agent
    from ex2_gym.evaluation.episodes import EpisodeSetError, load_episode_set
    from ex2_gym.evaluation.episodes import scene_root as scene_root_of
    from ex2_gym.evaluation.records import EpisodeRecordError, read_run_records, split_recorded

    _check_counts(args)
    from ex2_gym.evaluation.run import StepAlarm, StepTimeoutError

    try:
        from ex2_gym.device import resolve_device

        device = resolve_device(args.device)
        options = parse_options(args.agent_option)
        cap_options = parse_options(args.captioner_option, "--captioner-option")
        captioner = None
        with StepAlarm(args.step_timeout) as alarm:  # importing a plugin and its factory have the limit too
            if args.captioner:
                from ex2_gym.captioning import load_captioner

                with alarm.limit(f"loading captioner {args.captioner!r} (its import and make_captioner)"):
                    captioner = load_captioner(args.captioner, default_device=device, **cap_options)  # fail early
            doc, episodes = load_episode_set(args.split)
            scene_root = scene_root_of(doc, episodes, args.scene_root)
            with alarm.limit(f"loading agent {args.agent!r} (its import and make_agent)"):
                agent = load_agent(args.agent, default_device=device, **options)  # fail early, before any worker
        track = _track(is_privileged(agent), args.noise)
    except (ValueError, EpisodeSetError, AgentLoadError, StepTimeoutError) as exc:
        raise UsageError(str(exc)) from None
    if args.speaker_period > doc["steps"]:
        raise UsageError(f"--speaker-period {args.speaker_period}: the speaker would never decide in the set's "
                         f"{doc['steps']}-step episodes; pass at most {doc['steps']} (the paper's window is 20)")
    if args.episodes and args.episodes > len(episodes):
        raise UsageError(f"--episodes {args.episodes:.3g}: set {doc['name']!r} has {len(episodes)} episodes; pass at "
                         "most that many, or leave --episodes out to run them all")
    all_episodes = episodes
    if args.episodes:
        episodes = round_robin(episodes)[: args.episodes]
    name = _row_name(args, options, track)
    out = args.out or Path("bench-runs") / f"{name}-{doc['name']}"
    problem = output_folder_problem(out)
    if problem:
        raise UsageError(problem)
    from ex2_gym.evaluation.run import EpisodeFailedError, RunSpec, run_episodes

    spec = RunSpec(args.agent, options, {"name": doc["name"], "checksum": doc["checksum"]}, doc["steps"],
                   scene_format=doc.get("scene_format"), scene_options=doc.get("scene_options") or {},
                   captioner=args.captioner, captioner_options=cap_options, speaker_period=args.speaker_period,
                   scene_root=scene_root, device=device, step_timeout=args.step_timeout, noise=args.noise)
    _check_run_folder(out, _run_meta(args, spec, options, cap_options))
    captioner_of = {"spec": args.captioner, "options": cap_options} if args.captioner else None
    try:
        done, todo = split_recorded(out, episodes, {"steps": spec.steps, "episode_set": spec.episode_set,
                                                   "agent": {"spec": args.agent, "options": options},
                                                   "captioner": captioner_of, "speaker_period": spec.speaker_period,
                                                   "noise": args.noise})
    except EpisodeRecordError as exc:
        raise UsageError(str(exc)) from None
    if done:
        print(f"resuming: {done} of {len(episodes)} episodes already recorded in {out}", file=sys.stderr)
    if todo:
        from tqdm import tqdm

        try:
            with tqdm(total=len(episodes), initial=done, unit="ep", desc=name, dynamic_ncols=True) as bar:
                for summary in run_episodes(spec, todo, out, args.workers, args.batch, args.backend,
                                            args.ray_address, built=(agent, captioner)):
                    bar.update(1)
                    bar.set_postfix(surprisal=f"{summary['surprisal']:.2f}", area=f"{summary['area']:.0f}")
        except EpisodeFailedError as exc:
            raise UsageError(str(exc)) from None
    try:
        records = read_run_records(out, [ep.id for ep in episodes], "ex2-bench")
    except EpisodeRecordError as exc:
        raise UsageError(str(exc)) from None
    results, report = _write_outputs(out, name, records, track, len(all_episodes), spec, bool(args.captioner))
    return 0


def _write_outputs(out: Path, name: str, records: list[dict[str, Any]], track: str, set_size: int,
                   spec: RunSpec, captioned: bool) -> tuple[dict[str, Any], Path]:
    """Score the run and write ``results.json``, ``table.md``, the figures and ``report.html``;
    print the table. Returns the results and the report's path."""
    from ex2_gym.evaluation.html import write_run_report
    from ex2_gym.evaluation.report import run_markdown, score_records, speech_summary, trajectory_figure
    from ex2_gym.metrics.speech_records import write_json

    results = score_records(name, records, track)
    results["set_episodes"] = set_size
    if captioned:
        results["speech"] = speech_summary(records, out)
    write_json(results, out / "results.json")
    md = run_markdown(results, records)
    (out / "table.md").write_text(md + "\n")
    trajectory_figure(records, out / "trajectories.png", load=spec.load_scene)
    if captioned:
        from ex2_gym.evaluation.report import captioned_views_figure

        captioned_views_figure(records, out / "captions.png", load=spec.load_scene)
    report = write_run_report(out, results, records, load=spec.load_scene)
    print(md)
    print(f"\nwrote {out / 'results.json'}, {out / 'table.md'}, {out / 'trajectories.png'}, {report}")
    return results, report


if __name__ == "__main__":
    sys.exit(main())
