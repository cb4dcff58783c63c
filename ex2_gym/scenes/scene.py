"""The ``Scene``: a labelled triangle mesh with rooms, appearance and a navigable map.

Every scene source (the procedural houses, the dataset loaders) produces a :class:`Scene`;
the simulator consumes nothing else. Coordinates are metres, right-handed, Z up, floor at
``z = navmap.floor_z``.

File format (``.ex2scene``, version :data:`SCENE_FORMAT_VERSION`): a ZIP archive written
with fixed timestamps (so rebuilding a scene gives byte-identical files) holding

- ``meta.json``: ``{"format": "ex2scene", "version": 1, "name", "source", "instances":
  [{"id", "category", "category_name", "raw_label", "room"}], "rooms": [{"id", "type",
  "footprint": [[x, y], ...]}], "navmap": {"origin": [x, y], "cell": m, "floor_z": m,
  "body_radius": m, "body_height": m, "camera_height": m, "shape": [rows, cols]}}``;
- ``.npy`` arrays: ``vertices (V,3) float32``, ``faces (F,3) int32``, ``face_instance (F,)
  int32`` (0 = void), ``face_material (F,) int32``, ``materials (M, 11) float32`` (see
  :data:`MATERIAL_FIELDS`), and the navigable map's bit-packed boolean grids ``nav_free``,
  ``nav_interior``, ``nav_occluder``.

Instance ids are 1..I (row ``id - 1`` of the instance table); 0 is void.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
from pydantic import Field

from ex2_gym.schema import Count, Document, Finite, Text, parse_json, validate
from ex2_gym.taxonomy import MPCAT40, NUM_CATEGORIES

SCENE_FORMAT_VERSION: Final[int] = 1

#: Columns of the material table: base colour and the parameters of the procedural texture
#: that the renderer evaluates at the hit point (see ``ex2_gym.sim.renderer``).
MATERIAL_FIELDS: Final[tuple[str, ...]] = (
    "r", "g", "b",          # base colour in [0, 1]
    "scale_u", "scale_v",   # noise frequency along the two texture axes (1/m)
    "grain_freq",           # wood-grain stripe frequency (1/m)
    "grain_warp",           # how strongly noise warps the grain
    "grain_amp",            # grain contrast
    "noise_amp",            # noise contrast (plaster, fabric, stone)
    "tile_size",            # tile edge (m); 0 = no tiles
    "grout_amp",            # darkening of the grout lines
)

_ZIP_DATE: Final[tuple[int, int, int, int, int, int]] = (1980, 1, 1, 0, 0, 0)


class SceneFileError(ValueError):
    """A scene file that cannot be read: names the file, the field and the fix."""


@dataclass(frozen=True)
class Instance:
    """One labelled object instance: an mpcat40 category, the source's raw label, a room."""

    id: int
    category: int
    raw_label: str
    room: int

    @property
    def category_name(self) -> str:
        return MPCAT40[self.category]


@dataclass(frozen=True)
class Room:
    """A room: its type (``"kitchen"``, ...) and its floor footprint polygon (x, y), metres."""

    id: int
    type: str
    footprint: tuple[tuple[float, float], ...]

    @property
    def area(self) -> float:
        """Shoelace area of the footprint, m²."""
        p = np.asarray(self.footprint, dtype=np.float64)
        x, y = p[:, 0], p[:, 1]
        return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


