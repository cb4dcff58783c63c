"""The mpcat40 object taxonomy and the speaker categories.

Every instance in every scene carries one mpcat40 category: the 42-row table that
Matterport3D (Chang et al., 3DV 2017) defines in ``mpcat40.tsv`` and that Habitat, the eX²
paper (Bigazzi et al., ICPR 2020, Section IV) and most embodied-AI benchmarks use. Indices
0 (void) and 41 (unlabeled) are not object categories.

The speaker policies and the coverage scorer count the 15 object categories of
:data:`SPEAKER_CATEGORIES`, leaving contextual ones (wall, floor, ceiling, door, window, ...)
out, as in the paper's Section IV-B.
"""

from __future__ import annotations

from typing import Final

#: The mpcat40 table: index -> name, in Matterport3D's order.
MPCAT40: Final[tuple[str, ...]] = (
    "void",
    "wall",
    "floor",
    "chair",
    "door",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "window",
    "sofa",
    "bed",
    "curtain",
    "chest_of_drawers",
    "plant",
    "sink",
    "stairs",
    "ceiling",
    "toilet",
    "stool",
    "towel",
    "mirror",
    "tv_monitor",
    "shower",
    "column",
    "bathtub",
    "counter",
    "fireplace",
    "lighting",
    "beam",
    "railing",
    "shelving",
    "blinds",
    "gym_equipment",
    "seating",
    "board_panel",
    "furniture",
    "appliances",
    "clothes",
    "objects",
    "misc",
    "unlabeled",
)

NUM_CATEGORIES: Final[int] = len(MPCAT40)  # 42
VOID: Final[int] = 0
UNLABELED: Final[int] = 41

#: name -> index
CATEGORY_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(MPCAT40)}

#: Categories that describe the room rather than an object in it.
CONTEXTUAL_CATEGORIES: Final[frozenset[str]] = frozenset(
    {"void", "wall", "floor", "ceiling", "door", "window", "stairs", "column", "beam",
     "railing", "misc", "unlabeled"}
)

#: The 15 object categories counted by the object-driven speaker and the coverage scorer.
SPEAKER_CATEGORIES: Final[tuple[str, ...]] = (
    "chair",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "sofa",
    "bed",
    "chest_of_drawers",
    "plant",
    "sink",
    "toilet",
    "stool",
    "towel",
    "tv_monitor",
    "bathtub",
)

#: Every object category of mpcat40 (1..40 minus the contextual ones).
OBJECT_CATEGORIES: Final[tuple[str, ...]] = tuple(
    name for name in MPCAT40[1:41] if name not in CONTEXTUAL_CATEGORIES
)

#: Display colours for semantic views (RGB, 0-255); a fixed, distinct colour per index.
_PALETTE_HEX: Final[tuple[str, ...]] = (
    "000000", "aec7e8", "708090", "98df8a", "c5b0d5", "ff7f0e", "d62728", "1f77b4",
    "bcbd22", "ff9896", "2ca02c", "e377c2", "de9ed6", "9467bd", "8ca252", "843c39",
    "9edae5", "9c9ede", "e7969c", "637939", "8c564b", "dbdb8d", "d6616b", "cedb9c",
    "e7ba52", "393b79", "a55194", "ad494a", "b5cf6b", "5254a3", "bd9e39", "c49c94",
    "f7b6d2", "6b6ecf", "ffbb78", "c7c7c7", "8c6d31", "e7cb94", "ce6dbd", "17becf",
    "7f7f7f", "ffffff",
)
PALETTE: Final[tuple[tuple[int, int, int], ...]] = tuple(
    (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)) for h in _PALETTE_HEX
)


def category_index(name: str) -> int:
    """Return the mpcat40 index of ``name``; raise ``ValueError`` naming the allowed names."""
    try:
        return CATEGORY_INDEX[name]
    except KeyError:
        raise ValueError(
            f"unknown mpcat40 category {name!r}; expected one of: {', '.join(MPCAT40)}"
        ) from None


def speaker_category_indices(names: tuple[str, ...] = SPEAKER_CATEGORIES) -> tuple[int, ...]:
    """The mpcat40 indices of a set of speaker categories (default: the paper's 15)."""
    return tuple(category_index(n) for n in names)
