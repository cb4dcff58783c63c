"""Procedural semantic houses: the built-in default scenes.

A house is a pure function of its split, its index and :data:`GENERATOR_VERSION`:

1. **Layout.** A rectangular footprint is split recursively (binary space partitioning) into
   3 to 8 rectangular rooms; sometimes a corner room is dropped to give an L-shaped house.
2. **Rooms.** Types are assigned by size and shape (the largest is the living room, the
   smallest a bathroom, long narrow rooms are hallways). Doorways join rooms along a random
   spanning tree of the adjacency graph plus a few extra doors, so every room is reachable.
3. **Shell.** Each room gets its own floor, ceiling and four wall slabs with openings for
   doorways (framed, labelled ``door``) and windows on exterior walls (labelled ``window``).
4. **Furniture.** Items are drawn per room type from :data:`ROOM_CONTENTS` and placed against
   walls or freely by rejection sampling: footprints never overlap, keep doorways clear, and
   each placement must leave the room's doorways connected for the agent's body.
5. **Navigable map** by raycasting the finished mesh (``ex2_gym.scenes.navmap``); a house whose
   rooms are not all reachable, or whose navigable area falls outside
   :data:`NAVIGABLE_AREA`, is regenerated from the next attempt seed.

Splits: ``train`` 61, ``val`` 11, ``test`` 18 houses (Matterport3D's split sizes), named like
``test/07``.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from scipy.ndimage import label

from ex2_gym.scenes import furniture as fu
from ex2_gym.scenes.geometry import (
    FLOORBOARD,
    PLAIN,
    PLASTER,
    SMALL_TILES,
    TILES,
    WOOD,
    Frame,
    MeshBuilder,
)
from ex2_gym.scenes.navmap import build_navmap
from ex2_gym.scenes.scene import Instance, Room, Scene, largest_component
from ex2_gym.taxonomy import category_index

GENERATOR_VERSION: Final[int] = 1
SPLITS: Final[dict[str, int]] = {"train": 61, "val": 11, "test": 18}

WALL_T: Final[float] = 0.06  # thickness of one room's wall slab (a shared wall is two slabs)
DOOR_H: Final[float] = 2.1
MIN_ROOM: Final[float] = 2.6
NAVIGABLE_AREA: Final[tuple[float, float]] = (55.0, 290.0)  # m², a margin inside 50..300
CLEAR: Final[float] = 0.22  # body radius plus a margin, for the placement connectivity check


@dataclass(frozen=True)
class Rect:
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def w(self) -> float:
        return self.x1 - self.x0

    @property
    def d(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.w * self.d

    def overlaps(self, o: Rect, gap: float = 0.0) -> bool:
        return (self.x0 < o.x1 + gap and o.x0 < self.x1 + gap
                and self.y0 < o.y1 + gap and o.y0 < self.y1 + gap)

    def inside(self, o: Rect) -> bool:
        return (self.x0 >= o.x0 - 1e-9 and self.y0 >= o.y0 - 1e-9
                and self.x1 <= o.x1 + 1e-9 and self.y1 <= o.y1 + 1e-9)


@dataclass
class Door:
    rooms: tuple[int, int]
    vertical: bool  # the shared wall is the line x = const
    line: float
    s0: float
    s1: float


@dataclass
class Opening:
    s0: float
    s1: float
    z0: float
    z1: float


# -- 1-2. layout ----------------------------------------------------------------------------
def _split_rooms(rng: np.random.Generator, n: int, outer: Rect) -> list[Rect]:
    leaves = [outer]
    for _ in range(200):
        if len(leaves) >= n:
            break
        weights = np.array([r.area ** 2 for r in leaves])
        i = int(rng.choice(len(leaves), p=weights / weights.sum()))
        r = leaves[i]
        axes = ["x", "y"] if r.w >= r.d else ["y", "x"]
        if rng.random() < 0.25:
            axes.reverse()
        for axis in axes:
            size = r.w if axis == "x" else r.d
            if size < 2 * MIN_ROOM:
                continue
            cut = float(np.clip(rng.uniform(0.3, 0.7) * size, MIN_ROOM, size - MIN_ROOM))
            cut = round(cut * 20) / 20
            if axis == "x":
                a, b = Rect(r.x0, r.y0, r.x0 + cut, r.y1), Rect(r.x0 + cut, r.y0, r.x1, r.y1)
            else:
                a, b = Rect(r.x0, r.y0, r.x1, r.y0 + cut), Rect(r.x0, r.y0 + cut, r.x1, r.y1)
            leaves[i:i + 1] = [a, b]
            break
    return leaves


def _shared(a: Rect, b: Rect) -> tuple[bool, float, float, float] | None:
    """The wall segment two rooms share: (vertical, line, s0, s1), or None."""
    eps = 1e-6
    for vertical, la, lb in ((True, a.x1, b.x0), (True, a.x0, b.x1), (False, a.y1, b.y0),
                             (False, a.y0, b.y1)):
        if abs(la - lb) < eps:
            lo = max(a.y0, b.y0) if vertical else max(a.x0, b.x0)
            hi = min(a.y1, b.y1) if vertical else min(a.x1, b.x1)
            if hi - lo > eps:
                return vertical, la, lo, hi
    return None


def _assign_types(rng: np.random.Generator, rooms: list[Rect]) -> list[str]:
    order = sorted(range(len(rooms)), key=lambda i: -rooms[i].area)
    types = [""] * len(rooms)
    types[order[0]] = "living_room"
    rest = order[1:]
    for i in rest:
        r = rooms[i]
        if max(r.w, r.d) / min(r.w, r.d) > 2.2 and min(r.w, r.d) < 3.0 and "hallway" not in types:
            types[i] = "hallway"
    free = [i for i in rest if not types[i]]
    if free:
        types[free[-1]] = "bathroom"  # the smallest
        free = free[:-1]
    pool = ["kitchen", "bedroom", "dining_room", "bedroom", "office", "bathroom", "bedroom"]
    if len(free) >= 2 and rng.random() < 0.3:
        pool[1], pool[2] = pool[2], pool[1]
    for k, i in enumerate(free):
        types[i] = pool[k] if k < len(pool) else "bedroom"
    return types


def _doors(rng: np.random.Generator, rooms: list[Rect], types: list[str]) -> list[Door] | None:
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            sh = _shared(rooms[i], rooms[j])
            if sh and sh[3] - sh[2] >= 1.35:
                edges.append((i, j, sh))
    # Random spanning tree (Kruskal on shuffled edges; bathrooms last so they stay leaves).
    order = sorted(rng.permutation(len(edges)), key=lambda e: "bathroom" in (types[edges[e][0]], types[edges[e][1]]))
    parent = list(range(len(rooms)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    doors = []
    for e in order:
        i, j, (vertical, line, lo, hi) = edges[e]
        joined = find(i) != find(j)
        bath = "bathroom" in (types[i], types[j])
        if joined or (not bath and rng.random() < 0.25):
            if joined:
                parent[find(i)] = find(j)
            w = float(rng.uniform(0.9, 1.0))
            c = float(rng.uniform(lo + w / 2 + 0.15, hi - w / 2 - 0.15))
            doors.append(Door((i, j), vertical, line, c - w / 2, c + w / 2))
    if len({find(i) for i in range(len(rooms))}) != 1:
        return None
    return doors


# -- 3. room plan and placement --------------------------------------------------------------
@dataclass
class RoomPlan:
    """One room under construction: its interior, what occupies it, and the placement check."""

    id: int
    type: str
    rect: Rect
    interior: Rect
    exterior_sides: dict[int, list[tuple[float, float]]]
    door_points: list[tuple[float, float]] = field(default_factory=list)
    keepout: list[Rect] = field(default_factory=list)
    footprints: list[Rect] = field(default_factory=list)
    spans: dict[int, list[Opening]] = field(default_factory=lambda: {k: [] for k in range(4)})

    GRID: float = 0.05

    def side_frame(self, side: int, s: float, depth: float = 0.0) -> Frame:
        """Frame on the inner wall surface of ``side`` at coordinate ``s``, facing into the room,
        moved ``depth`` into the room."""
        r = self.interior
        if side == 0:
            return Frame(s, r.y0 + depth, 0.0)
        if side == 1:
            return Frame(r.x1 - depth, s, math.pi / 2)
        if side == 2:
            return Frame(s, r.y1 - depth, math.pi)
        return Frame(r.x0 + depth, s, -math.pi / 2)

    def side_range(self, side: int) -> tuple[float, float]:
        r = self.interior
        return (r.x0, r.x1) if side in (0, 2) else (r.y0, r.y1)

    def wall_rect(self, side: int, s: float, w: float, d: float) -> Rect:
        r = self.interior
        if side == 0:
            return Rect(s - w / 2, r.y0, s + w / 2, r.y0 + d)
        if side == 1:
            return Rect(r.x1 - d, s - w / 2, r.x1, s + w / 2)
        if side == 2:
            return Rect(s - w / 2, r.y1 - d, s + w / 2, r.y1)
        return Rect(r.x0, s - w / 2, r.x0 + d, s + w / 2)

    def span_free(self, side: int, s0: float, s1: float, z0: float, z1: float) -> bool:
        return not any(o.s0 < s1 and s0 < o.s1 and o.z0 < z1 and z0 < o.z1 for o in self.spans[side])

    def connected_after(self, rect: Rect) -> bool:
        """Whether the doorways stay connected (and 30 % of the room reachable) with ``rect``
        blocked in addition to what is placed already."""
        g, r = self.GRID, self.interior
        nx, ny = max(1, int(r.w / g)), max(1, int(r.d / g))
        blocked = np.zeros((ny, nx), dtype=bool)
        blocked[:, :int(math.ceil(CLEAR / g))] = True
        blocked[:, nx - int(math.ceil(CLEAR / g)):] = True
        blocked[:int(math.ceil(CLEAR / g)), :] = True
        blocked[ny - int(math.ceil(CLEAR / g)):, :] = True
        for fp in self.footprints + [rect]:
            c0 = max(0, int((fp.x0 - CLEAR - r.x0) / g))
            c1 = min(nx, int(math.ceil((fp.x1 + CLEAR - r.x0) / g)))
            r0 = max(0, int((fp.y0 - CLEAR - r.y0) / g))
            r1 = min(ny, int(math.ceil((fp.y1 + CLEAR - r.y0) / g)))
            blocked[r0:r1, c0:c1] = True
        labels, n = label(~blocked)
        if n == 0:
            return False
        ids = set()
        for x, y in self.door_points:
            c = min(nx - 1, max(0, int((x - r.x0) / g)))
            rr = min(ny - 1, max(0, int((y - r.y0) / g)))
            ids.add(int(labels[rr, c]))
        if 0 in ids or len(ids) > 1:
            return False
        main = ids.pop() if ids else int(np.argmax(np.bincount(labels.ravel())[1:]) + 1)
        return (labels == main).sum() * g * g >= 0.3 * r.area

    def try_footprint(self, rect: Rect) -> bool:
        if not rect.inside(self.interior):
            return False
        if any(rect.overlaps(o, 0.03) for o in self.footprints) or any(
                rect.overlaps(k) for k in self.keepout):
            return False
        if not self.connected_after(rect):
            return False
        self.footprints.append(rect)
        return True


@dataclass(frozen=True)
class Item:
    """A furniture item of a room type: its model, where it goes and how big it is."""

    model: Callable[..., object]
    place: str  # "wall", "free", "corner", "mount"
    w: tuple[float, float]
    d: tuple[float, float]
    h: tuple[float, float]
    p: float = 1.0
    count: tuple[int, int] = (1, 1)


#: What each room type holds, in placement order (big things first). For ``mount`` items,
#: ``d`` is the height range of the bottom edge and ``h`` the height of the item.
ROOM_CONTENTS: Final[dict[str, tuple[Item, ...]]] = {
    "living_room": (
        Item(fu.sofa, "wall", (1.8, 2.4), (0.85, 0.95), (0.8, 0.9)),
        Item(fu.coffee_table, "free", (0.9, 1.2), (0.5, 0.7), (0.4, 0.45), 0.8),
        Item(fu.tv_stand, "wall", (1.3, 1.7), (0.42, 0.48), (1.3, 1.4), 0.8),
        Item(fu.armchair, "free", (0.75, 0.85), (0.75, 0.85), (0.8, 0.9), 0.7, (1, 2)),
        Item(fu.fireplace, "wall", (1.3, 1.6), (0.4, 0.45), (1.05, 1.2), 0.3),
        Item(fu.shelving, "wall", (0.8, 1.2), (0.3, 0.38), (1.7, 2.0), 0.7, (1, 2)),
        Item(fu.plant, "corner", (0.4, 0.55), (0.4, 0.55), (0.9, 1.4), 0.8, (1, 2)),
        Item(fu.floor_lamp, "corner", (0.35, 0.45), (0.35, 0.45), (1.5, 1.7), 0.6),
        Item(fu.seating_bench, "free", (0.5, 0.7), (0.5, 0.7), (0.4, 0.45), 0.3),
        Item(fu.column, "free", (0.3, 0.4), (0.3, 0.4), (2.5, 2.5), 0.1),
        Item(fu.picture, "mount", (0.5, 1.2), (1.3, 1.5), (0.4, 0.8), 1.0, (1, 3)),
    ),
    "kitchen": (
        Item(fu.kitchen_counter, "wall", (1.8, 3.2), (0.6, 0.62), (0.9, 0.92)),
        Item(fu.fridge, "wall", (0.65, 0.8), (0.65, 0.72), (1.75, 1.9)),
        Item(fu.stove, "wall", (0.6, 0.6), (0.6, 0.62), (0.9, 0.9), 0.9),
        Item(fu.island_with_stools, "free", (1.2, 1.6), (1.3, 1.45), (0.92, 0.92), 0.5),
        Item(fu.dining_set, "free", (1.9, 2.3), (1.9, 2.1), (0.75, 0.75), 0.3),
        Item(fu.low_cabinet, "wall", (0.8, 1.4), (0.45, 0.6), (0.85, 0.9), 0.4),
        Item(fu.plant, "corner", (0.3, 0.4), (0.3, 0.4), (0.6, 1.0), 0.3),
        Item(fu.picture, "mount", (0.4, 0.8), (1.4, 1.6), (0.3, 0.5), 0.5),
    ),
    "dining_room": (
        Item(fu.dining_set, "free", (2.2, 2.9), (1.9, 2.1), (0.75, 0.75)),
        Item(fu.low_cabinet, "wall", (1.2, 1.8), (0.42, 0.5), (0.8, 0.9), 0.7),
        Item(fu.shelving, "wall", (0.8, 1.0), (0.32, 0.38), (1.7, 1.9), 0.3),
        Item(fu.plant, "corner", (0.4, 0.55), (0.4, 0.55), (0.9, 1.4), 0.6, (1, 2)),
        Item(fu.floor_lamp, "corner", (0.35, 0.45), (0.35, 0.45), (1.5, 1.7), 0.3),
        Item(fu.picture, "mount", (0.6, 1.3), (1.3, 1.5), (0.4, 0.8), 1.0, (1, 2)),
    ),
    "bedroom": (
        Item(fu.bed_with_nightstands, "wall", (2.3, 2.9), (2.0, 2.1), (1.0, 1.2)),
        Item(fu.wardrobe, "wall", (1.0, 1.6), (0.58, 0.62), (1.9, 2.1), 0.8),
        Item(fu.chest_of_drawers, "wall", (0.8, 1.2), (0.45, 0.5), (0.75, 1.0), 0.6),
        Item(fu.chair, "free", (0.44, 0.46), (0.44, 0.46), (0.85, 0.95), 0.4),
        Item(fu.plant, "corner", (0.35, 0.5), (0.35, 0.5), (0.8, 1.2), 0.3),
        Item(fu.picture, "mount", (0.4, 1.0), (1.3, 1.5), (0.3, 0.7), 0.9, (1, 2)),
        Item(fu.mirror_wall, "mount", (0.4, 0.6), (0.4, 0.5), (1.3, 1.5), 0.35),
        Item(fu.wall_tv, "mount", (0.8, 1.1), (1.2, 1.3), (0.45, 0.6), 0.2),
    ),
    "bathroom": (
        Item(fu.bathtub, "corner", (1.5, 1.7), (0.7, 0.8), (0.55, 0.6), 0.6),
        Item(fu.shower, "corner", (0.85, 1.0), (0.85, 1.0), (2.0, 2.1), 0.6),
        Item(fu.toilet, "wall", (0.4, 0.45), (0.65, 0.72), (0.75, 0.8)),
        Item(fu.vanity, "wall", (0.6, 1.0), (0.48, 0.55), (0.86, 0.86)),
        Item(fu.washing_machine, "wall", (0.6, 0.6), (0.6, 0.62), (0.85, 0.88), 0.3),
        Item(fu.stool, "free", (0.3, 0.35), (0.3, 0.35), (0.45, 0.5), 0.3),
        Item(fu.towel, "mount", (0.4, 0.6), (0.9, 1.0), (0.55, 0.65), 1.0, (1, 2)),
        Item(fu.plant, "corner", (0.25, 0.35), (0.25, 0.35), (0.5, 0.8), 0.2),
    ),
    "office": (
        Item(fu.desk_setup, "wall", (1.2, 1.6), (1.2, 1.3), (0.75, 0.75)),
        Item(fu.shelving, "wall", (0.8, 1.2), (0.3, 0.38), (1.8, 2.0), 1.0, (1, 2)),
        Item(fu.low_cabinet, "wall", (0.6, 1.0), (0.45, 0.5), (0.7, 0.8), 0.5),
        Item(fu.treadmill, "free", (0.7, 0.8), (1.6, 1.8), (1.3, 1.3), 0.3),
        Item(fu.armchair, "free", (0.75, 0.85), (0.75, 0.85), (0.8, 0.9), 0.3),
        Item(fu.plant, "corner", (0.4, 0.5), (0.4, 0.5), (0.9, 1.3), 0.5),
        Item(fu.board_panel, "mount", (0.9, 1.5), (1.0, 1.1), (0.6, 0.9), 0.5),
        Item(fu.picture, "mount", (0.4, 0.9), (1.3, 1.5), (0.3, 0.6), 0.5),
    ),
    "hallway": (
        Item(fu.seating_bench, "wall", (0.9, 1.3), (0.38, 0.42), (0.45, 0.48), 0.6),
        Item(fu.coat_stand, "corner", (0.4, 0.45), (0.4, 0.45), (1.75, 1.85), 0.6),
        Item(fu.low_cabinet, "wall", (0.6, 1.0), (0.3, 0.38), (0.8, 0.9), 0.4),
        Item(fu.plant, "corner", (0.35, 0.45), (0.35, 0.45), (0.8, 1.2), 0.4),
        Item(fu.picture, "mount", (0.4, 0.9), (1.3, 1.5), (0.3, 0.6), 1.0, (1, 2)),
    ),
}

FLOOR_LOOK: Final[dict[str, tuple[tuple[tuple[float, float, float], ...], object]]] = {
    "living_room": (fu.WOODS, FLOORBOARD), "dining_room": (fu.WOODS, FLOORBOARD),
    "bedroom": (fu.WOODS + ((0.6, 0.55, 0.5),), FLOORBOARD), "office": (fu.WOODS, FLOORBOARD),
    "hallway": (fu.WOODS + ((0.55, 0.5, 0.45),), TILES),
    "kitchen": (((0.8, 0.78, 0.72), (0.45, 0.45, 0.47), (0.7, 0.55, 0.45)), TILES),
    "bathroom": (((0.9, 0.9, 0.9), (0.6, 0.7, 0.75), (0.35, 0.35, 0.38)), SMALL_TILES),
}
WALL_COLOURS: Final = ((0.9, 0.88, 0.82), (0.82, 0.86, 0.9), (0.88, 0.82, 0.75),
                       (0.8, 0.88, 0.8), (0.93, 0.93, 0.93), (0.85, 0.75, 0.7))


class _House:
    """Accumulates the mesh, the instance table and the room plans of one house."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.mesh = MeshBuilder()
        self.instances: list[Instance] = []

    def new_instance(self, category: str, raw_label: str, room: int) -> int:
        inst = Instance(len(self.instances) + 1, category_index(category), raw_label, room)
        self.instances.append(inst)
        return inst.id

    def ctx(self, room: int) -> fu.Ctx:
        return fu.Ctx(self.mesh, self.rng, lambda c, r: self.new_instance(c, r, room))


