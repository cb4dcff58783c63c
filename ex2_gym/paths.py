"""Output paths: what stops a command from writing where its user pointed it, found before any
work, so that no output fails after others were written (every command's ``-o`` / ``--out``)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["output_file_problem", "write_atomic"]


def write_atomic(path: Path, data: str | bytes) -> Path:
    """Write ``path`` whole or not at all: into a temporary file of its own beside it (a fresh,
    unique name, so no file of the user's is overwritten or removed), renamed over ``path``;
    on failure only that temporary file is removed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:100]}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(name, 0o666 & ~umask)  # as an ordinary write would create it (mkstemp gives 0600)
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    return path


def output_file_problem(path: Path, flag: str = "-o", folder_ok: bool = False) -> str | None:
    """What stops a command from writing the file ``path`` (``None`` if nothing does), checked
    before any work: a folder where the file goes (unless ``folder_ok``: the command then writes
    into it), a file where one of its folders goes, or a name the file system refuses. ``flag``
    names the argument in the message."""
    shown = f"{flag} {str(path)[:120]!r}"
    try:
        if path.is_dir() and not folder_ok:
            return f"{shown} is a folder; name the file to write (e.g. {flag} {path / ('out' + path.suffix)})"
        parent = next((q for q in path.parents if q.exists()), None)
        if parent is not None and not parent.is_dir():
            return f"{shown}: {parent} is a file, not a folder; pass a path in a folder"
        too_long = next((part for part in path.parts if len(part.encode("utf-8", "surrogateescape")) > 255), None)
        if too_long is not None:
            return (f"{shown}: the name {too_long[:40]!r}... is {len(too_long)} characters, over the 255 a file "
                    "name may have")
        problem = _write_problem(path if path.is_dir() else parent or Path("."), path if path.is_file() else None)
        if problem:
            return f"{shown}: cannot write there ({problem}); pass a path you can write to"
    except OSError as exc:
        return f"{shown}: cannot write there ({exc.strerror})"
    return None


#: Bytes a write check writes (and removes) where an output goes, so that a full disk shows too.
PROBE_BYTES = 64 * 1024


def _write_problem(folder: Path, existing: Path | None) -> str | None:
    """Why nothing can be written in ``folder`` (or over ``existing``), or None: a file of its
    own is created there, written, synced and removed; the existing file is opened to append
    (nothing written), which an immutable or read-only file refuses."""
    import errno

    reasons = {errno.EROFS: "a read-only file system", errno.ENOSPC: "no space left on the device",
               errno.EDQUOT: "the disk quota is used up", errno.EACCES: "permission denied",
               errno.EPERM: "not permitted: the folder or file is immutable, or not yours"}
    try:
        if existing is not None:
            with existing.open("ab"):
                pass
        fd, name = tempfile.mkstemp(dir=folder, prefix=".ex2-write-check-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(b"\0" * PROBE_BYTES)
                f.flush()
                os.fsync(f.fileno())
        finally:
            Path(name).unlink(missing_ok=True)
    except OSError as exc:
        return reasons.get(exc.errno or 0, exc.strerror or str(exc))
    return None
