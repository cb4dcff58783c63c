"""Writers of small scenes in each dataset's own file format, for the loader tests.

One two-room house, built from boxes whose faces are quads (Z up, metres): a floor slab with
its top at z = 0, outer walls, an inner wall at x = 3 with a 1 m doorway, a chair and a couch
in room 0 (x < 3) and a table in room 1. Each writer stores it the way its dataset does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement

ROOMS = ((0.0, 0.0, 3.0, 4.0), (3.0, 0.0, 6.0, 4.0))  # x0, y0, x1, y1


@dataclass(frozen=True)
class Obj:
    label: str  # raw label
    mpcat40: str  # the category the loader must give it
    room: int
    boxes: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]
    rgb: tuple[int, int, int]


OBJECTS: tuple[Obj, ...] = (
    Obj("floor", "floor", 0, (((-0.1, -0.1, -0.1), (6.1, 4.1, 0.0)),), (140, 110, 80)),
    Obj("wall", "wall", 0, (((-0.1, -0.1, 0.0), (6.1, 0.0, 2.5)), ((-0.1, 4.0, 0.0), (6.1, 4.1, 2.5)),
                            ((-0.1, 0.0, 0.0), (0.0, 4.0, 2.5)), ((6.0, 0.0, 0.0), (6.1, 4.0, 2.5))), (220, 215, 205)),
    Obj("partition wall", "wall", 1, (((2.95, 0.0, 0.0), (3.05, 1.5, 2.5)), ((2.95, 2.5, 0.0), (3.05, 4.0, 2.5)),
                                      ((2.95, 1.5, 2.1), (3.05, 2.5, 2.5))), (200, 200, 190)),
    Obj("chair", "chair", 0, (((0.8, 0.8, 0.0), (1.3, 1.3, 0.9)),), (150, 90, 40)),
    Obj("couch", "sofa", 0, (((0.3, 2.8, 0.0), (2.3, 3.7, 0.85)),), (60, 80, 140)),
    Obj("table", "table", 1, (((4.0, 1.7, 0.0), (5.0, 2.3, 0.75)),), (170, 120, 70)),
)

_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
_QUADS = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])


def quads() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(vertices (V, 3), quads (Q, 4), object index per quad)``; vertices are not shared
    between objects."""
    verts, faces, obj = [], [], []
    for k, o in enumerate(OBJECTS):
        for lo, hi in o.boxes:
            base = sum(len(v) for v in verts)
            verts.append(np.asarray(lo) + _CORNERS * (np.asarray(hi) - np.asarray(lo)))
            faces.append(_QUADS + base)
            obj.append(np.full(6, k))
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(obj)


def triangles() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v, q, obj = quads()
    tris = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    return v, tris, np.concatenate([obj, obj])


def z_up_to_y_up(v: np.ndarray) -> np.ndarray:
    """The inverse of the loaders' Y-up -> Z-up rotation: ``(x, y, z) -> (x, z, -y)``."""
    return np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)


