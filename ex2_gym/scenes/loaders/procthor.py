"""ProcTHOR houses (Deitke et al., NeurIPS 2022) as scenes: the house JSON of ProcTHOR-10K.

A house lists ``rooms`` (``floorPolygon`` in world x/z, ``roomType``), ``walls`` (one per room
edge, four corners; ``"empty": true`` marks an open boundary; ``roomId: "exterior"`` the outside
of the house), ``doors`` and ``windows`` (a ``holePolygon`` in the coordinates of ``wall0``: x
along the wall from its first corner, y up; the hole is cut in ``wall1`` where it lies in the
world, since the two walls of a doorway run in opposite directions) and ``objects`` (``id``,
``assetId``, ``position`` = centre of the asset's bounding box, ``rotation`` in degrees,
``children`` standing on or fixed to it). An object's type is its asset's in the asset database
(ProcTHOR-10K's ids happen to start with it, other generators' ids such as ``2|0`` or
``small|2|0`` do not), and its room the room whose floor polygon holds its centre; the id is
read only when the database or the floor plan cannot say, and the load report counts those.
Units are metres; Unity's frame is left-handed with Y up, so ``(x, y, z)`` maps to our
right-handed Z-up ``(x, z, y)`` (the floor plan seen from above is unchanged) and a rotation
``R`` to ``C R C`` with ``C`` that axis swap.

The geometry of ProcTHOR's assets is not redistributable, so each object becomes one of our own
furniture models (``ex2_gym.scenes.furniture``) of its mpcat40 category, scaled to fill exactly
the asset's bounding box from ProcTHOR's asset database (:data:`ASSET_DATABASE`, a copy of
``procthor/databases/asset-database.json`` under Apache-2.0; pass ``assets=`` for a newer one).
Every object, children included, is one instance whose raw label is its ProcTHOR object type.

Walls are 4 cm slabs on the room side of each wall line (two rooms' walls make an 8 cm wall);
exterior walls are not built (each room's own wall closes the house). Doors become frames of
category ``door`` (with a closed panel when ``openness`` is 0), windows frames of category
``window`` open to the outside.
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, Final

import numpy as np

from ex2_gym.scenes import furniture as fu
from ex2_gym.scenes.geometry import FLOORBOARD, PLAIN, PLASTER, TILES, Frame, MeshBuilder, Pattern
from ex2_gym.scenes.labels import LabelMap
from ex2_gym.scenes.loaders.common import LabelledMesh, LoadReport, RawInstance, SceneLoadError, assemble_scene
from ex2_gym.scenes.scene import Room, Scene
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40

DATA_DIR: Final[Path] = Path(__file__).with_name("procthor_data")
ASSET_DATABASE: Final[Path] = DATA_DIR / "asset-database.json"
SAMPLE_HOUSE: Final[Path] = DATA_DIR / "procthor_train_1.json"

WALL_T: Final[float] = 0.04  # m, thickness of a room's wall slab
FRAME_T: Final[float] = 0.05  # m, door and window frame width

#: ProcTHOR room types -> our room types (others: snake_case of the ProcTHOR type).
ROOM_TYPES: Final[dict[str, str]] = {"Kitchen": "kitchen", "LivingRoom": "living_room",
                                     "Bedroom": "bedroom", "Bathroom": "bathroom"}

#: Every object type of ProcTHOR's asset database -> mpcat40 (types not listed go through the
#: name rules of ``ex2_gym.scenes.labels``).
OBJECT_TYPES: Final[dict[str, str]] = {
    **dict.fromkeys(("ArmChair", "Chair"), "chair"),
    "Sofa": "sofa", "Bed": "bed", "Dresser": "chest_of_drawers",
    **dict.fromkeys(("CoffeeTable", "DiningTable", "SideTable", "Desk"), "table"),
    **dict.fromkeys(("TVStand", "DogBed", "Cart"), "furniture"),
    **dict.fromkeys(("Television",), "tv_monitor"),
    "Painting": "picture", "HousePlant": "plant", "Pillow": "cushion", "Toilet": "toilet", "Sink": "sink",
    "CounterTop": "counter", "ShelvingUnit": "shelving", "Blinds": "blinds", "ShowerCurtain": "curtain",
    "ShowerHead": "shower", "Window": "window", **dict.fromkeys(("Doorway", "Doorframe"), "door"),
    **dict.fromkeys(("Stool", "Ottoman", "Footstool"), "stool"),
    **dict.fromkeys(("Towel", "HandTowel"), "towel"),
    **dict.fromkeys(("FloorLamp", "DeskLamp"), "lighting"),
    **dict.fromkeys(("Fridge", "WashingMachine", "ClothesDryer", "Microwave", "Toaster", "CoffeeMachine",
                     "VacuumCleaner"), "appliances"),
    **dict.fromkeys(("Boots", "Cloth"), "clothes"),
    "Dumbbell": "gym_equipment",
    **dict.fromkeys((
        "AlarmClock", "AluminumFoil", "Apple", "BaseballBat", "BasketBall", "Book", "Bottle", "Bowl", "Box",
        "Bread", "ButterKnife", "CD", "Candle", "CellPhone", "CreditCard", "Cup", "Desktop", "DishSponge",
        "Egg", "Faucet", "Fork", "GarbageBag", "GarbageCan", "HandTowelHolder", "Kettle", "KeyChain", "Knife",
        "Ladle", "Laptop", "LaundryHamper", "Lettuce", "LightSwitch", "Mug", "Newspaper", "Pan",
        "PaperTowelRoll", "Pen", "Pencil", "PepperShaker", "Plate", "Plunger", "Pot", "Potato",
        "RemoteControl", "RoomDecor", "Safe", "SaltShaker", "ScrubBrush", "SoapBar", "SoapBottle", "Spatula",
        "Spoon", "SprayBottle", "Statue", "TableTopDecor", "TeddyBear", "TennisRacket", "TissueBox",
        "ToiletPaper", "ToiletPaperHanger", "Tomato", "TowelHolder", "Vase", "Watch", "WateringCan",
        "WineBottle"), "objects"),
}

_C = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])  # Unity (x, y, z) <-> ours (x, z, y)


def _box_model(c: fu.Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("objects", "object")
    c.mesh.box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), inst, c.mat(c.tint(fu.WOODS + fu.FABRICS, 0.1)), f)


def _round_model(c: fu.Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("objects", "object")
    col = c.tint(((0.8, 0.3, 0.2), (0.2, 0.4, 0.75), (0.9, 0.85, 0.6), (0.3, 0.6, 0.6), fu.WHITE), 0.1)
    c.mesh.cylinder((0, 0), 0, h, min(w, d) / 2, inst, c.mat(col), f, segments=12)


def _wall_mounted(model: Callable[[fu.Ctx, Frame, float, float, float], None]) -> fu.Model:
    """A wall model ``(c, f, w, z0, z1)`` as a box model ``(c, f, w, d, h)``, its back at ``-d/2``."""
    def build(c: fu.Ctx, f: Frame, w: float, d: float, h: float) -> None:
        model(c, Frame(f.x, f.y - d / 2, f.yaw, f.z), w, 0.0, h)
    return build


_screen = _wall_mounted(fu.wall_tv)


def _basin(c: fu.Ctx, f: Frame, w: float, d: float, h: float) -> None:
    inst = c.new_instance("sink", "sink")
    white, metal = c.mat(fu.WHITE), c.mat(fu.METAL)
    c.mesh.box((-w / 2, -d / 2, h * 0.75), (w / 2, d / 2, h), inst, white, f)
    c.mesh.cylinder((0, 0), 0, h * 0.75, min(w, d) * 0.15, inst, white, f, segments=10)
    c.mesh.box((-0.02, -d / 2 + 0.02, h * 0.9), (0.02, -d / 2 + 0.12, h), inst, metal, f)


#: ProcTHOR object type -> model; others by category (:data:`_CATEGORY_MODELS`), else a box.
_TYPE_MODELS: Final[dict[str, fu.Model]] = {
    "ArmChair": fu.armchair, "Chair": fu.chair, "Sofa": fu.sofa, "Bed": fu.bed,
    "Dresser": fu.chest_of_drawers, "TVStand": fu.low_cabinet, "Television": _screen,
    "Painting": _wall_mounted(fu.picture), "HousePlant": fu.plant, "Toilet": fu.toilet, "Sink": _basin,
    "CounterTop": fu.counter_block, "Fridge": fu.fridge, "WashingMachine": fu.washing_machine,
    "ClothesDryer": fu.washing_machine, "FloorLamp": fu.floor_lamp, "DeskLamp": fu.floor_lamp,
    "ShelvingUnit": fu.shelving, "Stool": fu.stool, "Ottoman": fu.stool, "Footstool": fu.stool,
    "Towel": _wall_mounted(fu.towel), "HandTowel": _wall_mounted(fu.towel),
    **dict.fromkeys(("DiningTable", "CoffeeTable", "SideTable", "Desk"), fu.table),
    **dict.fromkeys(("Bowl", "Plate", "Pot", "Mug", "Cup", "Vase", "Candle", "GarbageCan", "Bottle",
                     "WineBottle", "Apple", "Tomato", "Egg", "Potato", "ToiletPaper", "PaperTowelRoll",
                     "SaltShaker", "PepperShaker", "SprayBottle", "SoapBottle", "BasketBall", "Kettle",
                     "WateringCan", "LaundryHamper"), _round_model),
}
_CATEGORY_MODELS: Final[dict[str, fu.Model]] = {
    "chair": fu.chair, "sofa": fu.sofa, "bed": fu.bed, "table": fu.table, "chest_of_drawers": fu.chest_of_drawers,
    "cabinet": fu.low_cabinet, "furniture": fu.low_cabinet, "plant": fu.plant, "toilet": fu.toilet,
    "sink": _basin, "counter": fu.counter_block, "appliances": fu.washing_machine, "lighting": fu.floor_lamp,
    "shelving": fu.shelving, "stool": fu.stool, "tv_monitor": _screen, "picture": _wall_mounted(fu.picture),
    "towel": _wall_mounted(fu.towel), "bathtub": fu.bathtub,
}


def srgb(c: dict[str, float] | None, default: tuple[float, float, float]) -> tuple[float, float, float]:
    """A ProcTHOR colour (linear, as Unity stores it) in display sRGB; ``default`` when absent."""
    if not isinstance(c, dict) or not all(k in c for k in "rgb"):
        return default
    return tuple(float(np.clip(float(c[k]), 0.0, 1.0) ** (1 / 2.2)) for k in "rgb")  # type: ignore[return-value]


@lru_cache(maxsize=4)
def read_asset_database(path: str) -> dict[str, tuple[str, tuple[float, float, float]]]:
    """``assetId -> (objectType, (x, y, z) bounding-box size)`` from an asset database file."""
    p = Path(path)
    if not p.is_file():
        raise SceneLoadError(f"{p}: ProcTHOR asset database not found; expected "
                             "procthor/databases/asset-database.json (pass assets=PATH)")
    try:
        doc = json.loads(p.read_text())
        out = {}
        for otype, assets in doc.items():
            for a in assets:
                bb = a["boundingBox"]
                out[str(a["assetId"])] = (str(otype), (float(bb["x"]), float(bb["y"]), float(bb["z"])))
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError, ValueError) as exc:
        raise SceneLoadError(f"{p}: malformed asset database ({type(exc).__name__}: {exc}); expected "
                             "{objectType: [{assetId, boundingBox: {x, y, z}}, ...]}") from None
    return out


def read_houses(path: Path) -> list[dict[str, Any]]:
    """The houses in a file: one house JSON object, or ProcTHOR-10K's ``.jsonl`` / ``.jsonl.gz``
    (one house per line)."""
    try:
        if path.name.endswith(".gz"):
            text = gzip.decompress(path.read_bytes()).decode()
        else:
            text = path.read_text()
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as exc:
        raise SceneLoadError(f"{path}: cannot read ({exc})") from None
    try:
        if ".jsonl" in path.name:
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        return [json.loads(text)]
    except json.JSONDecodeError as exc:
        raise SceneLoadError(f"{path}: not valid JSON ({exc}); expected a ProcTHOR house") from None


def _triangulate(poly: np.ndarray) -> np.ndarray:
    """Ear clipping of a simple polygon ``(n, 2)``: counter-clockwise triangles ``(n - 2, 3)``."""
    pts = [tuple(p) for p in poly]
    idx = list(range(len(pts)))
    area = sum(pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
               for i in range(len(pts)))
    if area < 0:
        idx.reverse()

    def cross(o: int, a: int, b: int) -> float:
        return ((pts[a][0] - pts[o][0]) * (pts[b][1] - pts[o][1])
                - (pts[a][1] - pts[o][1]) * (pts[b][0] - pts[o][0]))

    tris = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(pts) ** 2:
        guard += 1
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if cross(a, b, c) <= 1e-12:
                continue
            if any(p not in (a, b, c) and cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0
                   for p in idx):
                continue
            tris.append((a, b, c))
            idx.pop(k)
            break
        else:
            break  # degenerate rest (collinear points)
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _inside(poly: np.ndarray, x: float, y: float) -> bool:
    inside = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _rotation(rot: dict[str, float]) -> np.ndarray:
    """Unity's Euler rotation (degrees, applied Z, then X, then Y) in our Z-up frame."""
    x, y, z = (math.radians(float(rot.get(k, 0.0))) for k in "xyz")
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return _C @ (ry @ rx @ rz) @ _C


