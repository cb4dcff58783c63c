"""Furniture and objects of the mpcat40 categories, each built from primitives.

Every model is drawn in a local frame: its footprint is ``[-w/2, w/2] x [-d/2, d/2]``, its back
at ``y = -d/2`` (against a wall when wall-mounted) and its front facing ``+y``; ``Frame`` places
it in the house. A model may create several instances (a bed and its pillows, labelled
``cushion``; a vanity, its ``sink`` and the ``mirror`` above it), each with its own mpcat40
category and a raw label, so that the speaker and the scorers see real object boundaries.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ex2_gym.scenes.geometry import (
    FABRIC,
    FOLIAGE,
    PAINTING,
    PLAIN,
    PLASTER,
    STONE,
    WOOD,
    Frame,
    MeshBuilder,
    Pattern,
)

RGB = tuple[float, float, float]

WOODS: tuple[RGB, ...] = ((0.55, 0.36, 0.2), (0.68, 0.5, 0.32), (0.38, 0.24, 0.14),
                          (0.8, 0.66, 0.48), (0.3, 0.2, 0.15))
FABRICS: tuple[RGB, ...] = ((0.35, 0.4, 0.55), (0.6, 0.25, 0.22), (0.5, 0.5, 0.48),
                            (0.25, 0.45, 0.35), (0.75, 0.68, 0.55), (0.2, 0.2, 0.25))
WHITE: RGB = (0.92, 0.92, 0.9)
METAL: RGB = (0.62, 0.63, 0.66)
BLACK: RGB = (0.08, 0.08, 0.09)
GREENS: tuple[RGB, ...] = ((0.2, 0.5, 0.2), (0.3, 0.55, 0.25), (0.15, 0.4, 0.22))


@dataclass
class Ctx:
    """What a model needs: the mesh, the house's RNG and a factory of instances in the room."""

    mesh: MeshBuilder
    rng: np.random.Generator
    new_instance: Callable[[str, str], int]  # (mpcat40 category, raw label) -> instance id

    def tint(self, colours: tuple[RGB, ...] | RGB, amount: float = 0.07) -> RGB:
        """A colour from ``colours`` with a per-instance variation of hue, saturation, value."""
        base = colours if isinstance(colours[0], float) else colours[
            int(self.rng.integers(len(colours)))]
        h, s, v = colorsys.rgb_to_hsv(*base)
        d = self.rng.uniform(-amount, amount, 3)
        return colorsys.hsv_to_rgb((h + d[0] * 0.3) % 1.0, min(max(s + d[1], 0.0), 1.0),
                                   min(max(v + d[2], 0.0), 1.0))

    def mat(self, rgb: RGB, pattern: Pattern = PLAIN) -> int:
        return self.mesh.material(rgb, pattern)


Model = Callable[..., object]


# -- seating and tables --------------------------------------------------------------------
def _legs(c: Ctx, f: Frame, w: float, d: float, h: float, inst: int, mat: int,
          t: float = 0.04, inset: float = 0.02) -> None:
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (w / 2 - inset - t / 2), sy * (d / 2 - inset - t / 2)
            c.mesh.box((x - t / 2, y - t / 2, 0), (x + t / 2, y + t / 2, h), inst, mat, f)


