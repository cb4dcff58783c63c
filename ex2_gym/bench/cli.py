"""``ex2-bench``: run an agent on a fixed episode set, record every episode, score the run;
pack a run into a leaderboard submission and score submissions by replaying them.

    ex2-bench --agent baselines.ex2 --split mini          run and score an agent
    ex2-bench submit RUN_DIR -o NAME.ex2sub               pack a finished run
    ex2-bench score NAME.ex2sub [--leaderboard]           replay a submission and score it
    ex2-bench compare RUN.json --against BASE.json        paired differences, episode by episode

A run writes into ``--out`` (default ``bench-runs/<name>-<split>``): ``records/`` (one record per
finished episode, written as it finishes), ``results.json``, ``table.md`` (the paper's Table I
layout) and ``trajectories.png``. Running the same command again resumes: finished episodes
are read back, not rerun. ``--leaderboard`` also copies the results into
``benchmark/results/`` and regenerates ``leaderboard.md``, where the row is marked
self-reported; rows scored by ``ex2-bench score`` are marked replayed
(``ex2_gym.bench.submission`` documents the file and what is verified).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ex2_gym.bench.episodes import Episode

#: Names that may become file names: row names, episode-set names.
SAFE_NAME = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]*")


def parse_options(pairs: list[str], flag: str = "--agent-option") -> dict[str, Any]:
    """``KEY=VALUE`` pairs of an option flag as a dict: values read as JSON when they parse
    (``true`` / ``false`` in any case as booleans), else kept as strings."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"{flag} {pair!r}: expected KEY=VALUE, e.g. modality=rgb")
        if value.lower() in ("true", "false"):
            out[key] = value.lower() == "true"
            continue
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def round_robin(episodes: list[Episode]) -> list[Episode]:
    """Episodes ordered #00 of every house, then #01 of every house, ... (stable)."""
    rank: dict[str, int] = {}
    keyed = []
    for i, ep in enumerate(episodes):
        k = rank.get(ep.scene, 0)
        rank[ep.scene] = k + 1
        keyed.append((k, i, ep))
    return [ep for _, _, ep in sorted(keyed, key=lambda t: (t[0], t[1]))]


def output_folder_problem(out: Path) -> str | None:
    """Create the run folder ``out``; what is wrong with it (``None`` if it is usable)."""
    if out.exists() and not out.is_dir():
        return f"--out {str(out)!r} is a file; pass a folder (it is created if missing)"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".ex2-write-test{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        return f"--out {str(out)!r}: cannot write there ({exc.strerror}); pass a folder you can write to"
    return None


