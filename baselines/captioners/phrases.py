"""Words and sentence templates of the reference captioners, and their frozen training-house
statistics (``reference.json``, written by ``python benchmark/captioner_reference.py``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final

#: mpcat40 speaker-category name -> (singular, plural) as a person would say them.
WORDS: Final[dict[str, tuple[str, str]]] = {
    "chair": ("chair", "chairs"), "table": ("table", "tables"), "picture": ("picture", "pictures"),
    "cabinet": ("cabinet", "cabinets"), "cushion": ("cushion", "cushions"), "sofa": ("sofa", "sofas"),
    "bed": ("bed", "beds"), "chest_of_drawers": ("chest of drawers", "chests of drawers"),
    "plant": ("plant", "plants"), "sink": ("sink", "sinks"), "toilet": ("toilet", "toilets"),
    "stool": ("stool", "stools"), "towel": ("towel", "towels"), "tv_monitor": ("tv monitor", "tv monitors"),
    "bathtub": ("bathtub", "bathtubs"),
}
_NUMBERS: Final[tuple[str, ...]] = ("no", "a", "two", "three", "four", "five", "six", "seven", "eight", "nine")

#: Templates by the number of things named (1, 2, 3); ``{0}``... are noun phrases.
TEMPLATES: Final[dict[int, tuple[str, ...]]] = {
    0: ("a view of a room", "part of a room", "a room of the house"),
    1: ("a room with {0}", "there is {0} here", "{0} in the room", "a close view of {0}"),
    2: ("{0} next to {1}", "a room with {0} and {1}", "there are {0} and {1}", "{0} near {1}"),
    3: ("a room with {0}, {1} and {2}", "{0} and {1} beside {2}", "there are {0}, {1} and {2}"),
}
REFERENCE_PATH: Final[Path] = Path(__file__).parent / "reference.json"


def noun_phrase(category: str, count: int) -> str:
    """``("chair", 2)`` -> ``"two chairs"``; ``("chair", 1)`` -> ``"a chair"``."""
    one, many = WORDS[category]
    if count == 1:
        return ("an " if one[0] in "aeiou" else "a ") + one
    return f"{_NUMBERS[count] if count < len(_NUMBERS) else 'many'} {many}"


def sentence(phrases: list[str], choice: int) -> str:
    """The ``choice``-th template (modulo their number) for ``len(phrases)`` noun phrases."""
    options = TEMPLATES[min(len(phrases), 3)]
    return options[choice % len(options)].format(*phrases[:3])


def reference_statistics(path: Path = REFERENCE_PATH) -> dict[str, Any]:
    """The frozen training-house statistics: the most common oracle caption and the categories
    seen most often (see ``benchmark/captioner_reference.py``)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found; write it from a checkout: python "
                                "benchmark/captioner_reference.py")
    return json.loads(path.read_text())