def _side_line(r: Rect, side: int) -> tuple[bool, float, float, float]:
    """(vertical, line, s0, s1) of a room's side on its outer rectangle."""
    return ((False, r.y0, r.x0, r.x1), (True, r.x1, r.y0, r.y1),
            (False, r.y1, r.x0, r.x1), (True, r.x0, r.y0, r.y1))[side]


def _build_shell(h: _House, plans: list[RoomPlan], doors: list[Door], ceiling: float) -> None:
    rng = h.rng
    for p in plans:
        c = h.ctx(p.id)
        r = p.rect
        look = FLOOR_LOOK[p.type]
        floor = h.new_instance("floor", "floor", p.id)
        h.mesh.box((r.x0, r.y0, -0.05), (r.x1, r.y1, 0.0), floor, c.mat(c.tint(look[0]), look[1]))  # type: ignore[arg-type]
        ceil = h.new_instance("ceiling", "ceiling", p.id)
        h.mesh.box((r.x0, r.y0, ceiling), (r.x1, r.y1, ceiling + 0.05), ceil, c.mat(c.tint(fu.WHITE, 0.02)))
        wall_mat = c.mat(c.tint(WALL_COLOURS, 0.04),
                         SMALL_TILES if p.type == "bathroom" and rng.random() < 0.5 else PLASTER)
        for side in range(4):
            vertical, line, s0, s1 = _side_line(r, side)
            openings: list[Opening] = []
            for dr in doors:
                if p.id in dr.rooms and dr.vertical == vertical and abs(dr.line - line) < 1e-6:
                    openings.append(Opening(dr.s0, dr.s1, 0.0, DOOR_H))
            # windows on the exterior parts of this side
            for e0, e1 in p.exterior_sides.get(side, []):
                if e1 - e0 < 1.5 or rng.random() < 0.25:
                    continue
                small = p.type in ("bathroom", "hallway")
                ww = float(rng.uniform(0.6, 0.8) if small else rng.uniform(0.9, min(1.8, e1 - e0 - 0.6)))
                cw = float(rng.uniform(e0 + ww / 2 + 0.3, e1 - ww / 2 - 0.3))
                sill = 1.3 if p.type == "bathroom" else float(rng.uniform(0.8, 1.0))
                top = min(ceiling - 0.3, 2.1)
                openings.append(Opening(cw - ww / 2, cw + ww / 2, sill, top))
                _window(h, p, side, cw, ww, sill, top)
            p.spans[side].extend(openings)
            wall = h.new_instance("wall", "wall", p.id)
            _wall_slab(h, r, side, openings, ceiling, wall, wall_mat)
    for dr in doors:
        _door_frame(h, dr, plans[dr.rooms[0]].id)
        for rid in dr.rooms:
            p = plans[rid]
            mid = (dr.s0 + dr.s1) / 2
            if dr.vertical:
                inside = 1 if p.rect.x0 >= dr.line - 1e-6 else -1
                p.door_points.append((dr.line + inside * (WALL_T + 0.3), mid))
                x0, x1 = sorted((dr.line, dr.line + inside * 0.9))
                p.keepout.append(Rect(x0, dr.s0 - 0.05, x1, dr.s1 + 0.05))
            else:
                inside = 1 if p.rect.y0 >= dr.line - 1e-6 else -1
                p.door_points.append((mid, dr.line + inside * (WALL_T + 0.3)))
                y0, y1 = sorted((dr.line, dr.line + inside * 0.9))
                p.keepout.append(Rect(dr.s0 - 0.05, y0, dr.s1 + 0.05, y1))