def _vertex_element(v: np.ndarray, obj_of_vertex: np.ndarray, extra: dict[str, np.ndarray] | None = None,
                    alpha: bool = False) -> PlyElement:
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if alpha:
        fields.append(("alpha", "u1"))
    for name, arr in (extra or {}).items():
        fields.append((name, arr.dtype.str))
    data = np.zeros(len(v), dtype=fields)
    data["x"], data["y"], data["z"] = v[:, 0], v[:, 1], v[:, 2]
    rgb = np.asarray([OBJECTS[k].rgb for k in obj_of_vertex])
    data["red"], data["green"], data["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    for name, arr in (extra or {}).items():
        data[name] = arr
    return PlyElement.describe(data, "vertex")


def _face_element(faces: np.ndarray, props: dict[str, np.ndarray]) -> PlyElement:
    k = faces.shape[1]
    data = np.zeros(len(faces), dtype=[("vertex_indices", "i4", (k,))] + [(n, a.dtype.str) for n, a in props.items()])
    data["vertex_indices"] = faces
    for n, a in props.items():
        data[n] = a
    return PlyElement.describe(data, "face")


def _vertex_objects(v: np.ndarray, faces: np.ndarray, obj: np.ndarray) -> np.ndarray:
    out = np.zeros(len(v), dtype=np.int64)
    out[faces.ravel()] = np.repeat(obj, faces.shape[1])
    return out


# -- Matterport3D ------------------------------------------------------------------------
#: C lines are written in another order than OBJECTS and E ids differ from segment indices,
#: so that a loader that skips a link of the chain gets the wrong answer.
_MP_CATEGORIES = (("table", 5), ("chair", 3), ("couch", 10), ("wall", 1), ("floor", 2), ("partition#wall", 1))


def house_text(house_id: str) -> str:
    """A ``.house`` file (ASCII 1.1) for :data:`OBJECTS`."""
    lines = ["ASCII 1.1",
             f"H {house_id} house 0 0 0 {len(ROOMS)} {len(OBJECTS)} {len(OBJECTS)} {len(_MP_CATEGORIES)} "
             f"{len(ROOMS)} 0 1  0 0 0 0 0  -0.1 -0.1 -0.1 6.1 4.1 2.5  0 0 0 0 0",
             "L 0 2 -  3 2 1  -0.1 -0.1 -0.1 6.1 4.1 2.5  0 0 0 0 0"]
    for r, (x0, y0, x1, y1) in enumerate(ROOMS):
        lines.append(f"R {r} 0 0 0 {'lk'[r]}  {(x0 + x1) / 2} {(y0 + y1) / 2} 1.25  {x0} {y0} 0 {x1} {y1} 2.5  "
                     "2.5  0 0 0 0")
    for r, (x0, y0, x1, y1) in enumerate(ROOMS):
        lines.append(f"S {r} {r} 0 floor {(x0 + x1) / 2} {(y0 + y1) / 2} 0  0 0 1  {x0} {y0} 0 {x1} {y1} 0  "
                     "0 0 0 0 0")
    n = 0
    for r, (x0, y0, x1, y1) in enumerate(ROOMS):
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            lines.append(f"V {n} {r} 0  {x} {y} 0  0 0 1  0 0 0")
            n += 1
    for c, (name, mp) in enumerate(_MP_CATEGORIES):
        lines.append(f"C {c} {c + 100} {name} {mp} mpcat 0 0 0 0 0")
    names = [o.label.replace(" ", "#") for o in OBJECTS]
    cat_of = {name: c for c, (name, _) in enumerate(_MP_CATEGORIES)}
    for k, o in enumerate(OBJECTS):
        lines.append(f"O {k} {o.room} {cat_of[names[k]]}  1 1 1  1 0 0  0 1 0  0.5 0.5 0.5 0 0 0 0 0 0 0 0")
    for k in range(len(OBJECTS)):
        lines.append(f"E {k} {k} {1000 + 7 * k} 1.0  1 1 1  0 0 0 1 1 1  0 0 0 0 0")
    return "\n".join(lines) + "\n"


def write_matterport_raw(root: Path, house_id: str = "2azQ1b91cZZ") -> Path:
    seg = root / house_id / "house_segmentations"
    seg.mkdir(parents=True)
    v, tris, obj = triangles()
    faces = _face_element(tris, {"material_id": (1000 + 7 * obj).astype("i4"), "segment_id": obj.astype("i4"),
                                 "category_id": obj.astype("i4")})
    PlyData([_vertex_element(v, _vertex_objects(v, tris, obj)), faces], text=False).write(str(seg / f"{house_id}.ply"))
    (seg / f"{house_id}.house").write_text(house_text(house_id))
    return seg / f"{house_id}.ply"


def write_matterport_habitat(root: Path, house_id: str = "2azQ1b91cZZ") -> Path:

    d = root / house_id
    d.mkdir(parents=True)
    v, tris, obj = triangles()
    PlyData([_vertex_element(v, _vertex_objects(v, tris, obj)),
             _face_element(tris, {"object_id": obj.astype("i4")})]).write(str(d / f"{house_id}_semantic.ply"))
    (d / f"{house_id}.house").write_text(house_text(house_id))
    write_textured_glb(d / f"{house_id}.glb", y_up=False)
    return d / f"{house_id}_semantic.ply"


def write_textured_glb(path: Path, y_up: bool) -> Path:
    """The house as a textured GLB painted with each object's ``rgb`` (a 4x4-texel block per
    object), its quads split along the other diagonal than :func:`triangles` does, as the
    appearance meshes of HM3D and Habitat's Matterport3D are triangulated apart from the
    semantic ones."""
    import trimesh
    from PIL import Image

    v, q, obj = quads()
    tris = np.concatenate([q[:, [0, 1, 3]], q[:, [1, 2, 3]]])
    tri_obj = np.concatenate([obj, obj])
    img = np.zeros((16, 16, 3), dtype=np.uint8)
    uv = np.zeros((len(v), 2))
    vobj = _vertex_objects(v, tris, tri_obj)
    for k, o in enumerate(OBJECTS):
        r, c = divmod(k, 4)
        img[r * 4:(r + 1) * 4, c * 4:(c + 1) * 4] = o.rgb
        uv[vobj == k] = ((c * 4 + 2) / 16, 1.0 - (r * 4 + 2) / 16)
    material = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(img))
    mesh = trimesh.Trimesh(z_up_to_y_up(v) if y_up else v, tris, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv, material=material))
    mesh.export(str(path))
    return path


