"""What every dataset loader shares: the error type, the load report, axis conversion, PLY
reading, floor detection, appearance and the assembly of a labelled mesh into a :class:`Scene`.

A loader reads its dataset's files into a :class:`LabelledMesh` (Z-up metres, per-face instance
indices into a table of :class:`RawInstance`, optional per-face colours, rooms) and calls
:func:`assemble_scene`, which checks it, finds the floor, builds the navigable map and refuses a
scene where the agent cannot stand anywhere.
"""

from __future__ import annotations

import colorsys
import zlib
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from ex2_gym.scenes.geometry import PLASTER, Pattern
from ex2_gym.scenes.navmap import SceneExtentError, build_navmap, check_extent
from ex2_gym.scenes.scene import Instance, Room, Scene, SceneFileError
from ex2_gym.taxonomy import MPCAT40

#: Bumped whenever a loader's output changes, so that cached scenes are rebuilt.
# 2: floors and walls read two-sided (floor detection and navigable map); 3: lowest storey; 4: ProcTHOR holes
# cut where they are in the world, object types and rooms from the asset database and the floor plan, ScanNet
# label tables read as distributed
LOADER_VERSION = 4

FLOOR_BIN = 0.02  # m, height bins of the floor histogram
SLAB_MAX = 0.3  # m, the thickest floor slab whose underside detect_floor_z skips
FLOOR_SHARE = 0.2  # a height bin is a floor candidate with this share of the largest bin's area


class SceneLoadError(SceneFileError):
    """A dataset file that cannot be loaded: the message names the file, what is wrong and what
    was expected."""


@dataclass(frozen=True)
class RawInstance:
    """One object as the dataset describes it, before ids are compacted."""

    category: int
    raw_label: str
    room: int = -1


@dataclass
class LoadReport:
    """What a loader found, for ``ex2-scene info``: the format, the files read, the raw labels
    that mapped to ``misc`` and the faces that carry no object."""

    format: str
    files: list[str] = field(default_factory=list)
    misc_labels: Counter[str] = field(default_factory=Counter)
    unlabeled_faces: int = 0
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"format": self.format, "files": self.files, "misc_labels": dict(self.misc_labels),
                "unlabeled_faces": self.unlabeled_faces, "notes": self.notes}

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> LoadReport:
        return cls(str(doc["format"]), list(doc["files"]), Counter(doc["misc_labels"]),
                   int(doc["unlabeled_faces"]), list(doc["notes"]))


@dataclass
class LabelledMesh:
    """A loader's output: triangles (Z up, metres), ``face_instance`` = 1 + index into
    ``instances`` (0: no object), optional ``face_rgb`` in [0, 1] (else a colour per category),
    rooms."""

    vertices: np.ndarray
    faces: np.ndarray
    face_instance: np.ndarray
    instances: list[RawInstance]
    rooms: list[Room] = field(default_factory=list)
    face_rgb: np.ndarray | None = None  # NaN rows: no colour for that face
    pattern: Pattern = PLASTER
    #: a loader that builds its own appearance passes the material table and per-face indices
    face_material: np.ndarray | None = None
    materials: np.ndarray | None = None


def y_up_to_z_up(v: np.ndarray) -> np.ndarray:
    """Rotate right-handed Y-up coordinates (glTF, OBJ, Habitat) to Z up: ``(x, y, z) -> (x, -z, y)``,
    a +90° rotation about X that keeps handedness."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)


def triangulate_polygons(polygons: Sequence[np.ndarray] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate faces of 3 or more vertices: ``(triangles (T, 3), source face (T,))``.

    A quad ``(a, b, c, d)`` becomes ``(a, b, c), (a, c, d)``: both carry the quad's labels."""
    if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
        groups = {polygons.shape[1]: np.arange(len(polygons))}
        arr = {polygons.shape[1]: polygons}
    else:
        lengths = np.fromiter((len(p) for p in polygons), dtype=np.int64, count=len(polygons))
        groups = {int(k): np.flatnonzero(lengths == k) for k in np.unique(lengths)}
        arr = {k: np.stack([polygons[int(i)] for i in idx]) if len(idx) else np.zeros((0, k), np.int64)
               for k, idx in groups.items()}
    tris, src = [], []
    for k, idx in groups.items():
        if k < 3:
            continue
        a = np.asarray(arr[k], dtype=np.int64)
        for j in range(1, k - 1):
            tris.append(np.stack([a[:, 0], a[:, j], a[:, j + 1]], axis=1))
            src.append(idx)
    if not tris:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    order = np.argsort(np.concatenate(src), kind="stable")
    return np.concatenate(tris)[order], np.concatenate(src)[order]