class _Builder:
    def __init__(self, seed: int, labels: LabelMap) -> None:
        self.mesh = MeshBuilder()
        self.rng = np.random.default_rng(seed)
        self.instances: list[RawInstance] = []
        self.labels = labels
        self.room_polygons: list[np.ndarray] = []
        self.from_id = {"types": 0, "rooms": 0}  # what the object ids had to supply (load report)

    def new_instance(self, category: int, raw: str, room: int) -> int:
        """Add an instance; its id (1-based)."""
        self.instances.append(RawInstance(category, raw, room))
        return len(self.instances)

    def place_model(self, model: fu.Model, inst: int, size: tuple[float, float, float],
                    rotation: np.ndarray, centre: np.ndarray) -> None:
        """Build ``model`` as one instance, scale it to fill the box ``size`` (w, d, h) exactly,
        rotate and move its centre to ``centre``."""
        sub = MeshBuilder()
        ctx = fu.Ctx(sub, self.rng, lambda _c, _r: inst)
        # models assume plausible sizes (a 4 cm frame inside a 2 cm pencil would invert): build at
        # 10 cm or more, then scale to the exact box
        model(ctx, Frame(0.0, 0.0), *(max(s, 0.1) for s in size))
        v, f, _, fm, mats = sub.build()
        v = v.astype(np.float64)
        lo, hi = v.min(axis=0), v.max(axis=0)
        scale = np.maximum(np.asarray(size, dtype=np.float64), 1e-4) / np.maximum(hi - lo, 1e-6)
        local = (v - (lo + hi) / 2) * scale
        world = local @ rotation.T + centre
        remap = np.asarray([self.mesh.material(tuple(m[:3]), Pattern(*(float(x) for x in m[3:]))) for m in mats])
        self.mesh.add(world, f, inst, remap[fm])