# -- Replica ------------------------------------------------------------------------------
REPLICA_CLASSES = {"floor": 5, "wall": 9, "partition wall": 9, "chair": 12, "couch": 30, "table": 40}


def write_replica(root: Path, name: str = "room_0") -> Path:
    d = root / name / "habitat"
    d.mkdir(parents=True)
    v, q, obj = quads()
    object_ids = obj + 3  # object ids 3.. ; 0..2 exist in id_to_label without faces
    PlyData([_vertex_element(v, _vertex_objects(v, q, obj)),
             _face_element(q, {"object_id": object_ids.astype("i4")})]).write(str(d / "mesh_semantic.ply"))
    classes = [{"id": 5, "name": "floor"}, {"id": 9, "name": "wall"}, {"id": 12, "name": "chair"},
               {"id": 30, "name": "couch"}, {"id": 40, "name": "table"}, {"id": 1, "name": "backpack"}]
    id_to_label = [1, -1, 1] + [REPLICA_CLASSES[o.label] for o in OBJECTS]
    objects = [{"id": i, "class_id": c, "class_name": next((x["name"] for x in classes if x["id"] == c), ""),
                "oriented_bbox": {}} for i, c in enumerate(id_to_label)]
    (d / "info_semantic.json").write_text(json.dumps({"classes": classes, "id_to_label": id_to_label,
                                                      "objects": objects}))
    return d / "mesh_semantic.ply"


# -- ScanNet ------------------------------------------------------------------------------
SCANNET_NYU40 = {"floor": 2, "wall": 1, "partition wall": 1, "chair": 5, "couch": 6, "table": 7}


def write_scannet(root: Path, scan: str = "scene0000_00", table: bool = True, labels_ply: bool = False) -> Path:
    d = root / "scans" / scan
    d.mkdir(parents=True)
    v, tris, obj = triangles()
    vobj = _vertex_objects(v, tris, obj)
    PlyData([_vertex_element(v, vobj, alpha=True), _face_element(tris, {})]).write(str(d / f"{scan}_vh_clean_2.ply"))
    seg_of_vertex = vobj * 10 + 3  # segment ids are not object ids
    (d / f"{scan}_vh_clean_2.0.010000.segs.json").write_text(json.dumps(
        {"params": {}, "sceneId": scan, "segIndices": seg_of_vertex.tolist()}))
    groups = [{"id": k, "objectId": k, "segments": [k * 10 + 3], "label": o.label} for k, o in enumerate(OBJECTS)]
    (d / f"{scan}.aggregation.json").write_text(json.dumps({"sceneId": scan, "segGroups": groups}))
    (d / f"{scan}.txt").write_text("axisAlignment = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n"
                                   "sceneType = Living room / Lounge\n")
    if table:
        rows = ["id\traw_category\tcategory\tcount\tnyu40id\teigen13id\tnyuClass\tnyu40class\teigen13class\t"
                "ModelNet40\tModelNet10\tShapeNetCore55\tsynsetoffset\twnsynsetid\twnsynsetkey\tmpcat40\tmpcat40index"]
        for k, (raw, mp) in enumerate((("floor", ("floor", 2)), ("wall", ("wall", 1)), ("partition wall", ("wall", 1)),
                                       ("chair", ("chair", 3)), ("couch", ("sofa", 10)), ("table", ("table", 5))), 1):
            rows.append(f"{k}\t{raw}\t{raw}\t1\t0\t0\t\t\t\t\t\t\t\t\t\t{mp[0]}\t{mp[1]}")
        (root / "scannetv2-labels.combined.tsv").write_text("\n".join(rows) + "\n")
    if labels_ply:
        nyu = np.asarray([SCANNET_NYU40[OBJECTS[k].label] for k in vobj], dtype="u2")
        nyu[:3] = 50  # above 40: unlabeled, outvoted here by the other vertices
        PlyData([_vertex_element(v, vobj, {"label": nyu}, alpha=True), _face_element(tris, {})]).write(
            str(d / f"{scan}_vh_clean_2.labels.ply"))
    return d / f"{scan}_vh_clean_2.ply"