@dataclass
class PlyMesh:
    """The parts of a PLY file the loaders use."""

    vertices: np.ndarray  # (V, 3) float64
    polygons: Sequence[np.ndarray] | np.ndarray  # per face, its vertex indices
    face: dict[str, np.ndarray]  # requested face properties
    vertex: dict[str, np.ndarray]  # requested vertex properties that exist


def read_ply(path: Path, *, face_properties: Sequence[str] = (),
             vertex_properties: Sequence[str] = ("red", "green", "blue")) -> PlyMesh:
    """Read a PLY mesh with plyfile (which keeps the face attributes trimesh drops).

    ``face_properties`` must all exist (else :class:`SceneLoadError` naming them);
    ``vertex_properties`` are read when present."""
    from plyfile import PlyData, PlyParseError

    if not path.is_file():
        raise SceneLoadError(f"{path}: file not found")
    with path.open("rb") as fh:
        if fh.read(4) not in (b"ply\n", b"ply\r"):
            raise SceneLoadError(f"{path}: wrong PLY header: the file must start with the line 'ply'")
    ply = None
    for k in (3, 4):  # fast path: plyfile reads fixed-length lists in one block (and checks them)
        try:
            ply = PlyData.read(str(path), known_list_len={"face": {"vertex_indices": k, "vertex_index": k}})
            break
        except Exception:  # any failure falls back to the checked generic read below
            continue
    try:
        ply = ply or PlyData.read(str(path))
    except (PlyParseError, ValueError, IndexError, TypeError, EOFError, OSError, UnicodeDecodeError,
            KeyError, AttributeError) as exc:
        raise SceneLoadError(f"{path}: wrong or truncated PLY file ({type(exc).__name__}: {exc}); "
                             "expected a PLY with 'vertex' and 'face' elements") from None
    names = [e.name for e in ply.elements]
    if "vertex" not in names or "face" not in names:
        raise SceneLoadError(f"{path}: wrong PLY header: elements {names}; expected 'vertex' and 'face'")
    vert, face = ply["vertex"], ply["face"]
    vprops = {p.name for p in vert.properties}
    if not {"x", "y", "z"} <= vprops:
        raise SceneLoadError(f"{path}: wrong PLY header: vertex properties {sorted(vprops)}; expected x, y, z")
    fprops = {p.name for p in face.properties}
    list_name = next((n for n in ("vertex_indices", "vertex_index") if n in fprops), None)
    missing = [p for p in face_properties if p not in fprops]
    if list_name is None or missing:
        want = ["vertex_indices", *face_properties]
        raise SceneLoadError(f"{path}: wrong PLY header: face properties {sorted(fprops)}; expected {want}")
    try:
        vertices = np.stack([np.asarray(vert[c], dtype=np.float64) for c in "xyz"], axis=1)
        raw = face[list_name]
        polygons: Sequence[np.ndarray] | np.ndarray
        if raw.dtype != object:
            polygons = np.asarray(raw, dtype=np.int64)
        elif len(raw) and len({len(p) for p in raw}) == 1:
            polygons = np.vstack(raw).astype(np.int64)
        else:
            polygons = [np.asarray(p, dtype=np.int64) for p in raw]
        fdata = {p: np.asarray(face[p]).astype(np.int64) for p in face_properties}
        vdata = {p: np.asarray(vert[p]) for p in vertex_properties if p in vprops}
    except (ValueError, TypeError) as exc:
        raise SceneLoadError(f"{path}: malformed PLY data ({exc})") from None
    lo, hi = _index_range(polygons)
    if lo < 0 or hi >= len(vertices):
        raise SceneLoadError(f"{path}: face indices {lo}..{hi} fall outside the {len(vertices)} vertices "
                             f"(expected 0..{len(vertices) - 1}); the file is truncated or corrupt")
    return PlyMesh(vertices, polygons, fdata, vdata)


