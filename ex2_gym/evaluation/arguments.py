"""What ``ex2-bench`` and its subcommands share: names that become file names, ``KEY=VALUE``
options, the round-robin subset of a set, the run folder's checks, and the error that ends a
command with one line."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

if TYPE_CHECKING:
    from ex2_gym.evaluation.episodes import Episode


class UsageError(ValueError):
    """A bad argument, input file or run folder: the command prints the message as one line and exits 2."""


#: Names that may become file names: row names, episode-set names.
SAFE_NAME = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]*")
#: The most worker processes (or Ray actors) a run or replay starts, and the most episodes one
#: worker steps in lockstep: far beyond any machine here.
MAX_WORKERS: Final[int] = 1024


def workers_problem(workers: int, batch: int) -> str | None:
    """What is wrong with ``--workers`` and ``--batch``, or None."""
    if not 1 <= workers <= MAX_WORKERS:
        return f"--workers {workers:.3g}: expected 1 to {MAX_WORKERS} worker processes"
    if not 1 <= batch <= MAX_WORKERS:
        return f"--batch {batch:.3g}: expected 1 to {MAX_WORKERS} episodes in lockstep per worker (each holds an env)"
    return None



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


#: What ``--leaderboard`` (gone) now answers: publishing is a repository script.
LEADERBOARD_MOVED: Final[str] = (
    "--leaderboard is not part of the installed package (it wrote into the checkout): replay the submission with "
    "ex2-bench score, then publish it from the checkout with python benchmark/publish.py SUB (which replays it afresh)")

#: What a run folder holds: the files ``ex2-bench`` and ``ex2-bench score`` write, and the
#: folders they write into.
RUN_FILES: Final[tuple[str, ...]] = ("run.json", "results.json", "table.md", "trajectories.png", "captions.png",
                                      "report.html")
RUN_FOLDERS: Final[tuple[str, ...]] = ("records", "speech")


def output_folder_problem(out: Path) -> str | None:
    """Create the run folder ``out``; what is wrong with it (``None`` if it is usable): checked
    before any work, so that no output fails after others were written."""
    from ex2_gym.paths import output_file_problem

    problem = output_file_problem(out, "--out", folder_ok=True)
    if problem:
        return problem
    try:
        if out.exists() and not out.is_dir():
            return f"--out {str(out)!r} is a file; pass a folder (it is created if missing)"
        if out.is_dir() and not (out / "run.json").exists() and not (out / "records").is_dir() and any(out.iterdir()):
            return (f"--out {str(out)!r} holds files but no run.json or records/, so it is not a run folder; pass a "
                    "new or empty folder (nothing in it was changed)")
        in_the_way = [f"{name}/ is a folder" for name in RUN_FILES if (out / name).is_dir()] + \
            [f"{name} is a file" for name in RUN_FOLDERS if (out / name).exists() and not (out / name).is_dir()]
        if in_the_way:
            return (f"--out {str(out)!r}: {', '.join(in_the_way)}, where the run writes "
                    f"{'a file' if in_the_way[0].endswith('folder') else 'a folder'}; move it out of the way")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".ex2-write-test{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        return f"--out {str(out)[:80]!r}: cannot write there ({exc.strerror}); pass a folder you can write to"
    return None


__all__ = ["LEADERBOARD_MOVED", "SAFE_NAME", "UsageError", "output_folder_problem", "parse_options", "round_robin"]