def load_procthor(path: Path, *, house: dict[str, Any] | None = None, name: str | None = None,
                  assets: Path | None = None, labels: LabelMap | None = None) -> tuple[Scene, LoadReport]:
    """Build the scene of a ProcTHOR house (``house``, or the one house in the file ``path``)."""
    labels = labels or LabelMap()
    db_path = Path(assets) if assets else ASSET_DATABASE
    db = read_asset_database(str(db_path))
    report = LoadReport("procthor", files=[str(path), str(db_path)])
    if house is None:
        houses = read_houses(path)
        if len(houses) != 1:
            raise SceneLoadError(f"{path}: holds {len(houses)} houses; load one with '{path}#<index>'")
        house = houses[0]
    where = str(path) if name is None else f"{path} ({name})"
    if not isinstance(house, dict):
        raise SceneLoadError(f"{where}: expected a JSON object with 'rooms', 'walls' and 'objects'")
    for key in ("rooms", "walls"):
        if not isinstance(house.get(key), list) or not house[key]:
            raise SceneLoadError(f"{where}: field {key!r} is missing or empty; expected a ProcTHOR house "
                                 "with 'rooms', 'walls', 'doors', 'windows' and 'objects'")
    if len(house["rooms"]) > 1 and not house.get("doors"):
        import warnings

        warnings.warn(f"{where}: the house has {len(house['rooms'])} rooms and no 'doors': every room is closed "
                      "off, so an agent cannot leave the room it starts in; add the doors or check the file",
                      stacklevel=2)
    seed = zlib.crc32(json.dumps(house, sort_keys=True).encode())
    b = _Builder(seed, labels)
    try:
        rooms, room_index = _build_rooms(b, house, where)
        _build_walls(b, house, room_index, where)
        b.room_polygons = [np.asarray(r.footprint) for r in rooms]
        for obj in house.get("objects", []):
            _build_object(b, obj, db, room_index, where, db_path)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        if isinstance(exc, SceneLoadError):
            raise
        raise SceneLoadError(f"{where}: malformed house ({type(exc).__name__}: {exc}); expected ProcTHOR's "
                             "house schema (rooms.floorPolygon, walls.polygon, objects.position ...)") from None
    report.misc_labels = labels.misc
    for what, n in b.from_id.items():
        if n:
            report.notes.append(f"{n} object {what} read from the object id (not in the asset database / floor plan)")
    v, f, fi, fm, mats = b.mesh.build()
    mesh = LabelledMesh(v, f, fi, b.instances, rooms=rooms, face_material=fm, materials=mats)
    scene = assemble_scene(mesh, name=name or path.stem, source="procthor", where=where, floor_z=0.0,
                           up_known=True)  # the format fixes Y up (Unity) and the floor at y = 0
    return scene, report