def _index_range(polygons: Sequence[np.ndarray] | np.ndarray) -> tuple[int, int]:
    if isinstance(polygons, np.ndarray):
        return (int(polygons.min()), int(polygons.max())) if polygons.size else (0, -1)
    sizes = [p for p in polygons if p.size]
    if not sizes:
        return 0, -1
    return min(int(p.min()) for p in sizes), max(int(p.max()) for p in sizes)


def check_faces(faces: np.ndarray, n_vertices: int, where: str) -> None:
    """:class:`SceneLoadError` when a face indexes a vertex outside ``0..n_vertices - 1``."""
    if faces.size and (faces.min() < 0 or faces.max() >= n_vertices):
        raise SceneLoadError(f"{where}: face indices {faces.min()}..{faces.max()} fall outside the "
                             f"{n_vertices} vertices (expected 0..{n_vertices - 1}); the file is corrupt")


def vertex_rgb(ply: PlyMesh) -> np.ndarray | None:
    """Per-vertex colour in [0, 1] when the PLY has ``red``, ``green``, ``blue``."""
    if not all(c in ply.vertex for c in ("red", "green", "blue")):
        return None
    rgb = np.stack([ply.vertex[c] for c in ("red", "green", "blue")], axis=1).astype(np.float64)
    return rgb / (255.0 if rgb.max(initial=0) > 1.0 else 1.0)


def detect_floor_z(vertices: np.ndarray, faces: np.ndarray) -> float | None:
    """Height of the floor, read two-sided (real meshes have inconsistent winding: a floor whose
    faces point down is still a floor): among horizontal faces (|n_z| > 0.9), the 2 cm height
    bins holding at least a fifth of the area of the largest one are the candidates (a ground
    floor may be much smaller than the storey above it); the lowest candidate is the lowest
    storey (not a table top; ceilings and upper storeys lie above),
    and a candidate less than 0.3 m above it replaces it (the lowest was the underside of the
    floor slab). The height is refined to the area-weighted mean in that bin and its
    neighbours."""
    v = vertices.astype(np.float64)
    tri = v[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1) / 2.0
    with np.errstate(invalid="ignore", divide="ignore"):
        nz = cross[:, 2] / (2.0 * area)
    flat = (area > 0) & (np.abs(nz) > 0.9)
    if not flat.any():
        return None
    z = tri[flat, :, 2].mean(axis=1)
    a = area[flat]
    lo = z.min()
    bins = np.floor((z - lo) / FLOOR_BIN).astype(np.int64)
    hist = np.bincount(bins, weights=a)
    candidates = np.flatnonzero(hist >= FLOOR_SHARE * hist.max())
    k = int(candidates[0])
    above = candidates[(candidates > k + 1) & (candidates * FLOOR_BIN <= k * FLOOR_BIN + SLAB_MAX)]
    if len(above):
        k = int(above[-1])
    sel = np.abs(bins - k) <= 1
    return float(np.average(z[sel], weights=a[sel]))


UP_AXIS_RATIO = 1.5  # a level across another axis this much larger than the floor's suggests a wrong up axis


def largest_flat_level(vertices: np.ndarray, faces: np.ndarray, axis: int) -> float:
    """Area (m²) of the largest 2 cm level of faces facing along ``axis`` (read two-sided)."""
    tri = vertices.astype(np.float64)[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1) / 2.0
    with np.errstate(invalid="ignore", divide="ignore"):
        flat = (area > 0) & (np.abs(cross[:, axis] / (2.0 * area)) > 0.9)
    if not flat.any():
        return 0.0
    c = tri[flat, :, axis].mean(axis=1)
    bins = np.floor((c - c.min()) / FLOOR_BIN).astype(np.int64)
    return float(np.bincount(bins, weights=area[flat]).max())


_SURFACE_RGB = {"wall": (0.86, 0.84, 0.8), "floor": (0.55, 0.43, 0.32), "ceiling": (0.93, 0.93, 0.92),
                "door": (0.6, 0.45, 0.3), "window": (0.7, 0.8, 0.88)}