def main(argv: list[str] | None = None) -> int:
    """``ex2-bench`` (and its subcommands); Ctrl-C ends it with one line and exit code 130."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("ex2-bench: interrupted; the episode records written so far are kept, and the same command "
              "resumes from them", file=sys.stderr)
        return 130


def _main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("submit", "score"):
        from ex2_gym.bench import scoring

        return scoring.submit_main(argv[1:]) if argv[0] == "submit" else scoring.score_main(argv[1:])
    if argv and argv[0] == "compare":
        from ex2_gym.bench import compare

        return compare.main(argv[1:])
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
    parser.add_argument("--out", type=Path, default=None, help="run folder")
    parser.add_argument("--name", default=None, help="row name in tables (default from the agent)")
    parser.add_argument("--leaderboard", action="store_true", help="publish to benchmark/results and leaderboard.md")
    args = parser.parse_args(argv)

    from ex2_gym.agents import AgentLoadError, is_privileged, load_agent
    from ex2_gym.bench.episodes import EpisodeSetError, load_episode_set
    from ex2_gym.bench.episodes import scene_root as scene_root_of
    from ex2_gym.bench.records import EpisodeRecordError, matches_episode, read_record, record_path
    from ex2_gym.plugins import spec_name

    def fail(msg: str) -> int:
        parser.exit(2, f"ex2-bench: error: {msg}\n")
        return 2

    if args.workers < 1:
        return fail(f"--workers {args.workers}: expected at least 1")
    if args.batch < 1:
        return fail(f"--batch {args.batch}: expected at least 1")
    if args.ray_address and args.backend != "ray":
        return fail(f"--ray-address {args.ray_address!r} does nothing without --backend ray; add it, or drop "
                    "--ray-address to run in local processes")
    if str(args.out) in ("", "."):
        return fail(f"--out {str(args.out)!r}: name the run's own folder (an empty value, e.g. an unset variable, "
                    "would write the run into the current folder)")
    if args.speaker_period < 1:
        return fail(f"--speaker-period {args.speaker_period}: expected a positive number of steps")
    if args.episodes is not None and args.episodes < 1:
        return fail(f"--episodes {args.episodes}: expected at least 1")
    try:
        from ex2_gym.device import resolve_device

        device = resolve_device(args.device)
        options = parse_options(args.agent_option)
        cap_options = parse_options(args.captioner_option, "--captioner-option")
        if args.captioner:
            from ex2_gym.captioning import load_captioner

            load_captioner(args.captioner, default_device=device, **cap_options)  # fail early
        doc, episodes = load_episode_set(args.split)
        scene_root = scene_root_of(doc, episodes, args.scene_root)
        agent = load_agent(args.agent, default_device=device, **options)  # fail early, before any worker starts
        track = "privileged" if is_privileged(agent) else "standard"
    except (ValueError, EpisodeSetError, AgentLoadError) as exc:
        return fail(str(exc))
    all_episodes = episodes
    if args.episodes:
        episodes = round_robin(episodes)[: args.episodes]
    if args.name is not None and not SAFE_NAME.fullmatch(args.name):
        return fail(f"--name {args.name!r}: use letters, digits, '.', '_', '-' and '+' only (it names files), "
                    "e.g. --name my-agent")
    derived = spec_name(args.agent) + "".join(f"-{v}" for v in options.values())
    name = args.name or re.sub(r"[^A-Za-z0-9._+-]", "_", derived).lstrip(".")
    if track == "privileged" and not args.name:
        name += "-privileged"
    if args.captioner and not args.name:
        name += "+" + spec_name(args.captioner)
    out = args.out or Path("bench-runs") / f"{name}-{doc['name']}"
    problem = output_folder_problem(out)
    if problem:
        return fail(problem)
    from ex2_gym.bench.run import RunSpec, run_episodes

    spec = RunSpec(args.agent, options, {"name": doc["name"], "checksum": doc["checksum"]}, doc["steps"],
                   scene_format=doc.get("scene_format"), scene_options=doc.get("scene_options") or {},
                   captioner=args.captioner, captioner_options=cap_options, speaker_period=args.speaker_period,
                   scene_root=scene_root, device=device)
    run_meta = {"agent": args.agent, "agent_options": options, "episode_set": spec.episode_set,
                "steps": spec.steps, "resolution": spec.resolution}
    if args.captioner:
        run_meta |= {"captioner": args.captioner, "captioner_options": cap_options}
    if args.speaker_period != 20:
        run_meta["speaker_period"] = args.speaker_period
    meta_path = out / "run.json"
    if meta_path.exists():
        try:
            old = json.loads(meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            return fail(f"{meta_path}: corrupt run metadata ({exc}); delete it to continue the run (the records "
                        "beside it are checked against this run and kept)")
        if not isinstance(old, dict) or old != run_meta:
            if not isinstance(old, dict) or "agent" not in old or not isinstance(old.get("episode_set"), dict):
                return fail(f"{meta_path}: not ex2-bench run metadata; pass another --out")
            return fail(f"{out} holds a run of {old['agent']} on {old['episode_set']['name']} with other "
                        "settings; pass another --out")
    else:
        meta_path.write_text(json.dumps(run_meta, indent=1) + "\n")

    done: dict[str, dict[str, Any]] = {}
    todo = []
    for ep in episodes:
        path = record_path(out, ep.id)
        if path.exists():
            try:
                rec = read_record(path)
            except EpisodeRecordError as exc:
                return fail(str(exc))
            why = matches_episode(rec, ep, {"steps": spec.steps, "episode_set": spec.episode_set,
                                            "agent": {"spec": args.agent, "options": options}})
            if why:
                return fail(f"{path}: recorded for another episode or run ({why}); pass another --out or "
                            "delete the file to rerun that episode")
            done[ep.id] = rec
        else:
            todo.append(ep)
    if done:
        print(f"resuming: {len(done)} of {len(episodes)} episodes already recorded in {out}", file=sys.stderr)
    if todo:
        from tqdm import tqdm

        from ex2_gym.bench.run import EpisodeFailedError

        try:
            with tqdm(total=len(episodes), initial=len(done), unit="ep", desc=name, dynamic_ncols=True) as bar:
                for summary in run_episodes(spec, todo, out, args.workers, args.batch, args.backend,
                                            args.ray_address):
                    bar.update(1)
                    bar.set_postfix(surprisal=f"{summary['surprisal']:.2f}", area=f"{summary['area']:.0f}")
        except EpisodeFailedError as exc:
            return fail(str(exc))
    records = [read_record(record_path(out, ep.id)) for ep in episodes]

    from ex2_gym.bench.html import write_run_report
    from ex2_gym.bench.report import PublishRefusedError, publish, run_markdown, score_records, trajectory_figure
    from ex2_gym.metrics.records import write_json

    results = score_records(name, records, track)
    results["set_episodes"] = len(all_episodes)
    if args.captioner:
        from ex2_gym.bench.report import speech_summary

        results["speech"] = speech_summary(records, out)
    write_json(results, out / "results.json")
    md = run_markdown(results, records)
    (out / "table.md").write_text(md + "\n")
    trajectory_figure(records, out / "trajectories.png", load=spec.load_scene)
    if args.captioner:
        from ex2_gym.bench.report import captioned_views_figure

        captioned_views_figure(records, out / "captions.png", load=spec.load_scene)
    report = write_run_report(out, results, records, load=spec.load_scene)
    print(md)
    print(f"\nwrote {out / 'results.json'}, {out / 'table.md'}, {out / 'trajectories.png'}, {report}")
    if args.leaderboard:
        try:
            print(f"updated {publish(out / 'results.json', results, doc, len(all_episodes), report=report)}")
        except PublishRefusedError as exc:
            return fail(f"--leaderboard: {exc}; the published results are unchanged")
    return 0


if __name__ == "__main__":
    sys.exit(main())