def _build_rooms(b: _Builder, house: dict[str, Any], where: str) -> tuple[list[Room], dict[str, int]]:
    heights = [float(p["y"]) for w in house["walls"] for p in w["polygon"]]
    ceiling = max(heights) if heights else 2.6
    params = house.get("proceduralParameters", {}) or {}
    ceiling_rgb = srgb((params.get("ceilingMaterial") or {}).get("color") or params.get("ceilingColor"),
                       (0.93, 0.93, 0.92))
    rooms, index = [], {}
    for k, r in enumerate(house["rooms"]):
        poly = np.asarray([(float(p["x"]), float(p["z"])) for p in r["floorPolygon"]])
        if len(poly) < 3:
            raise SceneLoadError(f"{where}: room {r.get('id')!r} has a floorPolygon of {len(poly)} points; "
                                 "expected at least 3")
        rid = str(r["id"])
        index[rid] = k
        rtype = ROOM_TYPES.get(str(r.get("roomType")), _snake(str(r.get("roomType", "room"))))
        rooms.append(Room(k, rtype, tuple((float(x), float(y)) for x, y in poly)))
        tris = _triangulate(poly)
        fmat = r.get("floorMaterial") or {}
        mname = str(fmat.get("name", "")).lower()
        pattern = TILES if "tile" in mname else FLOORBOARD if ("wood" in mname or "floor" in mname) else PLAIN
        floor_rgb = srgb(fmat.get("color"), (0.62, 0.48, 0.34) if pattern is FLOORBOARD else (0.7, 0.7, 0.68))
        v3 = np.concatenate([poly, np.zeros((len(poly), 1))], axis=1)
        b.mesh.add(v3, tris, b.new_instance(CATEGORY_INDEX["floor"], "floor", k), b.mesh.material(floor_rgb, pattern))
        top = v3.copy()
        top[:, 2] = ceiling
        b.mesh.add(top, tris[:, ::-1], b.new_instance(CATEGORY_INDEX["ceiling"], "ceiling", k),
                   b.mesh.material(ceiling_rgb, PLASTER))
    return rooms, index