@dataclass
class NavigableMap:
    """Top-down grids of a scene, row ``i`` at ``y = origin_y + (i + 0.5) * cell``.

    - ``interior``: a floor lies below the cell (the cell is inside the scene);
    - ``free``: the column from the floor up to ``body_height`` is empty, so the body's
      axis may pass (before accounting for its radius: see :meth:`clearance`);
    - ``occluder``: geometry fills the cell at ``camera_height`` and blocks the view.
    """

    origin: tuple[float, float]
    cell: float
    floor_z: float
    body_radius: float
    body_height: float
    camera_height: float
    interior: np.ndarray
    free: np.ndarray
    occluder: np.ndarray
    _clearance: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.free.shape)

    def clearance(self) -> np.ndarray:
        """Distance in metres from each cell centre to the nearest blocked cell (float32)."""
        if self._clearance is None:
            from scipy.ndimage import distance_transform_edt

            self._clearance = (
                distance_transform_edt(self.free & self.interior) * self.cell
            ).astype(np.float32)
        return self._clearance

    def navigable(self) -> np.ndarray:
        """Cells where the body's centre may stand: clear by its radius plus a cell's diagonal
        (half for the centre anywhere in its cell, half for the surface anywhere in the blocked
        cell), so that the body cannot touch geometry."""
        return self.clearance() >= self.body_radius + self.cell * 1.4143

    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[Any, Any]:
        """Row and column indices of world points (may fall outside the grid)."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.cell).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.cell).astype(np.int64)
        return row, col

    def cell_to_world(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple[Any, Any]:
        """World coordinates of cell centres."""
        x = self.origin[0] + (np.asarray(col) + 0.5) * self.cell
        y = self.origin[1] + (np.asarray(row) + 0.5) * self.cell
        return x, y


@dataclass
class Scene:
    """A triangle mesh with per-face instance ids and materials, an instance table, rooms and
    the navigable map. See the module docstring for the file format."""

    name: str
    source: str
    vertices: np.ndarray
    faces: np.ndarray
    face_instance: np.ndarray
    face_material: np.ndarray
    materials: np.ndarray
    instances: tuple[Instance, ...]
    rooms: tuple[Room, ...]
    navmap: NavigableMap

    # ---- derived tables -------------------------------------------------------------------
    @property
    def instance_category(self) -> np.ndarray:
        """``(I + 1,) int32``: mpcat40 index per instance id, 0 (void) at index 0."""
        out = np.zeros(len(self.instances) + 1, dtype=np.int32)
        for inst in self.instances:
            out[inst.id] = inst.category
        return out

    def category_counts(self) -> dict[str, int]:
        """Number of instances per mpcat40 category name present in the scene."""
        counts = np.bincount(
            [i.category for i in self.instances], minlength=NUM_CATEGORIES
        )
        return {MPCAT40[c]: int(n) for c, n in enumerate(counts) if n}

    @property
    def navigable_area(self) -> float:
        """Area in m² where the body's centre may stand (largest connected region)."""
        return float(largest_component(self.navmap.navigable()).sum() * self.navmap.cell**2)

    def reachable(self, x: float, y: float) -> np.ndarray:
        """The navigable cells reachable from the point (x, y): the 4-connected component of
        :meth:`NavigableMap.navigable` holding the point's cell, or the nearest navigable cell's
        when the point's own is not navigable (a start on a cell's edge); all False without
        navigable cells."""
        from scipy.ndimage import label

        nav = self.navmap.navigable()
        labels, n = label(nav)
        if n == 0:
            return np.zeros_like(nav, dtype=bool)
        row, col = self.navmap.world_to_cell(x, y)
        rows, cols = np.nonzero(nav)
        k = int(np.argmin((rows - int(row)) ** 2 + (cols - int(col)) ** 2))
        return labels == labels[rows[k], cols[k]]

    def explorable_floor(self, x: float, y: float, reachable: np.ndarray | None = None) -> np.ndarray:
        """The floor an agent starting at (x, y) can see by exploring: the 4-connected regions
        of visible floor (``interior`` and not ``occluder``, as the top-down map counts area
        seen) that hold a cell of :meth:`reachable`."""
        from scipy.ndimage import label

        floor = self.navmap.interior & ~self.navmap.occluder
        labels, _ = label(floor)
        ids = np.unique(labels[(self.reachable(x, y) if reachable is None else reachable) & floor])
        return np.isin(labels, ids[ids > 0])

    def room_at(self, x: float, y: float) -> Room | None:
        """The room whose footprint holds the point (x, y), the smallest where footprints
        overlap; ``None`` outside every room."""
        from matplotlib.path import Path as Polygon

        inside = [r for r in self.rooms if len(r.footprint) >= 3 and Polygon(r.footprint).contains_point((x, y))]
        return min(inside, key=lambda r: r.area) if inside else None

    def reachable_rooms(self, x: float, y: float, reachable: np.ndarray | None = None) -> tuple[Room, ...]:
        """The rooms with a navigable cell reachable from (x, y) (:meth:`reachable`, or the mask
        ``reachable`` already computed for that point) inside their footprint."""
        from matplotlib.path import Path as Polygon

        rows, cols = np.nonzero(self.reachable(x, y) if reachable is None else reachable)
        if len(rows) == 0:
            return ()
        xs, ys = self.navmap.cell_to_world(rows, cols)
        points = np.column_stack([xs, ys])
        return tuple(r for r in self.rooms
                     if len(r.footprint) >= 3 and Polygon(r.footprint).contains_points(points).any())

    def validate(self, where: str = "scene") -> None:
        """Check array shapes, dtypes, index ranges and finiteness; raise ``SceneFileError``."""
        v, f = self.vertices, self.faces
        kinds = {"vertices": "f", "faces": "iu", "face_instance": "iu", "face_material": "iu", "materials": "f"}
        for key, kind in kinds.items():
            a = getattr(self, key)
            if not isinstance(a, np.ndarray) or a.dtype.kind not in kind:
                raise SceneFileError(f"{where}: {key!r} is a {getattr(a, 'dtype', type(a).__name__)} array; expected "
                                     f"{'floats' if kind == 'f' else 'integers'}; rebuild the scene")
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise SceneFileError(f"{where}: 'vertices' must be a non-empty (V, 3) array, got {v.shape}")
        if not np.isfinite(v).all():
            raise SceneFileError(f"{where}: 'vertices' holds NaN or infinite values; rebuild the scene")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise SceneFileError(f"{where}: 'faces' must be a non-empty (F, 3) array, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise SceneFileError(
                f"{where}: 'faces' indexes vertices outside 0..{len(v) - 1} "
                f"(range {f.min()}..{f.max()}); the file is corrupt, rebuild it"
            )
        for key in ("face_instance", "face_material"):
            a = getattr(self, key)
            if a.shape != (len(f),):
                raise SceneFileError(f"{where}: {key!r} must have shape ({len(f)},), got {a.shape}")
        if self.face_instance.min() < 0 or self.face_instance.max() > len(self.instances):
            raise SceneFileError(
                f"{where}: 'face_instance' must lie in 0..{len(self.instances)} (the instance table)"
            )
        if self.materials.ndim != 2 or self.materials.shape[1] != len(MATERIAL_FIELDS):
            raise SceneFileError(
                f"{where}: 'materials' must be (M, {len(MATERIAL_FIELDS)}), got {self.materials.shape}"
            )
        if self.face_material.min() < 0 or self.face_material.max() >= len(self.materials):
            raise SceneFileError(f"{where}: 'face_material' indexes outside the material table")
        for inst in self.instances:
            if not 0 <= inst.category < NUM_CATEGORIES:
                raise SceneFileError(
                    f"{where}: instance {inst.id} has category {inst.category}; mpcat40 is 0..41"
                )
        if [i.id for i in self.instances] != list(range(1, len(self.instances) + 1)):
            raise SceneFileError(f"{where}: instance ids must be 1..{len(self.instances)} in order")

    # ---- file I/O -------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the scene atomically (a temporary file renamed into place)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        nav = self.navmap
        meta = {
            "format": "ex2scene",
            "version": SCENE_FORMAT_VERSION,
            "name": self.name,
            "source": self.source,
            "instances": [
                {"id": i.id, "category": i.category, "category_name": i.category_name,
                 "raw_label": i.raw_label, "room": i.room}
                for i in self.instances
            ],
            "rooms": [
                {"id": r.id, "type": r.type, "footprint": [list(p) for p in r.footprint]}
                for r in self.rooms
            ],
            "navmap": {
                "origin": list(nav.origin), "cell": nav.cell, "floor_z": nav.floor_z,
                "body_radius": nav.body_radius, "body_height": nav.body_height,
                "camera_height": nav.camera_height, "shape": list(nav.shape),
            },
        }
        arrays = {
            "vertices": self.vertices.astype(np.float32),
            "faces": self.faces.astype(np.int32),
            "face_instance": self.face_instance.astype(np.int32),
            "face_material": self.face_material.astype(np.int32),
            "materials": self.materials.astype(np.float32),
            "nav_free": np.packbits(nav.free),
            "nav_interior": np.packbits(nav.interior),
            "nav_occluder": np.packbits(nav.occluder),
        }
        tmp = path.with_name(path.name + f".tmp{os.getpid()}")
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            _write_member(zf, "meta.json", json.dumps(meta, sort_keys=True).encode())
            for key, arr in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
                _write_member(zf, f"{key}.npy", buf.getvalue())
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scene:
        """Read a scene file; raise :class:`SceneFileError` naming the file and the problem."""
        path = Path(path)
        if not path.is_file():
            raise SceneFileError(f"{path}: no such scene file")
        try:
            with zipfile.ZipFile(path) as zf:
                names = set(zf.namelist())
                if "meta.json" not in names:
                    raise SceneFileError(f"{path}: missing 'meta.json'; not an ex2scene file")
                meta = parse_json(zf.read("meta.json"), f"{path}: 'meta.json'", SceneFileError,
                                  "; rebuild the scene")
                _check_meta(meta, path)
                arrays: dict[str, np.ndarray] = {}
                for key in ("vertices", "faces", "face_instance", "face_material", "materials",
                            "nav_free", "nav_interior", "nav_occluder"):
                    if f"{key}.npy" not in names:
                        raise SceneFileError(f"{path}: missing array {key!r}; rebuild the scene")
                    arrays[key] = np.lib.format.read_array(
                        io.BytesIO(zf.read(f"{key}.npy")), allow_pickle=False
                    )
        except SceneFileError:
            raise
        except (zipfile.BadZipFile, json.JSONDecodeError, ValueError, OSError, EOFError) as exc:
            raise SceneFileError(
                f"{path}: corrupt scene file ({exc}); delete it to have it rebuilt"
            ) from None
        doc = validate(SceneMeta, meta, f"{path}: 'meta.json'", SceneFileError, "; rebuild the scene")
        nm = doc.navmap
        shape = (nm.shape[0], nm.shape[1])
        n = shape[0] * shape[1]

        def grid(key: str) -> np.ndarray:
            if arrays[key].dtype != np.uint8:
                raise SceneFileError(f"{path}: {key!r} is a {arrays[key].dtype} array; expected bit-packed uint8; "
                                     "rebuild the scene")
            bits = np.unpackbits(arrays[key].ravel())
            if len(bits) < n:
                raise SceneFileError(f"{path}: {key!r} holds fewer than {n} cells (navmap.shape {list(shape)}); "
                                     "rebuild the scene")
            return bits[:n].reshape(shape).astype(bool)

        navmap = NavigableMap(
            origin=(nm.origin[0], nm.origin[1]), cell=nm.cell, floor_z=nm.floor_z,
            body_radius=nm.body_radius, body_height=nm.body_height, camera_height=nm.camera_height,
            interior=grid("nav_interior"), free=grid("nav_free"), occluder=grid("nav_occluder"),
        )
        instances = tuple(Instance(i.id, i.category, i.raw_label, i.room) for i in doc.instances)
        rooms = tuple(Room(r.id, r.type, tuple((q[0], q[1]) for q in r.footprint)) for r in doc.rooms)
        scene = cls(
            name=doc.name, source=doc.source,
            vertices=arrays["vertices"], faces=arrays["faces"],
            face_instance=arrays["face_instance"], face_material=arrays["face_material"],
            materials=arrays["materials"], instances=instances, rooms=rooms, navmap=navmap,
        )
        scene.validate(where=str(path))
        return scene


