"""The package's layering: no import cycle between the subpackages and top-level modules of
``ex2_gym`` (function-level imports included), and the library never imports ``baselines``."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ex2_gym"


def _unit(module: str) -> str:
    """``ex2_gym.evaluation.run`` -> ``ex2_gym.evaluation``: a subpackage or a top-level module."""
    return ".".join(module.split(".")[:2])


def _imports() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        src = _unit(module)
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else \
                [a.name for a in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                if name.split(".")[0] in ("ex2_gym", "baselines"):
                    edges.setdefault(src, set()).add(_unit(name) if name != "ex2_gym" else "ex2_gym")
    return edges


def test_no_import_cycle_between_subpackages():
    edges = _imports()

    def reaches(a: str, b: str, seen: set[str]) -> bool:
        for n in edges.get(a, ()):
            if n == b or (n not in seen and (seen.add(n) or reaches(n, b, seen))):
                return True
        return False

    cycles = sorted((a, b) for a, targets in edges.items() for b in targets
                    if b not in (a, "ex2_gym") and reaches(b, a, set()))
    assert not cycles, f"subpackages importing each other (a -> b -> ... -> a): {cycles}"


def test_the_library_never_imports_the_baselines():
    assert not [a for a, targets in _imports().items() if any(t.startswith("baselines") for t in targets)]