# -- HM3D ---------------------------------------------------------------------------------
HM3D_NAMES = ("floor", "wall", "partition wall", "chair", "couch", "zorblax table")  # the last maps via 'table'
HM3D_COLOURS = ("9D7D2A", "3B1C7E", "00FF88", "D94C0A", "1F77B4", "FFFFFF")


def write_hm3d(root: Path, scene_id: str = "TEEsavR23oF", extra_unknown: bool = True, textured: bool = True) -> Path:
    """A ``.semantic.glb`` painted with instance colours (a 4x4-texel block per instance in an
    16x16 texture), its ``.semantic.txt`` (the last listed instance has a name of no category)
    and, when ``textured``, the appearance mesh ``<id>.glb``."""
    import trimesh
    from PIL import Image

    d = root / f"00800-{scene_id}"
    d.mkdir(parents=True)
    v, tris, obj = triangles()
    img = np.zeros((16, 16, 3), dtype=np.uint8)
    uv = np.zeros((len(v), 2))
    vobj = _vertex_objects(v, tris, obj)
    for k, hexcol in enumerate(HM3D_COLOURS):
        r, c = divmod(k, 4)
        img[r * 4:(r + 1) * 4, c * 4:(c + 1) * 4] = [int(hexcol[i:i + 2], 16) for i in (0, 2, 4)]
        # trimesh's UV origin is the bottom left: row r from the top is v in [1 - (r + 1) / 4, 1 - r / 4]
        uv[vobj == k] = ((c * 4 + 2) / 16, 1.0 - (r * 4 + 2) / 16)
    material = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(img))
    mesh = trimesh.Trimesh(z_up_to_y_up(v), tris, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv, material=material))
    mesh.export(str(d / f"{scene_id}.semantic.glb"))
    lines = ["HM3D Semantic Annotations"]
    for k, (name, hexcol) in enumerate(zip(HM3D_NAMES, HM3D_COLOURS)):
        lines.append(f'{k + 1},{hexcol},"{name}",{OBJECTS[k].room}')
    if extra_unknown:
        lines.append('7,ABCDEF,"blorpt",1')  # listed, but no face has its colour
    (d / f"{scene_id}.semantic.txt").write_text("\n".join(lines) + "\n")
    if textured:
        write_textured_glb(d / f"{scene_id}.glb", y_up=True)
    return d / f"{scene_id}.semantic.glb"


# -- generic meshes -----------------------------------------------------------------------
MESH_NAMES = ("Floor", "Wall.001", "Wall.002", "Chair", "Couch", "Table_2")


def write_obj(path: Path) -> Path:
    v, tris, obj = triangles()
    vy = z_up_to_y_up(v)
    lines = ["# two rooms", "mtllib rooms.mtl"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vy]
    for k, name in enumerate(MESH_NAMES):
        lines += [f"o {name}", "usemtl shared"]  # one material for all: trimesh would merge them
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in tris[obj == k]]
    path.write_text("\n".join(lines) + "\n")
    (path.parent / "rooms.mtl").write_text("newmtl shared\nKd 0.6 0.6 0.55\n")
    return path


def write_glb(path: Path) -> Path:
    import trimesh

    v, tris, obj = triangles()
    scene = trimesh.Scene()
    for k, name in enumerate(MESH_NAMES):
        used = np.unique(tris[obj == k])
        remap = np.full(len(v), -1)
        remap[used] = np.arange(len(used))
        mesh = trimesh.Trimesh(z_up_to_y_up(v[used]), remap[tris[obj == k]], process=False)
        mesh.visual.face_colors = [*OBJECTS[k].rgb, 255]
        scene.add_geometry(mesh, node_name=name, geom_name=f"mesh{k}")
    scene.export(str(path))
    return path
