"""Run a command-line entry point in this process, as a subprocess would see it: its ``main(argv)``
with stdout and stderr captured, ``SystemExit`` turned into the exit code, the current folder
and ``sys.path`` set for the call. Cheaper than a subprocess by the interpreter's start-up and
every import; the suite keeps a few real subprocess tests for what only a fresh process shows."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path


@contextlib.contextmanager
def _in(cwd: str | os.PathLike[str] | None, path: list[str]) -> Iterator[None]:
    old_cwd, old_path = os.getcwd(), list(sys.path)
    try:
        if cwd is not None:
            os.chdir(cwd)
        sys.path[:0] = path
        yield
    finally:
        os.chdir(old_cwd)
        sys.path[:] = old_path


def run_cli(main: Callable[[list[str]], int | None], *args: str, cwd: str | os.PathLike[str] | None = None,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``main(list(args))`` as ``subprocess.run(..., capture_output=True, text=True)`` returns it;
    ``env``'s ``PYTHONPATH`` (if any) goes in front of ``sys.path``."""
    extra = [p for p in (env or {}).get("PYTHONPATH", "").split(os.pathsep) if p and p not in sys.path]
    out, err = io.StringIO(), io.StringIO()
    with _in(cwd, [str(Path(p)) for p in extra]), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(list(args), code or 0, out.getvalue(), err.getvalue())