Point = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class InstanceMeta(Document):
    """One row of ``meta.json``'s instance table."""

    id: Annotated[int, Field(ge=1)]
    category: Annotated[int, Field(ge=0, lt=NUM_CATEGORIES)]
    raw_label: Text
    room: int


class RoomMeta(Document):
    """One room of ``meta.json``: its type and floor footprint polygon."""

    id: int
    type: Text
    footprint: list[Point]


class NavMeta(Document):
    """The navigable map's frame in ``meta.json`` (its grids are ``.npy`` members)."""

    origin: Point
    cell: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    floor_z: Finite
    body_radius: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    body_height: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    camera_height: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    #: rows and columns (at most 65,536 each; a house at 2.5 cm cells needs under 8,000)
    shape: Annotated[list[Annotated[int, Field(ge=1, le=1 << 16)]], Field(min_length=2, max_length=2)]


class SceneMeta(Document):
    """``meta.json`` of an ``.ex2scene`` file (see the module docstring)."""

    format: Literal["ex2scene"]
    version: Count
    name: Text
    source: Text
    instances: list[InstanceMeta]
    rooms: list[RoomMeta]
    navmap: NavMeta


def _write_member(zf: zipfile.ZipFile, name: str, data: bytes) -> None:
    info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    zf.writestr(info, data)


def _check_meta(meta: Any, path: Path) -> None:
    if not isinstance(meta, dict) or meta.get("format") != "ex2scene":
        raise SceneFileError(f"{path}: 'meta.json' field 'format' must be 'ex2scene'")
    version = meta.get("version")
    if version != SCENE_FORMAT_VERSION:
        raise SceneFileError(
            f"{path}: field 'version' is {version!r}, this ex2_gym reads version "
            f"{SCENE_FORMAT_VERSION}; rebuild the scene or upgrade ex2_gym"
        )


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of a boolean grid (empty grid -> all False)."""
    from scipy.ndimage import label

    labels, n = label(mask)
    if n == 0:
        return np.zeros_like(mask, dtype=bool)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))