def _wall_line(w: dict[str, Any], where: str) -> tuple[np.ndarray, np.ndarray, float]:
    """A wall's first floor corner, unit direction and length in the floor plan (x, z)."""
    base = [p for p in w["polygon"] if abs(float(p["y"])) < 1e-6]
    if len(base) < 2:
        raise SceneLoadError(f"{where}: wall {w.get('id')!r} has no two corners at y = 0")
    p0 = np.array([float(base[0]["x"]), float(base[0]["z"])])
    p1 = np.array([float(base[1]["x"]), float(base[1]["z"])])
    length = float(np.linalg.norm(p1 - p0))
    return p0, (p1 - p0) / max(length, 1e-12), length


def _hole_span(item: dict[str, Any], wall_id: str, lines: dict[str, tuple[np.ndarray, np.ndarray, float]]
               ) -> tuple[float, float]:
    """Where a door's or window's hole lies along wall ``wall_id``, from that wall's first corner.
    ``holePolygon`` is in the coordinates of ``wall0``; the hole is placed in the world from
    ``wall0`` and measured along the other wall, which may run the opposite way (the two walls
    of a doorway, one per room, do)."""
    hx0, hx1 = float(item["holePolygon"][0]["x"]), float(item["holePolygon"][1]["x"])
    home = str(item.get("wall0"))
    if wall_id == home or home not in lines or wall_id not in lines:
        return hx0, hx1
    p0, u, _ = lines[home]
    q0, v, _ = lines[wall_id]
    a, b = (float((p0 + u * x - q0) @ v) for x in (hx0, hx1))
    return min(a, b), max(a, b)


