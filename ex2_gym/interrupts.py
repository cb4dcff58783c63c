"""Ctrl-C and SIGTERM in the commands: one line saying what was kept, never a traceback."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import TypeVar

#: The longest episode (steps) and the most episodes per scene a set may ask for: far beyond the
#: paper's 1,000 steps, so that a typo (``steps: 10**30``) is refused instead of running forever.
MAX_EPISODE_STEPS = 100_000
MAX_EPISODES_PER_SCENE = 10_000

F = TypeVar("F", bound=Callable[..., int])


def one_line_interrupt(prog: str, kept: str) -> Callable[[F], F]:
    """Wrap a command's ``main``: Ctrl-C (or a second one, where the first stops it cleanly)
    ends it with ``"<prog>: interrupted; <kept>"`` on stderr and exit code 130."""

    def wrap(main: F) -> F:
        @functools.wraps(main)
        def run(*args: object, **kwargs: object) -> int:
            try:
                return main(*args, **kwargs)
            except KeyboardInterrupt:
                print(f"{prog}: interrupted; {kept}", file=sys.stderr)
                return 130

        return run  # type: ignore[return-value]

    return wrap


__all__ = ["MAX_EPISODES_PER_SCENE", "MAX_EPISODE_STEPS", "one_line_interrupt"]
