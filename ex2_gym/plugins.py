"""Loading user code by spec (agents, captioners): ``module`` or ``module:factory``, a module
importable as it is or found in the current folder (as ``python -m`` finds it), or a file,
``path/to/agent.py`` or ``path/to/agent.py:factory``."""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

_ADDED: list[str] = []  # folders this process put on sys.path to import a plugin


def plugin_search_path() -> list[str]:
    """The folders :func:`import_factory` added to ``sys.path`` in this process (the current
    folder, a plugin file's folder), for workers that do not inherit ``sys.path`` (Ray's)."""
    return list(_ADDED)


def _add_to_path(folder: str) -> None:
    if folder not in sys.path:
        sys.path.append(folder)  # after the installed packages: a local file never shadows them
        _ADDED.append(folder)


def _import_file(path: Path) -> ModuleType:
    """Import the Python file ``path`` under a name unique to its resolved path; its folder goes
    on ``sys.path`` so that it can import the modules beside it."""
    resolved = path.resolve()
    name = f"_ex2_plugin_{resolved.stem}_{hashlib.sha1(str(resolved).encode()).hexdigest()[:10]}"
    if name in sys.modules:
        return sys.modules[name]
    _add_to_path(str(resolved.parent))
    spec = importlib.util.spec_from_file_location(name, resolved)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _import(module_name: str) -> ModuleType:
    """``module_name`` imported as it is, or else from the current folder when it is there."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        top = module_name.split(".")[0]
        here = Path.cwd()
        if exc.name != top or not ((here / f"{top}.py").is_file() or (here / top).is_dir()):
            raise
    _add_to_path(str(here))
    return importlib.import_module(module_name)


class PluginLoadError(ValueError):
    """A spec that names nothing loadable: says what was tried and how to fix it."""


def spec_name(spec: str) -> str:
    """A short name for a spec: its factory (``baselines.controls:spin`` → ``spin``), else the
    module's last part (``baselines.ex2`` → ``ex2``) or the file's stem (``a/my_agent.py`` →
    ``my_agent``)."""
    module, _, factory = spec.partition(":")
    if factory:
        return factory
    return Path(module).stem if module.endswith(".py") else module.split(".")[-1]


def import_factory(spec: str, flag: str, default: str, hint: str,
                   error: type[PluginLoadError] = PluginLoadError) -> Callable[..., Any]:
    """The callable ``factory`` of ``module:factory`` or ``file.py:factory`` (``default`` when
    only the module or file is given); errors name ``flag``, the spec and ``hint`` (what such a
    module defines)."""
    module_name, _, attr = spec.partition(":")
    if not module_name:
        raise error(f"{flag} {spec!r}: expected a module path like baselines.ex2, module:factory "
                    "or a file like path/to/agent.py")
    if ("/" in module_name or os.sep in module_name) and Path(module_name).is_dir():
        raise error(f"{flag} {spec!r} is a folder; pass the module's file ({flag} {module_name.rstrip('/')}/agent.py) "
                    "or a module path (baselines.ex2)")
    is_file = module_name.endswith(".py")
    if is_file and not Path(module_name).is_file():
        raise error(f"{flag} {spec!r}: no file {module_name!r} (from {os.getcwd()}); check the path")
    try:
        module = _import_file(Path(module_name)) if is_file else _import(module_name)
    except ImportError as exc:
        missing = getattr(exc, "name", None)
        # a file, or a module that was found and imports something missing
        if is_file or (missing and not f"{module_name}.".startswith(f"{missing}.")):
            fix = f"; the module needs {missing!r}: install it" if missing else ""
        else:
            fix = ("; install it, put the folder that holds it on PYTHONPATH, run from that folder, or pass the "
                   f"file: {flag} path/to/{module_name.split('.')[-1]}.py")
        raise error(f"{flag} {spec!r}: cannot import {module_name!r} ({exc}){fix}") from None
    except SyntaxError as exc:
        raise error(f"{flag} {spec!r}: {exc.filename}:{exc.lineno}: syntax error ({exc.msg}); fix the module") from None
    except SystemExit as exc:  # sys.exit (or os._exit under exits_refused) is the module's failure, not ours
        raise error(f"{flag} {spec!r}: importing {module_name!r} {exit_cause(exc)}; a plugin module must not "
                    "end the process: fix the module") from None
    except Exception as exc:  # the module's own code raised while importing
        raise error(f"{flag} {spec!r}: importing {module_name!r} raised {type(exc).__name__}: {exc}"
                    f"{_where(exc)}; fix the module") from None
    name = attr or default
    factory: Callable[..., Any] | None = getattr(module, name, None)
    if not callable(factory):
        if getattr(module, "__file__", None) is None and hasattr(module, "__path__"):  # a namespace package
            raise error(f"{flag} {spec!r}: {module_name!r} is a folder, not a module; pass the module's file "
                        f"({flag} {module_name.replace('.', '/')}/NAME.py) or its dotted name "
                        f"({flag} {module_name}.NAME)")
        raise error(f"{flag} {spec!r}: module {module_name!r} has no callable {name!r}; {hint}")
    return factory


def call_factory(factory: Callable[..., Any], spec: str, flag: str, option_flag: str, options: dict[str, Any],
                 error: type[PluginLoadError] = PluginLoadError) -> Any:
    """``factory(**options)``; a bad option or an exception inside the factory becomes ``error``
    naming the spec, the options and where it was raised."""
    import inspect

    try:
        inspect.signature(factory).bind(**options)
    except TypeError as exc:
        raise error(f"{flag} {spec!r}: bad {option_flag} {options!r} ({exc})") from None
    except ValueError:  # no signature (a builtin): let the call decide
        pass
    try:
        return factory(**options)
    except SystemExit as exc:
        raise error(f"{flag} {spec!r}: {getattr(factory, '__name__', 'the factory')}(**{options!r}) "
                    f"{exit_cause(exc)}; a plugin must not end the process") from None
    except Exception as exc:
        raise error(f"{flag} {spec!r}: {getattr(factory, '__name__', 'the factory')}(**{options!r}) raised "
                    f"{type(exc).__name__}: {exc}{_where(exc)}") from None


class PluginExit(SystemExit):
    """``os._exit(code)`` called by plugin code while :func:`exits_refused` holds: raised
    instead of ending the process at once (with no results and, for code 0, a success status)."""


def exit_cause(exc: SystemExit) -> str:
    """How plugin code tried to end the process: ``called os._exit(0)`` or ``called sys.exit(1)``."""
    return f"called {'os._exit' if isinstance(exc, PluginExit) else 'sys.exit'}({exc.code!r})"


@contextlib.contextmanager
def exits_refused() -> Iterator[None]:
    """While the bench runs plugins in its own process (``--workers 1``, and every import and
    factory call): ``os._exit`` raises :class:`PluginExit` instead of ending the process, so
    the bench reports the plugin's exit as its failure (exit status 2) rather than leaving with
    the plugin's status and no message. Restored on leaving; worker processes that the bench
    spawns are watched from outside instead (a worker that ends is a failed batch)."""
    import posix

    real = os._exit

    def refuse(code: int) -> NoReturn:
        raise PluginExit(code)

    os._exit = posix._exit = refuse  # type: ignore[assignment]
    try:
        yield
    finally:
        os._exit = posix._exit = real


def with_default_device(factory: Callable[..., Any], options: dict[str, Any], device: str | None) -> dict[str, Any]:
    """``options`` plus ``device=device`` (``ex2-bench --device``) for a factory that has a
    ``device`` parameter, unless ``options`` set one already."""
    import inspect

    if device is None or "device" in options:
        return options
    try:
        takes = "device" in inspect.signature(factory).parameters
    except (TypeError, ValueError):  # no signature (a builtin)
        return options
    return options | {"device": device} if takes else options


def _where(exc: BaseException) -> str:
    """`` (at file:line)`` of the innermost frame of ``exc``'s traceback."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    return f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""