def _build_walls(b: _Builder, house: dict[str, Any], room_index: dict[str, int], where: str) -> None:
    holes: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for kind in ("doors", "windows"):
        for item in house.get(kind, []) or []:
            for key in ("wall0", "wall1"):
                if item.get(key):
                    holes.setdefault(str(item[key]), []).append((kind, item))
    polygons = {str(r["id"]): np.asarray([(float(p["x"]), float(p["z"])) for p in r["floorPolygon"]])
                for r in house["rooms"]}
    lines = {str(w["id"]): _wall_line(w, where) for w in house["walls"] if "id" in w}
    built: set[str] = set()
    for w in house["walls"]:
        rid = str(w.get("roomId"))
        if w.get("empty") or rid not in room_index:
            continue
        pts = w["polygon"]
        height = max(float(p["y"]) for p in pts)
        p0, u, length = _wall_line(w, where)
        if length < 1e-6:
            continue
        normal = np.array([-u[1], u[0]])
        mid = p0 + u * length / 2
        side = 1.0 if _inside(polygons[rid], *(mid + 0.05 * normal)) else -1.0
        frame = Frame(float(p0[0]), float(p0[1]), math.atan2(u[1], u[0]))
        k = room_index[rid]
        wall_rgb = srgb(w.get("color") or (w.get("material") or {}).get("color"), (0.88, 0.87, 0.84))
        inst = b.new_instance(CATEGORY_INDEX["wall"], "wall", k)
        mat = b.mesh.material(wall_rgb, PLASTER)
        cut = sorted(((*_hole_span(h, str(w["id"]), lines),
                       float(h["holePolygon"][0]["y"]), float(h["holePolygon"][1]["y"]), kind, h)
                      for kind, h in holes.get(str(w["id"]), [])), key=lambda t: t[0])
        y0, y1 = sorted((0.0, side * WALL_T))
        x = 0.0
        for hx0, hx1, hy0, hy1, _, _ in cut:
            hx0, hx1 = max(0.0, min(hx0, hx1)), min(length, max(hx0, hx1))
            if hx0 > x:
                b.mesh.box((x, y0, 0.0), (hx0, y1, height), inst, mat, frame)
            if hy0 > 0:
                b.mesh.box((hx0, y0, 0.0), (hx1, y1, hy0), inst, mat, frame)
            if hy1 < height:
                b.mesh.box((hx0, y0, hy1), (hx1, y1, height), inst, mat, frame)
            x = max(x, hx1)
        if x < length:
            b.mesh.box((x, y0, 0.0), (length, y1, height), inst, mat, frame)
        for hx0, hx1, hy0, hy1, kind, item in cut:
            if str(item["id"]) in built:
                continue
            built.add(str(item["id"]))
            _opening(b, kind, item, frame, (hx0, hx1, hy0, hy1), k)