def _wall_slab(h: _House, r: Rect, side: int, openings: list[Opening], ceiling: float,
               inst: int, mat: int) -> None:
    """The room's wall slab on ``side``, as boxes around the openings."""
    vertical, line, s0, s1 = _side_line(r, side)
    if vertical:  # east/west slabs stop short of the corners the other two slabs cover
        s0, s1 = s0 + WALL_T, s1 - WALL_T
    inward = {0: 1, 1: -1, 2: -1, 3: 1}[side]
    a, b = sorted((line, line + inward * WALL_T))

    def piece(u0: float, u1: float, z0: float, z1: float) -> None:
        if u1 - u0 < 1e-4 or z1 - z0 < 1e-4:
            return
        if vertical:
            h.mesh.box((a, u0, z0), (b, u1, z1), inst, mat)
        else:
            h.mesh.box((u0, a, z0), (u1, b, z1), inst, mat)

    cursor = s0
    for o in sorted(openings, key=lambda o: o.s0):
        o0, o1 = max(o.s0, s0), min(o.s1, s1)
        piece(cursor, o0, 0.0, ceiling)
        piece(o0, o1, 0.0, o.z0)
        piece(o0, o1, o.z1, ceiling)
        cursor = o1
    piece(cursor, s1, 0.0, ceiling)


