"""Generic mesh files with named objects: Wavefront OBJ and glTF (``.glb`` / ``.gltf``).

Each named object becomes one instance whose raw label is its name, mapped to mpcat40 by the
rules of ``ex2_gym.scenes.labels`` (synonyms such as ``couch -> sofa``, ``lamp -> lighting``,
``painting -> picture``, ``dresser -> chest_of_drawers``; ``mapping=`` adds the user's own).

- **OBJ** is read here, not by trimesh, because trimesh groups faces by material by default
  and so merges differently named objects that share one: every ``o`` or ``g`` statement starts
  a new instance named by it; faces before the first are void. ``v x y z [r g b]`` vertex
  colours and the ``Kd`` colours of the ``mtllib`` materials give the appearance. OBJ has no
  fixed up axis; exporters (Blender, 3ds Max, Maya) write Y up, so ``up="y"`` is the default.
- **glTF** is read with trimesh's scene graph (node names survive; trimesh only appends a
  suffix to make repeated names unique, which the name rules ignore). An instance is a node
  directly below the scene's wrapper nodes (the common path of all mesh nodes from the root),
  with all the meshes below it; its label is that node's name. glTF is Y-up by specification.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from ex2_gym.scenes.labels import LabelMap
from ex2_gym.scenes.loaders.common import (
    LabelledMesh,
    LoadReport,
    RawInstance,
    SceneLoadError,
    assemble_scene,
    triangulate_polygons,
    y_up_to_z_up,
)
from ex2_gym.scenes.loaders.textures import face_texels, merge_parts, read_textured_parts
from ex2_gym.scenes.scene import Scene


def _read_mtl(path: Path) -> dict[str, tuple[float, float, float]]:
    out: dict[str, tuple[float, float, float]] = {}
    if not path.is_file():
        return out
    name = None
    for line in path.read_text(errors="replace").splitlines():
        t = line.split()
        if len(t) >= 2 and t[0] == "newmtl":
            name = " ".join(t[1:])
        elif len(t) >= 4 and t[0] == "Kd" and name is not None:
            try:
                out[name] = (float(t[1]), float(t[2]), float(t[3]))
            except ValueError:
                pass
    return out


def _face(tokens: list[str], n_verts: int) -> np.ndarray:
    """An ``f`` statement's 0-based vertex indices (``v``, ``v/vt`` or ``v/vt/vn``; negative
    indices count back from the last vertex read)."""
    idx = []
    for tok in tokens:
        i = int(tok.split("/")[0])
        idx.append(i - 1 if i > 0 else n_verts + i)
    if len(idx) < 3:
        raise ValueError("a face needs 3 vertices")
    return np.asarray(idx, dtype=np.int64)


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], np.ndarray | None]:
    """``(vertices, triangles, face object (0 = none, k = names[k - 1]), names, face rgb or None)``."""
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise SceneLoadError(f"{path}: not a text OBJ file; expected Wavefront OBJ ('v', 'f', 'o' lines)") from None
    verts: list[list[float]] = []
    vcols: list[list[float] | None] = []
    polys: list[np.ndarray] = []
    poly_obj: list[int] = []
    poly_mat: list[str | None] = []
    names: list[str] = []
    materials: dict[str, tuple[float, float, float]] = {}
    current, mat = 0, None
    for n, line in enumerate(text.splitlines(), 1):
        t = line.split()
        if not t or t[0].startswith("#"):
            continue
        try:
            if t[0] == "v":
                verts.append([float(t[1]), float(t[2]), float(t[3])])
                vcols.append([float(x) for x in t[4:7]] if len(t) >= 7 else None)
            elif t[0] == "f":
                polys.append(_face(t[1:], len(verts)))
                poly_obj.append(current)
                poly_mat.append(mat)
            elif t[0] in ("o", "g"):
                names.append(" ".join(t[1:]) if len(t) > 1 else "unnamed")
                current = len(names)
            elif t[0] == "usemtl":
                mat = " ".join(t[1:])
            elif t[0] == "mtllib":
                materials.update(_read_mtl(path.parent / " ".join(t[1:])))
        except (IndexError, ValueError) as exc:
            raise SceneLoadError(f"{path}, line {n}: malformed {t[0]!r} statement {line[:60]!r} ({exc}); "
                                 "expected Wavefront OBJ syntax") from None
    if not polys or not verts:
        raise SceneLoadError(f"{path}: empty mesh ({len(verts)} vertices, {len(polys)} faces); expected "
                             "an OBJ with 'v' and 'f' lines")
    v = np.asarray(verts, dtype=np.float64)
    tris, src = triangulate_polygons(polys)
    if tris.min() < 0 or tris.max() >= len(v):
        bad = int(src[np.flatnonzero((tris < 0).any(axis=1) | (tris >= len(v)).any(axis=1))[0]])
        raise SceneLoadError(f"{path}: face {bad + 1} indexes a vertex outside 1..{len(v)}; the file is "
                             "truncated or corrupt")
    face_obj = np.asarray(poly_obj, dtype=np.int64)[src]
    rgb = None
    if all(c is not None for c in vcols):
        rgb = np.asarray(vcols, dtype=np.float64)[tris].mean(axis=1)
    elif materials and all(m in materials for m in poly_mat):
        rgb = np.asarray([materials[m] for m in poly_mat], dtype=np.float64)[src]  # type: ignore[index]
    return v, tris, face_obj, names, rgb


def _object_nodes(lineages: dict[str, tuple[str, ...]]) -> dict[str, str]:
    """Each mesh node -> its object node (the first node below the wrappers shared by all)."""
    common = 0
    if len(lineages) > 1:
        first = next(iter(lineages.values()))
        while all(len(p) > common + 1 and p[common] == first[common] for p in lineages.values()):
            common += 1
    return {n: p[min(common, len(p) - 1)] for n, p in lineages.items()}


def _node_order(path: Path) -> dict[str, int]:
    """Node name -> index in the file's ``nodes`` array, so that instances keep the file's order
    (trimesh's graph does not); empty when the JSON cannot be read."""
    try:
        data = path.read_bytes()
        if data[:4] == b"glTF":
            length = struct.unpack_from("<I", data, 12)[0]
            doc = json.loads(data[20:20 + length])
        else:
            doc = json.loads(data)
        return {str(n.get("name", "")): i for i, n in enumerate(doc.get("nodes", []))}
    except (OSError, ValueError, struct.error, AttributeError, TypeError):
        return {}


def read_gltf(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], np.ndarray | None]:
    """``(vertices Y-up, triangles, face object, object names, face rgb with NaN rows where a mesh
    has no colour, or None when none has)``; a textured mesh's face takes the texel at its UV
    centroid."""
    parts = read_textured_parts(path, "a glTF file with named mesh nodes")
    order = _node_order(path)
    parts.sort(key=lambda p: (order.get(p.name, len(order)), p.name))
    owner = _object_nodes({p.name: p.lineage for p in parts})
    names = list(dict.fromkeys(owner[p.name] for p in parts))
    part_object = np.asarray([names.index(owner[p.name]) + 1 for p in parts], dtype=np.int64)
    colours = []
    for part in parts:
        px = face_texels(part)
        if px is not None:
            colours.append(px / 255.0)
        elif part.face_rgb is not None:
            colours.append(part.face_rgb)
        else:
            colours.append(np.full((len(part.faces), 3), np.nan))
    vertices, faces, face_part = merge_parts(parts)
    face_rgb = np.concatenate(colours)
    return vertices, faces, part_object[face_part], names, None if np.isnan(face_rgb).all() else face_rgb


def load_mesh_file(path: Path, *, labels: LabelMap | None = None, up: str | None = None,
                   floor_z: float | None = None) -> tuple[Scene, LoadReport]:
    """Load an OBJ, GLB or glTF file with named objects (see the module docstring)."""
    labels = labels or LabelMap()
    suffix = path.suffix.lower()
    if suffix == ".obj":
        v, tris, face_obj, names, rgb = read_obj(path)
        fmt = "obj"
    else:
        v, tris, face_obj, names, rgb = read_gltf(path)
        fmt = "gltf"
    up = up or "y"
    instances = [RawInstance(labels.category(name), name) for name in names]
    vertices = y_up_to_z_up(v) if up == "y" else v
    report = LoadReport(fmt, files=[str(path)], misc_labels=labels.misc, unlabeled_faces=int((face_obj == 0).sum()))
    mesh = LabelledMesh(vertices, tris, face_obj, instances, face_rgb=rgb)
    return assemble_scene(mesh, name=path.stem, source=fmt, where=str(path), floor_z=floor_z), report