def chair(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """Four legs, a seat and a back (at the local back, ``y = -d/2``)."""
    inst = c.new_instance("chair", "chair")
    wood = c.mat(c.tint(WOODS), WOOD)
    seat = 0.45
    _legs(c, f, w, d, seat - 0.04, inst, wood)
    c.mesh.box((-w / 2, -d / 2, seat - 0.04), (w / 2, d / 2, seat), inst, c.mat(c.tint(FABRICS), FABRIC), f)
    c.mesh.box((-w / 2, -d / 2, seat), (w / 2, -d / 2 + 0.05, h), inst, wood, f)


def office_chair(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("chair", "office chair")
    dark, fab = c.mat(BLACK), c.mat(c.tint(FABRICS), FABRIC)
    c.mesh.cylinder((0, 0), 0, 0.05, w / 2, inst, dark, f, segments=5)
    c.mesh.cylinder((0, 0), 0.05, 0.42, 0.03, inst, c.mat(METAL), f, segments=6)
    c.mesh.box((-w / 2 + 0.02, -d / 2 + 0.02, 0.42), (w / 2 - 0.02, d / 2 - 0.02, 0.5), inst, fab, f)
    c.mesh.box((-w / 2 + 0.04, -d / 2, 0.55), (w / 2 - 0.04, -d / 2 + 0.06, h), inst, fab, f)


def armchair(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("chair", "armchair")
    fab = c.mat(c.tint(FABRICS), FABRIC)
    c.mesh.box((-w / 2, -d / 2, 0.05), (w / 2, d / 2, 0.42), inst, fab, f)
    c.mesh.box((-w / 2, -d / 2, 0.42), (w / 2, -d / 2 + 0.18, h), inst, fab, f)
    for x0, x1 in ((-w / 2, -w / 2 + 0.15), (w / 2 - 0.15, w / 2)):
        c.mesh.box((x0, -d / 2, 0.42), (x1, d / 2, 0.62), inst, fab, f)
    _legs(c, f, w, d, 0.05, inst, c.mat(c.tint(WOODS), WOOD), t=0.05)


def stool(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("stool", "stool")
    m = c.mat(c.tint(WOODS), WOOD)
    _legs(c, f, w * 0.8, d * 0.8, h - 0.04, inst, m, t=0.03, inset=0.0)
    c.mesh.cylinder((0, 0), h - 0.04, h, w / 2, inst, m, f, segments=10)


def table(c: Ctx, f: Frame, w: float, d: float, h: float, label: str = "table") -> int:
    inst = c.new_instance("table", label)
    m = c.mat(c.tint(WOODS), WOOD)
    c.mesh.box((-w / 2, -d / 2, h - 0.04), (w / 2, d / 2, h), inst, m, f)
    _legs(c, f, w, d, h - 0.04, inst, m, t=0.06 if h > 0.6 else 0.05, inset=0.05)
    return inst


def _tabletop_objects(c: Ctx, f: Frame, w: float, d: float, h: float, n: int) -> None:
    """A few small things (vase, bowl, books) on a surface at height ``h``."""
    for k in range(n):
        x = (k + 0.5) / n * w - w / 2 + c.rng.uniform(-0.05, 0.05)
        y = c.rng.uniform(-d / 4, d / 4)
        kind = int(c.rng.integers(3))
        col = c.tint(((0.8, 0.3, 0.2), (0.2, 0.4, 0.75), (0.9, 0.85, 0.6), (0.3, 0.6, 0.6)), 0.1)
        if kind == 0:
            inst = c.new_instance("objects", "vase")
            c.mesh.cylinder((x, y), h, h + 0.25, 0.06, inst, c.mat(col), f, r1=0.04, segments=10)
        elif kind == 1:
            inst = c.new_instance("objects", "bowl")
            c.mesh.cylinder((x, y), h, h + 0.08, 0.06, inst, c.mat(col), f, r1=0.11, segments=12)
        else:
            inst = c.new_instance("objects", "books")
            c.mesh.box((x - 0.12, y - 0.09, h), (x + 0.12, y + 0.09, h + 0.1), inst, c.mat(col, PLASTER), f)


def coffee_table(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    table(c, f, w, d, h, "coffee table")
    _tabletop_objects(c, f, w, d, h, int(c.rng.integers(1, 3)))


def dining_set(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A dining table with chairs on its long sides (and at the ends when room allows)."""
    tw, td = w - 1.1, d - 1.1
    table(c, f, tw, td, 0.75, "dining table")
    _tabletop_objects(c, f, tw, td, 0.75, 1)
    per_side = max(1, int(tw // 0.6))
    for side in (-1, 1):
        for k in range(per_side):
            x = (k + 0.5) / per_side * tw - tw / 2
            y = side * (td / 2 + 0.2)
            chair(c, Frame(*f.point(x, y), f.yaw + (0.0 if side > 0 else math.pi)), 0.44, 0.44, 0.9)
    for side in (-1, 1):
        if c.rng.random() < 0.6:
            chair(c, Frame(*f.point(side * (tw / 2 + 0.25), 0), f.yaw + side * math.pi / 2),
                  0.44, 0.44, 0.9)


def island_with_stools(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    iw, id_ = w, d - 0.55
    counter_block(c, Frame(*f.point(0, 0.275), f.yaw), iw, id_, 0.92, label="kitchen island")
    n = max(1, int(iw // 0.55))
    for k in range(n):
        x = (k + 0.5) / n * iw - iw / 2
        stool(c, Frame(*f.point(x, -d / 2 + 0.2), f.yaw), 0.34, 0.34, 0.7)


def sofa(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A base, a back, two arms, and back cushions labelled ``cushion``."""
    inst = c.new_instance("sofa", "sofa")
    col = c.tint(FABRICS)
    fab = c.mat(col, FABRIC)
    c.mesh.box((-w / 2, -d / 2, 0.08), (w / 2, d / 2, 0.42), inst, fab, f)
    c.mesh.box((-w / 2, -d / 2, 0.42), (w / 2, -d / 2 + 0.2, h), inst, fab, f)
    for x0, x1 in ((-w / 2, -w / 2 + 0.18), (w / 2 - 0.18, w / 2)):
        c.mesh.box((x0, -d / 2, 0.42), (x1, d / 2, 0.62), inst, fab, f)
    _legs(c, f, w, d, 0.08, inst, c.mat(c.tint(WOODS), WOOD), t=0.05)
    n = 2 if w < 2.0 else 3
    inner = w - 0.36
    cush = c.mat(c.tint(FABRICS, 0.15), FABRIC)
    for k in range(n):
        x0 = -inner / 2 + k * inner / n + 0.03
        ci = c.new_instance("cushion", "sofa cushion")
        c.mesh.box((x0, -d / 2 + 0.2, 0.42), (x0 + inner / n - 0.06, -d / 2 + 0.34, 0.78), ci, cush, f)


def seating_bench(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("seating", "bench" if w > 0.8 else "ottoman")
    m = c.mat(c.tint(FABRICS if w <= 0.8 else WOODS), FABRIC if w <= 0.8 else WOOD)
    c.mesh.box((-w / 2, -d / 2, 0.06), (w / 2, d / 2, h), inst, m, f)
    _legs(c, f, w, d, 0.06, inst, c.mat(BLACK), t=0.04)


# -- beds and storage ---------------------------------------------------------------------
def bed(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A frame, a mattress, a headboard at the back and pillows labelled ``cushion``."""
    inst = c.new_instance("bed", "bed")
    wood = c.mat(c.tint(WOODS), WOOD)
    c.mesh.box((-w / 2, -d / 2, 0.05), (w / 2, d / 2, 0.32), inst, wood, f)
    c.mesh.box((-w / 2 + 0.03, -d / 2 + 0.06, 0.32), (w / 2 - 0.03, d / 2 - 0.03, 0.55), inst,
               c.mat(c.tint(((0.9, 0.9, 0.88), (0.8, 0.85, 0.92), (0.9, 0.82, 0.78))), FABRIC), f)
    c.mesh.box((-w / 2, -d / 2, 0.32), (w / 2, -d / 2 + 0.06, h), inst, wood, f)
    _legs(c, f, w, d, 0.05, inst, wood, t=0.06)
    n = 1 if w < 1.2 else 2
    pw = (w - 0.2) / n
    pill = c.mat(c.tint((0.95, 0.95, 0.93), 0.04), FABRIC)
    for k in range(n):
        x0 = -w / 2 + 0.1 + k * pw
        ci = c.new_instance("cushion", "pillow")
        c.mesh.box((x0 + 0.03, -d / 2 + 0.1, 0.55), (x0 + pw - 0.03, -d / 2 + 0.45, 0.68), ci, pill, f)


def _drawers(c: Ctx, f: Frame, w: float, d: float, z0: float, z1: float, n: int, inst: int,
             body: int) -> None:
    front = c.mat(c.tint(WOODS, 0.1), WOOD)
    knob = c.mat(METAL)
    dh = (z1 - z0) / n
    for k in range(n):
        a, b = z0 + k * dh + 0.015, z0 + (k + 1) * dh - 0.015
        c.mesh.box((-w / 2 + 0.03, d / 2, a), (w / 2 - 0.03, d / 2 + 0.015, b), inst, front, f)
        zc = (a + b) / 2
        c.mesh.box((-0.06, d / 2 + 0.015, zc - 0.012), (0.06, d / 2 + 0.035, zc + 0.012), inst, knob, f)


def chest_of_drawers(c: Ctx, f: Frame, w: float, d: float, h: float, label: str = "dresser") -> None:
    inst = c.new_instance("chest_of_drawers", label)
    body = c.mat(c.tint(WOODS), WOOD)
    c.mesh.box((-w / 2, -d / 2, 0.06), (w / 2, d / 2 - 0.035, h), inst, body, f)
    _legs(c, f, w, d - 0.035, 0.06, inst, body, t=0.05)
    _drawers(c, f, w, d - 0.035, 0.1, h - 0.04, 2 if h < 0.6 else 4, inst, body)


def bed_with_nightstands(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A bed flanked by nightstands (``chest_of_drawers``), one with a lamp (``lighting``)."""
    ns = 0.45
    bw = w - 2 * (ns + 0.04)
    bed(c, Frame(*f.point(0, 0), f.yaw), bw, d, h)
    for side in (-1, 1):
        fx = Frame(*f.point(side * (bw / 2 + 0.04 + ns / 2), -d / 2 + 0.2), f.yaw)
        chest_of_drawers(c, fx, ns, 0.4, 0.55, "nightstand")
        if side > 0 or c.rng.random() < 0.5:
            table_lamp(c, fx, 0.0, 0.0, 0.55)


def table_lamp(c: Ctx, f: Frame, x: float, y: float, z: float) -> None:
    inst = c.new_instance("lighting", "table lamp")
    c.mesh.cylinder((x, y), z, z + 0.03, 0.08, inst, c.mat(METAL), f, segments=10)
    c.mesh.cylinder((x, y), z + 0.03, z + 0.3, 0.015, inst, c.mat(METAL), f, segments=6)
    c.mesh.cylinder((x, y), z + 0.25, z + 0.45, 0.14, inst, c.mat(c.tint((0.95, 0.9, 0.75), 0.05), FABRIC),
                    f, r1=0.09, segments=12)


def wardrobe(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("cabinet", "wardrobe")
    body = c.mat(c.tint(WOODS + (WHITE,)), WOOD)
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.02, h), inst, body, f)
    door = c.mat(c.tint(WOODS + (WHITE,), 0.1), WOOD)
    for x0, x1 in ((-w / 2 + 0.02, -0.01), (0.01, w / 2 - 0.02)):
        c.mesh.box((x0, d / 2 - 0.02, 0.05), (x1, d / 2, h - 0.05), inst, door, f)
    for x in (-0.05, 0.05):
        c.mesh.box((x - 0.01, d / 2, h / 2 - 0.15), (x + 0.01, d / 2 + 0.025, h / 2 + 0.15), inst, c.mat(METAL), f)


def low_cabinet(c: Ctx, f: Frame, w: float, d: float, h: float, label: str = "cabinet") -> int:
    inst = c.new_instance("cabinet", label)
    body = c.mat(c.tint(WOODS + (WHITE, (0.3, 0.3, 0.32))), WOOD)
    c.mesh.box((-w / 2, -d / 2, 0.08), (w / 2, d / 2 - 0.02, h), inst, body, f)
    c.mesh.box((-w / 2 + 0.03, -d / 2, 0), (w / 2 - 0.03, d / 2 - 0.06, 0.08), inst, c.mat(BLACK), f)
    n = max(1, int(round(w / 0.5)))
    door = c.mat(c.tint(WOODS + (WHITE,), 0.12), WOOD)
    for k in range(n):
        x0 = -w / 2 + k * w / n + 0.015
        c.mesh.box((x0, d / 2 - 0.02, 0.1), (x0 + w / n - 0.03, d / 2, h - 0.03), inst, door, f)
        c.mesh.box((x0 + w / n - 0.1, d / 2, h - 0.12), (x0 + w / n - 0.07, d / 2 + 0.025, h - 0.06),
                   inst, c.mat(METAL), f)
    return inst


def tv_stand(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A low cabinet with a ``tv_monitor`` on a stand."""
    low_cabinet(c, f, w, d, 0.5, "tv stand")
    tv = c.new_instance("tv_monitor", "television")
    tw = min(w - 0.1, c.rng.uniform(0.9, 1.3))
    th = tw * 0.58
    c.mesh.box((-0.15, -0.12, 0.5), (0.15, 0.08, 0.53), tv, c.mat(BLACK), f)
    c.mesh.box((-0.03, -0.05, 0.53), (0.03, -0.01, 0.62), tv, c.mat(BLACK), f)
    c.mesh.box((-tw / 2, -0.07, 0.6), (tw / 2, -0.02, 0.6 + th), tv, c.mat(BLACK), f)
    c.mesh.box((-tw / 2 + 0.02, -0.02, 0.62), (tw / 2 - 0.02, -0.015, 0.58 + th), tv,
               c.mat((0.12, 0.16, 0.22), STONE), f)


def shelving(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A bookcase: sides, back, shelves, and books on them labelled ``objects``."""
    inst = c.new_instance("shelving", "bookshelf")
    m = c.mat(c.tint(WOODS + (WHITE,)), WOOD)
    t = 0.025
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, -d / 2 + 0.015, h), inst, m, f)
    for x0 in (-w / 2, w / 2 - t):
        c.mesh.box((x0, -d / 2 + 0.015, 0), (x0 + t, d / 2, h), inst, m, f)
    n = max(3, int(h / 0.38))
    for k in range(n + 1):
        z = k * (h - t) / n
        c.mesh.box((-w / 2 + t, -d / 2 + 0.015, z), (w / 2 - t, d / 2, z + t), inst, m, f)
    for k in range(n):
        if c.rng.random() < 0.3:
            continue
        z = k * (h - t) / n + t
        books = c.new_instance("objects", "books")
        x = -w / 2 + t + 0.01
        end = w / 2 - t - 0.01
        while x < end - 0.03:
            bw = float(c.rng.uniform(0.025, 0.06))
            if x + bw > end:
                break
            bh = float(c.rng.uniform(0.18, 0.3))
            col = c.tint(((0.6, 0.15, 0.1), (0.1, 0.25, 0.5), (0.15, 0.4, 0.2), (0.85, 0.75, 0.4)), 0.12)
            c.mesh.box((x, -d / 2 + 0.03, z), (x + bw, -d / 2 + 0.03 + 0.2 * d / 0.35, z + bh), books, c.mat(col), f)
            x += bw + 0.003
            if c.rng.random() < 0.08:
                x += 0.15


def plant(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("plant", "potted plant")
    r = min(w, d) / 2
    pot = c.mat(c.tint(((0.7, 0.35, 0.2), (0.85, 0.85, 0.8), (0.25, 0.25, 0.28))))
    c.mesh.cylinder((0, 0), 0, 0.3, r * 0.6, inst, pot, f, r1=r * 0.75, segments=12)
    g = c.mat(c.tint(GREENS, 0.1), FOLIAGE)
    c.mesh.cylinder((0, 0), 0.3, h * 0.6, 0.02, inst, c.mat((0.35, 0.25, 0.15)), f, segments=5)
    for k in range(3):
        a = 2 * math.pi * k / 3 + c.rng.uniform(0, 1)
        rr = r * 0.35
        c.mesh.sphere((rr * math.cos(a), rr * math.sin(a), h * (0.62 + 0.1 * k)),
                      (r * 0.6, r * 0.6, h * 0.22), inst, g, f)


def floor_lamp(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("lighting", "floor lamp")
    met = c.mat(c.tint((METAL, BLACK, (0.7, 0.55, 0.3))))
    c.mesh.cylinder((0, 0), 0, 0.03, w / 2 * 0.8, inst, met, f, segments=12)
    c.mesh.cylinder((0, 0), 0.03, h - 0.25, 0.015, inst, met, f, segments=6)
    c.mesh.cylinder((0, 0), h - 0.3, h, w / 2, inst, c.mat(c.tint((0.95, 0.9, 0.75), 0.05), FABRIC), f,
                    r1=w / 2 * 0.65, segments=14)


def ceiling_light(c: Ctx, f: Frame, ceiling: float) -> None:
    inst = c.new_instance("lighting", "ceiling lamp")
    c.mesh.cylinder((0, 0), ceiling - 0.35, ceiling, 0.012, inst, c.mat(BLACK), f, segments=5)
    c.mesh.cylinder((0, 0), ceiling - 0.55, ceiling - 0.35, 0.25, inst, c.mat(c.tint((0.95, 0.92, 0.8), 0.05)), f,
                    r1=0.08, segments=14)


def column(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("column", "column")
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), inst, c.mat(c.tint(WHITE, 0.03), PLASTER), f)


def fireplace(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("fireplace", "fireplace")
    stone = c.mat(c.tint(((0.6, 0.55, 0.5), (0.75, 0.72, 0.68), (0.5, 0.3, 0.25))), STONE)
    ow = w * 0.5
    c.mesh.box((-w / 2, -d / 2, 0), (-ow / 2, d / 2, h - 0.1), inst, stone, f)
    c.mesh.box((ow / 2, -d / 2, 0), (w / 2, d / 2, h - 0.1), inst, stone, f)
    c.mesh.box((-ow / 2, -d / 2, 0.65), (ow / 2, d / 2, h - 0.1), inst, stone, f)
    c.mesh.box((-ow / 2, -d / 2, 0), (ow / 2, -d / 2 + 0.1, 0.65), inst, c.mat((0.1, 0.08, 0.07), STONE), f)
    c.mesh.box((-ow / 2, -d / 2 + 0.1, 0), (ow / 2, d / 2, 0.08), inst, c.mat((0.2, 0.2, 0.2), STONE), f)
    c.mesh.box((-w / 2 - 0.05, -d / 2, h - 0.1), (w / 2 + 0.05, d / 2 + 0.05, h), inst,
               c.mat(c.tint(WOODS), WOOD), f)


# -- kitchen ------------------------------------------------------------------------------
def counter_block(c: Ctx, f: Frame, w: float, d: float, h: float, label: str = "counter",
                  with_sink: bool = False) -> None:
    """Base ``cabinet`` units under a ``counter`` top, optionally with a ``sink`` in it."""
    low_cabinet(c, f, w, d - 0.03, h - 0.04, "kitchen cabinet")
    top = c.new_instance("counter", label)
    c.mesh.box((-w / 2, -d / 2, h - 0.04), (w / 2, d / 2, h), top,
               c.mat(c.tint(((0.85, 0.85, 0.82), (0.2, 0.2, 0.22), (0.55, 0.5, 0.45))), STONE), f)
    if with_sink:
        sink = c.new_instance("sink", "kitchen sink")
        x = c.rng.uniform(-w / 2 + 0.45, w / 2 - 0.45) if w > 1.0 else 0.0
        steel = c.mat(METAL, STONE)
        c.mesh.box((x - 0.3, -0.2, h), (x + 0.3, 0.2, h + 0.02), sink, steel, f)
        c.mesh.box((x - 0.25, -0.16, h + 0.02), (x + 0.25, 0.16, h + 0.025), sink, c.mat((0.35, 0.36, 0.38)), f)
        c.mesh.cylinder((x, -0.25), h, h + 0.3, 0.015, sink, steel, f, segments=6)
        c.mesh.box((x - 0.015, -0.25, h + 0.27), (x + 0.015, -0.1, h + 0.3), sink, steel, f)


def kitchen_counter(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    counter_block(c, f, w, d, h, with_sink=True)


def wall_cabinets(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """Upper kitchen cabinets, hung from 1.5 m (above the body's height)."""
    inst = c.new_instance("cabinet", "wall cabinet")
    body = c.mat(c.tint(WOODS + (WHITE,)), WOOD)
    c.mesh.box((-w / 2, -d / 2, 1.52), (w / 2, d / 2 - 0.02, 2.2), inst, body, f)
    n = max(1, int(round(w / 0.5)))
    for k in range(n):
        x0 = -w / 2 + k * w / n + 0.015
        c.mesh.box((x0, d / 2 - 0.02, 1.54), (x0 + w / n - 0.03, d / 2, 2.18), inst, body, f)


def fridge(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("appliances", "refrigerator")
    m = c.mat(c.tint((WHITE, METAL, (0.2, 0.2, 0.2)), 0.03))
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.03, h), inst, m, f)
    c.mesh.box((-w / 2 + 0.01, d / 2 - 0.03, 0.02), (w / 2 - 0.01, d / 2, h * 0.62), inst, m, f)
    c.mesh.box((-w / 2 + 0.01, d / 2 - 0.03, h * 0.63), (w / 2 - 0.01, d / 2, h - 0.02), inst, m, f)
    c.mesh.box((w / 2 - 0.1, d / 2, h * 0.45), (w / 2 - 0.07, d / 2 + 0.04, h * 0.8), inst, c.mat(METAL), f)


def stove(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("appliances", "stove")
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), inst, c.mat(c.tint((WHITE, METAL), 0.03)), f)
    c.mesh.box((-w / 2 + 0.05, d / 2, 0.1), (w / 2 - 0.05, d / 2 + 0.01, h - 0.25), inst, c.mat(BLACK), f)
    for sx in (-1, 1):
        for sy in (-1, 1):
            c.mesh.cylinder((sx * w / 4, sy * d / 4), h, h + 0.015, 0.08, inst, c.mat(BLACK), f, segments=10)


def washing_machine(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("appliances", "washing machine")
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), inst, c.mat(WHITE), f)
    door = Frame(*f.point(0, d / 2), f.yaw + 0.0)
    c.mesh.box((-0.18, 0, 0.2), (0.18, 0.02, 0.56), inst, c.mat((0.3, 0.35, 0.4)), door)


# -- bathroom -----------------------------------------------------------------------------
def toilet(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("toilet", "toilet")
    m = c.mat(c.tint(WHITE, 0.02))
    c.mesh.box((-w / 2, -d / 2, 0.4), (w / 2, -d / 2 + 0.2, h), inst, m, f)
    c.mesh.cylinder((0, -d / 2 + 0.35), 0, 0.38, 0.13, inst, m, f, r1=0.18, segments=12)
    c.mesh.cylinder((0, -d / 2 + 0.38), 0.38, 0.42, 0.19, inst, m, f, segments=14)


def vanity(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A ``cabinet`` with a ``sink`` basin and a ``mirror`` on the wall above it."""
    low_cabinet(c, f, w, d, 0.82, "vanity")
    sink = c.new_instance("sink", "bathroom sink")
    m = c.mat(c.tint(WHITE, 0.02))
    c.mesh.box((-w / 2, -d / 2, 0.82), (w / 2, d / 2, 0.86), sink, m, f)
    c.mesh.cylinder((0, 0.02), 0.86, 0.9, 0.2, sink, m, f, segments=14)
    c.mesh.cylinder((0, 0.02), 0.9, 0.905, 0.16, sink, c.mat((0.7, 0.7, 0.72)), f, segments=14)
    c.mesh.cylinder((0, -d / 2 + 0.06), 0.86, 1.1, 0.015, sink, c.mat(METAL), f, segments=6)
    mirror = c.new_instance("mirror", "mirror")
    mw = min(w, 0.9)
    c.mesh.box((-mw / 2 - 0.03, -d / 2, 1.17), (mw / 2 + 0.03, -d / 2 + 0.02, 1.93), mirror, c.mat(BLACK), f)
    c.mesh.box((-mw / 2, -d / 2 + 0.02, 1.2), (mw / 2, -d / 2 + 0.025, 1.9), mirror,
               c.mat((0.75, 0.82, 0.85), STONE), f)


def bathtub(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("bathtub", "bathtub")
    m = c.mat(c.tint(WHITE, 0.02))
    t = 0.07
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.12), inst, m, f)
    c.mesh.box((-w / 2, -d / 2, 0.12), (w / 2, -d / 2 + t, h), inst, m, f)
    c.mesh.box((-w / 2, d / 2 - t, 0.12), (w / 2, d / 2, h), inst, m, f)
    c.mesh.box((-w / 2, -d / 2 + t, 0.12), (-w / 2 + t, d / 2 - t, h), inst, m, f)
    c.mesh.box((w / 2 - t, -d / 2 + t, 0.12), (w / 2, d / 2 - t, h), inst, m, f)
    c.mesh.box((-w / 2 + t, -d / 2 + t, 0.12), (w / 2 - t, d / 2 - t, 0.13), inst, c.mat((0.8, 0.85, 0.88)), f)
    c.mesh.cylinder((w / 2 - 0.2, -d / 2 + 0.05), h, h + 0.2, 0.015, inst, c.mat(METAL), f, segments=6)


def shower(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("shower", "shower")
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.08), inst, c.mat(c.tint(WHITE, 0.02)), f)
    glass = c.mat((0.7, 0.82, 0.86))
    c.mesh.box((-w / 2, d / 2 - 0.02, 0.08), (w / 2, d / 2, h), inst, glass, f)
    c.mesh.box((w / 2 - 0.02, -d / 2, 0.08), (w / 2, d / 2 - 0.02, h), inst, glass, f)
    c.mesh.cylinder((-w / 2 + 0.1, -d / 2 + 0.05), 0.08, h, 0.012, inst, c.mat(METAL), f, segments=6)
    c.mesh.cylinder((-w / 2 + 0.1, -d / 2 + 0.15), h - 0.05, h, 0.08, inst, c.mat(METAL), f, segments=10)


# -- office, hallway ------------------------------------------------------------------------
def desk_setup(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A desk (``table``) with a monitor (``tv_monitor``), a keyboard and an office chair."""
    dd = d - 0.55
    desk = Frame(*f.point(0, -d / 2 + dd / 2), f.yaw)
    table(c, desk, w, dd, 0.75, "desk")
    mon = c.new_instance("tv_monitor", "computer monitor")
    c.mesh.box((-0.12, -dd / 2 + 0.08, 0.75), (0.12, -dd / 2 + 0.25, 0.77), mon, c.mat(BLACK), desk)
    c.mesh.box((-0.02, -dd / 2 + 0.12, 0.77), (0.02, -dd / 2 + 0.15, 0.95), mon, c.mat(BLACK), desk)
    c.mesh.box((-0.3, -dd / 2 + 0.12, 0.9), (0.3, -dd / 2 + 0.15, 1.25), mon, c.mat(BLACK), desk)
    c.mesh.box((-0.28, -dd / 2 + 0.15, 0.92), (0.28, -dd / 2 + 0.155, 1.23), mon, c.mat((0.2, 0.3, 0.45), STONE), desk)
    kb = c.new_instance("objects", "keyboard")
    c.mesh.box((-0.22, 0.0, 0.75), (0.22, 0.15, 0.775), kb, c.mat((0.15, 0.15, 0.16)), desk)
    office_chair(c, Frame(*f.point(0, d / 2 - 0.28), f.yaw + math.pi), 0.52, 0.52, 1.05)


def treadmill(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("gym_equipment", "treadmill")
    dark = c.mat((0.15, 0.15, 0.17))
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.2), inst, dark, f)
    c.mesh.box((-w / 2 + 0.08, -d / 2 + 0.1, 0.2), (w / 2 - 0.08, d / 2 - 0.3, 0.21), inst, c.mat(BLACK), f)
    for sx in (-1, 1):
        x = sx * (w / 2 - 0.04)
        c.mesh.box((x - 0.03, d / 2 - 0.2, 0.2), (x + 0.03, d / 2 - 0.14, 1.2), inst, c.mat(METAL), f)
    c.mesh.box((-w / 2 + 0.04, d / 2 - 0.28, 1.1), (w / 2 - 0.04, d / 2 - 0.1, 1.3), inst, dark, f)


def coat_stand(c: Ctx, f: Frame, w: float, d: float, h: float) -> None:
    """A coat stand (``furniture``) with ``clothes`` hanging from it."""
    inst = c.new_instance("furniture", "coat stand")
    m = c.mat(c.tint(WOODS), WOOD)
    c.mesh.cylinder((0, 0), 0, 0.04, w / 2, inst, m, f, segments=10)
    c.mesh.cylinder((0, 0), 0.04, h, 0.025, inst, m, f, segments=6)
    cl = c.new_instance("clothes", "coat")
    c.mesh.box((-0.2, -0.05, h - 0.95), (0.0, 0.09, h - 0.12), cl, c.mat(c.tint(FABRICS, 0.15), FABRIC), f)


# -- on the walls -------------------------------------------------------------------------
def picture(c: Ctx, f: Frame, w: float, z0: float, z1: float) -> None:
    """A framed ``picture``; ``f`` sits on the wall surface, facing +y."""
    inst = c.new_instance("picture", "picture")
    c.mesh.box((-w / 2, 0, z0), (w / 2, 0.03, z1), inst, c.mat(c.tint(WOODS + (BLACK, WHITE))), f)
    canvas = c.mat(c.tint(((0.8, 0.5, 0.3), (0.3, 0.5, 0.7), (0.6, 0.7, 0.4), (0.7, 0.3, 0.4)), 0.15), PAINTING)
    c.mesh.box((-w / 2 + 0.04, 0.03, z0 + 0.04), (w / 2 - 0.04, 0.035, z1 - 0.04), inst, canvas, f)


def mirror_wall(c: Ctx, f: Frame, w: float, z0: float, z1: float) -> None:
    inst = c.new_instance("mirror", "wall mirror")
    c.mesh.box((-w / 2, 0, z0), (w / 2, 0.025, z1), inst, c.mat(c.tint(WOODS + (METAL,))), f)
    c.mesh.box((-w / 2 + 0.03, 0.025, z0 + 0.03), (w / 2 - 0.03, 0.03, z1 - 0.03), inst,
               c.mat((0.75, 0.82, 0.85), STONE), f)


def towel(c: Ctx, f: Frame, w: float, z0: float, z1: float) -> None:
    """A ``towel`` on a rail."""
    inst = c.new_instance("towel", "towel")
    c.mesh.box((-w / 2 - 0.05, 0, z1 - 0.03), (w / 2 + 0.05, 0.06, z1), inst, c.mat(METAL), f)
    c.mesh.box((-w / 2, 0.035, z0), (w / 2, 0.06, z1 - 0.01), inst,
               c.mat(c.tint(((0.9, 0.9, 0.88), (0.5, 0.7, 0.85), (0.85, 0.5, 0.5), (0.95, 0.85, 0.5))), FABRIC), f)


def wall_tv(c: Ctx, f: Frame, w: float, z0: float, z1: float) -> None:
    inst = c.new_instance("tv_monitor", "television")
    c.mesh.box((-w / 2, 0, z0), (w / 2, 0.05, z1), inst, c.mat(BLACK), f)
    screen = c.mat((0.12, 0.16, 0.22), STONE)
    c.mesh.box((-w / 2 + 0.02, 0.05, z0 + 0.02), (w / 2 - 0.02, 0.055, z1 - 0.02), inst, screen, f)


def board_panel(c: Ctx, f: Frame, w: float, z0: float, z1: float) -> None:
    inst = c.new_instance("board_panel", "whiteboard")
    c.mesh.box((-w / 2, 0, z0), (w / 2, 0.02, z1), inst, c.mat(METAL), f)
    board = c.mat((0.96, 0.96, 0.96), PLASTER)
    c.mesh.box((-w / 2 + 0.02, 0.02, z0 + 0.02), (w / 2 - 0.02, 0.025, z1 - 0.02), inst, board, f)