def _door_frame(h: _House, dr: Door, room: int) -> None:
    inst = h.new_instance("door", "door frame", room)
    c = h.ctx(room)
    m = c.mat(c.tint(fu.WOODS + (fu.WHITE,)), WOOD)
    a, b = dr.line - WALL_T - 0.015, dr.line + WALL_T + 0.015
    jamb = 0.05
    for u0, u1, z0, z1 in ((dr.s0, dr.s0 + jamb, 0.0, DOOR_H), (dr.s1 - jamb, dr.s1, 0.0, DOOR_H),
                           (dr.s0, dr.s1, DOOR_H - 0.06, DOOR_H)):
        if dr.vertical:
            h.mesh.box((a, u0, z0), (b, u1, z1), inst, m)
        else:
            h.mesh.box((u0, a, z0), (u1, b, z1), inst, m)


def _window(h: _House, p: RoomPlan, side: int, cw: float, ww: float, sill: float, top: float) -> None:
    """A window in the slab of ``side``: frame, mullion and a bright pane."""
    inst = h.new_instance("window", "window", p.id)
    c = h.ctx(p.id)
    frame = c.mat(c.tint((fu.WHITE, (0.35, 0.25, 0.2), (0.2, 0.2, 0.22))))
    pane = c.mat(c.tint(((0.72, 0.84, 0.95), (0.78, 0.88, 0.92)), 0.04), PLAIN)
    vertical, line, _, _ = _side_line(p.rect, side)
    inward = {0: 1, 1: -1, 2: -1, 3: 1}[side]
    a, b = sorted((line, line + inward * WALL_T))
    mid = (a + b) / 2
    f = 0.05
    parts = [(cw - ww / 2, cw + ww / 2, mid - 0.01, mid + 0.01, sill, top, pane),
             (cw - ww / 2, cw - ww / 2 + f, a, b, sill, top, frame),
             (cw + ww / 2 - f, cw + ww / 2, a, b, sill, top, frame),
             (cw - ww / 2 + f, cw + ww / 2 - f, a, b, sill, sill + f, frame),
             (cw - ww / 2 + f, cw + ww / 2 - f, a, b, top - f, top, frame),
             (cw - 0.02, cw + 0.02, mid - 0.02, mid + 0.02, sill + f, top - f, frame)]
    for u0, u1, v0, v1, z0, z1, m in parts:
        if vertical:
            h.mesh.box((v0, u0, z0), (v1, u1, z1), inst, m)
        else:
            h.mesh.box((u0, v0, z0), (u1, v1, z1), inst, m)
    # curtains (floor-standing, beside the window) or blinds (over its upper part)
    roll = h.rng.random()
    if p.type in ("living_room", "bedroom", "dining_room", "office") and roll < 0.6:
        panel = 0.3
        for s in (cw - ww / 2 - panel / 2 - 0.02, cw + ww / 2 + panel / 2 + 0.02):
            rect = p.wall_rect(side, s, panel, 0.1)
            if p.try_footprint(rect):
                ci = h.new_instance("curtain", "curtain", p.id)
                col = c.mat(c.tint(fu.FABRICS, 0.12), fu.FABRIC)
                fr = p.side_frame(side, s)
                h.mesh.box((-panel / 2, 0.01, 0.02), (panel / 2, 0.09, top + 0.15), ci, col, fr)
    elif roll < 0.85:
        bi = h.new_instance("blinds", "blinds", p.id)
        fr = p.side_frame(side, cw)
        h.mesh.box((-ww / 2 - 0.03, 0.005, top - (top - sill) * 0.45), (ww / 2 + 0.03, 0.03, top), bi,
                   c.mat(c.tint((fu.WHITE, (0.85, 0.8, 0.7)), 0.03), PLASTER), fr)