def _opening(b: _Builder, kind: str, item: dict[str, Any], frame: Frame,
             hole: tuple[float, float, float, float], room: int) -> None:
    """A door or window frame filling the edges of a wall hole, across both rooms' walls."""
    x0, x1 = sorted(hole[:2])
    z0, z1 = sorted(hole[2:])
    t = WALL_T + 0.005
    cat = "door" if kind == "doors" else "window"
    inst = b.new_instance(CATEGORY_INDEX[cat], str(item.get("assetId") or cat), room)
    m = b.mesh.material(b.rng.choice(fu.WOODS) if cat == "door" else fu.WHITE, PLAIN)
    b.mesh.box((x0, -t, z0), (x0 + FRAME_T, t, z1), inst, m, frame)
    b.mesh.box((x1 - FRAME_T, -t, z0), (x1, t, z1), inst, m, frame)
    b.mesh.box((x0, -t, z1 - FRAME_T), (x1, t, z1), inst, m, frame)
    if cat == "window":
        b.mesh.box((x0, -t - 0.03, z0), (x1, t + 0.03, z0 + FRAME_T), inst, m, frame)
        xm, zm = (x0 + x1) / 2, (z0 + z1) / 2
        b.mesh.box((xm - 0.02, -0.01, z0), (xm + 0.02, 0.01, z1), inst, m, frame)
        b.mesh.box((x0, -0.01, zm - 0.02), (x1, 0.01, zm + 0.02), inst, m, frame)
    elif item.get("openness") is not None and float(item["openness"]) == 0.0:
        b.mesh.box((x0 + FRAME_T, -0.02, z0), (x1 - FRAME_T, 0.02, z1 - FRAME_T), inst,
                   b.mesh.material(b.rng.choice(fu.WOODS), fu.WOOD), frame)


def _build_object(b: _Builder, obj: dict[str, Any], db: dict[str, tuple[str, tuple[float, float, float]]],
                  room_index: dict[str, int], where: str, db_path: Path) -> None:
    oid = str(obj["id"])
    asset = str(obj.get("assetId"))
    if asset not in db:
        raise SceneLoadError(f"{where}: object {oid!r} uses asset {asset!r}, which is not in the asset "
                             f"database {db_path}; pass the database of this house's ProcTHOR version "
                             "with assets=PATH")
    otype, (size_x, size_y, size_z) = db[asset]
    if not otype:
        otype = oid.split("|")[0]
        b.from_id["types"] += 1
    p = obj["position"]
    centre = _C @ np.array([float(p["x"]), float(p["y"]), float(p["z"])])
    room = next((k for k, poly in enumerate(b.room_polygons) if _inside(poly, float(centre[0]), float(centre[1]))), -1)
    if room < 0:  # outside the floor plan (a window's blinds, say): the id's room, if it names one
        parts = oid.split("|")
        key = parts[2] if len(parts) > 2 and parts[1] == "surface" else (parts[1] if len(parts) > 1 else "")
        room = room_index.get(f"room|{key}", -1)
        b.from_id["rooms"] += room >= 0
    cat_name = OBJECT_TYPES.get(otype)
    cat = CATEGORY_INDEX[cat_name] if cat_name else b.labels.category(otype)
    model = _TYPE_MODELS.get(otype) or _CATEGORY_MODELS.get(MPCAT40[cat], _box_model)
    inst = b.new_instance(cat, otype, room)
    b.place_model(model, inst, (size_x, size_z, size_y), _rotation(obj.get("rotation") or {}), centre)
    for child in obj.get("children", []) or []:
        _build_object(b, child, db, room_index, where, db_path)


def _snake(name: str) -> str:
    out = "".join("_" + ch.lower() if ch.isupper() else ch for ch in name).strip("_")
    return out or "room"
