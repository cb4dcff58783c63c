"""Stopping a long training without losing it: SIGINT (Ctrl-C) or SIGTERM (a session's end, a
scheduler's preemption) asks the loop to finish the unit of work in progress, write its
checkpoint and stop; the same command resumes from there. Used by ``ex2-train`` (after the PPO
rollout and update in progress) and ``ex2-captions`` (after the batch in progress)."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path


class TrainingStopped(Exception):  # noqa: N818 (not an error: the run stopped as asked)
    """A run stopped by SIGINT or SIGTERM after writing its checkpoint; the same command resumes it.
    A command-line entry point exits with ``128 + signum``, the shell's code for that signal."""

    def __init__(self, checkpoint: Path, signum: int) -> None:
        super().__init__(f"{signal.Signals(signum).name}: stopped after saving {checkpoint}; "
                         "rerun the same command to resume")
        self.signum = signum


@contextlib.contextmanager
def stop_requests(after: str = "this batch") -> Iterator[list[int]]:
    """Within the block, SIGINT and SIGTERM append their number to the yielded list instead of
    killing the process, so that the loop saves its checkpoint ``after`` the work in progress; a
    second signal raises :class:`KeyboardInterrupt` at once. Outside the main thread (where
    handlers cannot be installed) the list stays empty and signals act as usual."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum: int, frame: object) -> None:
        if received:
            raise KeyboardInterrupt
        received.append(signum)
        print(f"\n{signal.Signals(signum).name}: saving a checkpoint after {after} "
              "(signal again to stop without saving)", file=sys.stderr, flush=True)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


__all__ = ["TrainingStopped", "stop_requests"]