def _sample(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi)) if lo_hi[1] > lo_hi[0] else float(lo_hi[0])


def _place_item(h: _House, p: RoomPlan, item: Item) -> bool:
    rng = h.rng
    c = h.ctx(p.id)
    for _ in range(25):
        w, d, hh = _sample(rng, item.w), _sample(rng, item.d), _sample(rng, item.h)
        if item.place == "mount":
            side = int(rng.integers(4))
            lo, hi = p.side_range(side)
            if hi - lo < w + 0.3:
                continue
            s = float(rng.uniform(lo + w / 2 + 0.15, hi - w / 2 - 0.15))
            z0, z1 = d, d + hh
            if not p.span_free(side, s - w / 2 - 0.05, s + w / 2 + 0.05, z0 - 0.05, z1 + 0.05):
                continue
            p.spans[side].append(Opening(s - w / 2, s + w / 2, z0, z1))
            item.model(c, p.side_frame(side, s), w, z0, z1)
            return True
        if item.place == "free":
            yaw_k = int(rng.integers(4))
            fw, fd = (w, d) if yaw_k % 2 == 0 else (d, w)
            r = p.interior
            if r.w < fw + 0.9 or r.d < fd + 0.9:
                continue
            x = float(rng.uniform(r.x0 + fw / 2 + 0.45, r.x1 - fw / 2 - 0.45))
            y = float(rng.uniform(r.y0 + fd / 2 + 0.45, r.y1 - fd / 2 - 0.45))
            rect = Rect(x - fw / 2, y - fd / 2, x + fw / 2, y + fd / 2)
            if p.try_footprint(rect):
                item.model(c, Frame(x, y, yaw_k * math.pi / 2), w, d, hh)
                return True
            continue
        side = int(rng.integers(4))
        lo, hi = p.side_range(side)
        if hi - lo < w + 0.05:
            continue
        if item.place == "corner":
            s = lo + w / 2 + 0.01 if rng.random() < 0.5 else hi - w / 2 - 0.01
        else:
            s = float(rng.uniform(lo + w / 2 + 0.01, hi - w / 2 - 0.01))
        if not p.span_free(side, s - w / 2, s + w / 2, 0.0, hh):
            continue
        rect = p.wall_rect(side, s, w, d)
        if p.try_footprint(rect):
            p.spans[side].append(Opening(s - w / 2, s + w / 2, 0.0, hh))
            item.model(c, p.side_frame(side, s, d / 2), w, d, hh)
            return True
    return False