def category_rgb(category: int, instance: int) -> tuple[float, float, float]:
    """A muted, deterministic colour for an instance of a category, for meshes without colour:
    a hue per category, small variation per instance (never the semantic palette)."""
    name = MPCAT40[category]
    jitter = (zlib.crc32(f"{instance}".encode()) % 1000) / 1000.0 - 0.5
    if name in _SURFACE_RGB:
        r, g, b = _SURFACE_RGB[name]
        return (min(1.0, r + 0.06 * jitter), min(1.0, g + 0.06 * jitter), min(1.0, b + 0.06 * jitter))
    hue = (zlib.crc32(name.encode()) % 360) / 360.0
    return colorsys.hsv_to_rgb((hue + 0.05 * jitter) % 1.0, 0.35, 0.65 + 0.15 * jitter)


def _materials(mesh: LabelledMesh, face_instance: np.ndarray, instances: list[RawInstance]
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per-face colours quantised to 32 levels per channel, one material per colour; faces without
    colour (no ``face_rgb``, or NaN rows in it) take their instance's :func:`category_rgb`."""
    p = mesh.pattern
    tex = [p.scale_u, p.scale_v, p.grain_freq, p.grain_warp, p.grain_amp, p.noise_amp, p.tile_size,
           p.grout_amp]
    by_instance = np.asarray([(0.5, 0.5, 0.5)] + [category_rgb(inst.category, i + 1)
                                                   for i, inst in enumerate(instances)])
    if mesh.face_rgb is not None:
        rgb = np.array(mesh.face_rgb, dtype=np.float64)
        missing = np.isnan(rgb).any(axis=1)
        rgb[missing] = by_instance[face_instance[missing]]
        q = np.round(np.clip(rgb, 0.0, 1.0) * 31.0).astype(np.int64)
        keys, face_material = np.unique(q[:, 0] * 1024 + q[:, 1] * 32 + q[:, 2], return_inverse=True)
        base = np.stack([keys // 1024, (keys // 32) % 32, keys % 32], axis=1) / 31.0
    else:
        base, face_material = by_instance, face_instance.astype(np.int64)
    table = np.concatenate([base, np.tile(tex, (len(base), 1))], axis=1).astype(np.float32)
    return face_material.astype(np.int32), table


def assemble_scene(mesh: LabelledMesh, *, name: str, source: str, where: str,
                   floor_z: float | None = None, up_known: bool = False) -> Scene:
    """Check a loader's mesh, compact the instance table to the instances that own faces (ids
    1..I in the dataset's order), find the floor and build the navigable map.

    Raises :class:`SceneLoadError` (naming ``where``) for an empty mesh, NaN vertices, face
    indices out of range, and a scene with no navigable floor. Warns when the up axis may be wrong
    (unless ``up_known``: a format that fixes it) and when the navigable floor is split."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise SceneLoadError(f"{where}: empty mesh ({len(v)} vertices, {len(f)} triangles); "
                             "expected a mesh with triangles")
    if not np.isfinite(v).all():
        bad = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
        raise SceneLoadError(f"{where}: vertex {bad} has NaN or infinite coordinates; expected finite "
                             "coordinates in metres")
    check_faces(f, len(v), where)
    fi = np.asarray(mesh.face_instance, dtype=np.int64)
    if fi.shape != (len(f),):
        raise SceneLoadError(f"{where}: {len(fi)} face labels for {len(f)} triangles")
    if fi.min() < 0 or fi.max() > len(mesh.instances):
        raise SceneLoadError(f"{where}: a face names object {fi.max() - 1}, but the object table has "
                             f"{len(mesh.instances)} entries (expected 0..{len(mesh.instances) - 1})")
    used = np.zeros(len(mesh.instances) + 1, dtype=bool)
    used[fi] = True
    used[0] = False
    new_id = np.zeros(len(mesh.instances) + 1, dtype=np.int64)
    new_id[used] = np.arange(1, used.sum() + 1)
    kept = [inst for i, inst in enumerate(mesh.instances) if used[i + 1]]
    face_instance = new_id[fi]
    instances = tuple(Instance(i + 1, inst.category, inst.raw_label, inst.room) for i, inst in enumerate(kept))
    if mesh.materials is not None and mesh.face_material is not None:
        face_material, materials = mesh.face_material.astype(np.int32), mesh.materials.astype(np.float32)
    else:
        face_material, materials = _materials(mesh, face_instance, kept)

    try:
        check_extent(v)
    except SceneExtentError as exc:
        raise SceneLoadError(f"{where}: {exc}") from None
    z_lo, z_hi = float(v[:, 2].min()), float(v[:, 2].max())
    if floor_z is None:
        floor_z = detect_floor_z(v, f)
        if floor_z is None:
            raise SceneLoadError(f"{where}: no navigable floor: the mesh has no horizontal surface; "
                                 "expected a floor (check the up axis: pass up='y' or up='z')")
    elif not z_lo <= floor_z <= z_hi:
        raise SceneLoadError(f"{where}: floor_z={floor_z!r} is outside the mesh's heights [{z_lo:.2f}, {z_hi:.2f}] m; "
                             "pass a floor_z inside that range, or leave it out to detect the floor")
    navmap = build_navmap(v.astype(np.float32), f, floor_z=floor_z, two_sided=True)
    scene = Scene(name=name, source=source, vertices=v.astype(np.float32), faces=f.astype(np.int32),
                  face_instance=face_instance.astype(np.int32), face_material=face_material,
                  materials=materials, instances=instances, rooms=tuple(mesh.rooms), navmap=navmap)
    if scene.navigable_area <= 0.0:
        raise SceneLoadError(
            f"{where}: no navigable floor: no place at floor height z = {floor_z:.2f} m has "
            f"{navmap.body_radius} m of clearance around it and {navmap.body_height} m of free height "
            "above it; expected a floor under open space (check the up axis with up='y' or up='z', "
            "or pass floor_z)"
        )
    warn_if_split(navmap.navigable(), navmap.cell, where)
    levels = [largest_flat_level(v, f, axis) for axis in range(3)] if not up_known else []
    if not up_known and max(levels[0], levels[1]) > UP_AXIS_RATIO * levels[2]:
        import warnings

        across = "xy"[int(levels[1] > levels[0])]
        warnings.warn(f"{where}: the mesh may be read with the wrong up axis: its largest flat level covers "
                      f"{max(levels[:2]):.1f} m² across the loaded {across} axis against {levels[2]:.1f} m² across "
                      "the up axis (floors and ceilings are a house's largest flat surfaces); try the other up axis "
                      "(up='y' or up='z')", stacklevel=2)
    footprint = float(np.prod(v[:, :2].max(axis=0) - v[:, :2].min(axis=0)))
    if footprint > 0 and scene.navigable_area < 0.05 * footprint:
        import warnings

        warnings.warn(f"{where}: the floor found at z = {floor_z:.2f} m is navigable over "
                      f"{scene.navigable_area:.1f} m², under 5 % of the mesh's {footprint:.1f} m² footprint: the up "
                      "axis may be wrong (pass up='y' or up='z') or the floor another level (pass floor_z)",
                      stacklevel=2)
    scene.validate(where=where)
    return scene


#: A dataset scene whose largest navigable region holds less than this share of the navigable
#: floor is reported: episodes start in the largest region and never reach the rest.
CONNECTED_SHARE: Final[float] = 0.9


def warn_if_split(navigable: np.ndarray, cell: float, where: str) -> list[float]:
    """The areas (m², largest first) of the 4-connected regions of a navigable grid; warns when the
    largest holds under :data:`CONNECTED_SHARE` of them all (a walled-up doorway, a closed door,
    or a floor of separate rooms), naming the regions' sizes."""
    from scipy.ndimage import label

    labels, n = label(navigable)
    if n == 0:
        return []
    sizes = np.bincount(labels.ravel())[1:].astype(np.float64) * cell**2
    areas = sorted((float(a) for a in sizes), reverse=True)
    total = sum(areas)
    if areas[0] < CONNECTED_SHARE * total:
        import warnings

        shown = ", ".join(f"{a:.1f}" for a in areas[:6]) + (f" and {len(areas) - 6} more" if len(areas) > 6 else "")
        warnings.warn(f"{where}: the navigable floor is split into {len(areas)} regions ({shown} m²); episodes start "
                      f"in the largest, {100 * areas[0] / total:.0f} % of it, and never reach the others: check for "
                      "closed or walled-up doorways, or load the rooms as separate scenes", stacklevel=3)
    return areas


def require(path: Path, what: str, expected: str) -> Path:
    """``path`` if it is a file, else a :class:`SceneLoadError` naming the missing companion."""
    if not path.is_file():
        raise SceneLoadError(f"{path}: missing {what}; expected {expected}")
    return path