def _furnish(h: _House, p: RoomPlan, ceiling: float) -> None:
    rng = h.rng
    for item in ROOM_CONTENTS[p.type]:
        if rng.random() >= item.p:
            continue
        for _ in range(int(rng.integers(item.count[0], item.count[1] + 1))):
            _place_item(h, p, item)
    c = h.ctx(p.id)
    r = p.interior
    if p.type != "bathroom" and rng.random() < 0.8:
        fu.ceiling_light(c, Frame((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2), ceiling)
    if p.type == "living_room" and rng.random() < 0.3:
        n = int(r.w // 1.5)
        for k in range(1, n):
            inst = h.new_instance("beam", "ceiling beam", p.id)
            x = r.x0 + k * r.w / n
            h.mesh.box((x - 0.1, r.y0, ceiling - 0.22), (x + 0.1, r.y1, ceiling), inst,
                       c.mat(c.tint(fu.WOODS), WOOD))


# -- the house --------------------------------------------------------------------------------
def house_name(split: str, index: int) -> str:
    return f"{split}/{index:02d}"


def parse_house_name(name: str) -> tuple[str, int]:
    """``"test/07"`` -> ``("test", 7)``; raise ``ValueError`` naming the allowed names."""
    split, sep, idx = name.partition("/")
    if not sep or split not in SPLITS or not idx.isdigit() or not 0 <= int(idx) < SPLITS[split]:
        allowed = ", ".join(f"{s}/00..{s}/{n - 1:02d}" for s, n in SPLITS.items())
        raise ValueError(f"unknown procedural house {name!r}; expected one of {allowed}")
    return split, int(idx)


def generate_house(split: str, index: int) -> Scene:
    """Build procedural house ``index`` of ``split`` (deterministic; see the module docstring)."""
    name = house_name(split, index)
    parse_house_name(name)
    for attempt in range(20):
        seed = np.random.SeedSequence([GENERATOR_VERSION, zlib.crc32(split.encode()), index, attempt])
        scene = _try_house(np.random.default_rng(seed), name)
        if scene is not None:
            return scene
    raise RuntimeError(f"procedural house {name}: no valid layout in 20 attempts")


def _try_house(rng: np.random.Generator, name: str) -> Scene | None:
    n_rooms = int(rng.integers(3, 9))
    area = float(np.clip(n_rooms * rng.uniform(26.0, 36.0), 100.0, 300.0))
    drop_corner = n_rooms >= 4 and rng.random() < 0.4
    aspect = float(rng.uniform(1.0, 1.7))
    W = round(math.sqrt(area * aspect) * 20) / 20
    D = round(area / W * 20) / 20
    rooms = _split_rooms(rng, n_rooms + int(drop_corner), Rect(0.0, 0.0, W, D))
    if drop_corner:
        corners = [i for i, r in enumerate(rooms)
                   if (r.x0 == 0 or r.x1 == W) and (r.y0 == 0 or r.y1 == D)]
        rooms.pop(corners[int(rng.integers(len(corners)))])
    if len(rooms) < 3:
        return None
    types = _assign_types(rng, rooms)
    doors = _doors(rng, rooms, types)
    if doors is None:
        return None
    ceiling = float(rng.choice([2.5, 2.6, 2.7, 2.8, 3.0]))
    plans = []
    for i, r in enumerate(rooms):
        exterior: dict[int, list[tuple[float, float]]] = {}
        for side in range(4):
            vertical, line, s0, s1 = _side_line(r, side)
            covered = []
            for j, o in enumerate(rooms):
                sh = _shared(r, o) if j != i else None
                if sh and sh[0] == vertical and abs(sh[1] - line) < 1e-6:
                    covered.append((sh[2], sh[3]))
            free, cur = [], s0
            for a, b in sorted(covered):
                if a > cur:
                    free.append((cur, a))
                cur = max(cur, b)
            if s1 > cur:
                free.append((cur, s1))
            exterior[side] = [(a + WALL_T, b - WALL_T) for a, b in free]
        interior = Rect(r.x0 + WALL_T, r.y0 + WALL_T, r.x1 - WALL_T, r.y1 - WALL_T)
        plans.append(RoomPlan(i, types[i], r, interior, exterior))
    h = _House(rng)
    _build_shell(h, plans, doors, ceiling)
    for p in sorted(plans, key=lambda p: -p.rect.area):
        _furnish(h, p, ceiling)
    v, f, fi, fm, mats = h.mesh.build()
    navmap = build_navmap(v, f)
    nav = largest_component(navmap.navigable())
    if not NAVIGABLE_AREA[0] <= nav.sum() * navmap.cell**2 <= NAVIGABLE_AREA[1]:
        return None
    for p in plans:  # every room must be reachable
        r0, c0 = navmap.world_to_cell(p.interior.x0, p.interior.y0)
        r1, c1 = navmap.world_to_cell(p.interior.x1, p.interior.y1)
        if nav[r0:r1, c0:c1].sum() * navmap.cell**2 < 0.25 * p.interior.area:
            return None
    rooms_out = tuple(
        Room(p.id, p.type, ((p.rect.x0, p.rect.y0), (p.rect.x1, p.rect.y0),
                            (p.rect.x1, p.rect.y1), (p.rect.x0, p.rect.y1)))
        for p in plans
    )
    return Scene(name=name, source=f"procedural-v{GENERATOR_VERSION}", vertices=v, faces=f,
                 face_instance=fi, face_material=fm, materials=mats,
                 instances=tuple(h.instances), rooms=rooms_out, navmap=navmap)
