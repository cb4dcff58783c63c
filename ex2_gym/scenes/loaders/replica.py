"""Replica (Straub et al., 2019) scenes in their Habitat form.

``<scene>/habitat/mesh_semantic.ply`` holds quads with a face ``object_id`` (and vertex colours);
``<scene>/habitat/info_semantic.json`` holds ``classes`` (``[{"id", "name"}]``), ``id_to_label``
(object id -> class id, -1 or a missing class = unlabeled) and ``objects``. Each quad is split
into two triangles that carry its object. Z-up metres (pass ``up="y"`` for a Y-up copy).
There are no rooms in Replica's annotation; instances carry room -1.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ex2_gym.scenes.labels import LabelMap
from ex2_gym.scenes.loaders.common import (
    LabelledMesh,
    LoadReport,
    RawInstance,
    SceneLoadError,
    assemble_scene,
    read_ply,
    require,
    triangulate_polygons,
    vertex_rgb,
    y_up_to_z_up,
)
from ex2_gym.scenes.scene import Scene


def read_info_semantic(path: Path, labels: LabelMap) -> list[RawInstance]:
    """The object table (index = object id) of an ``info_semantic.json``."""
    require(path, "companion info_semantic.json", "habitat/info_semantic.json beside mesh_semantic.ply")
    try:
        doc = json.loads(path.read_text())
        classes = {int(c["id"]): str(c["name"]) for c in doc["classes"]}
        id_to_label = [int(v) for v in doc["id_to_label"]]
    except json.JSONDecodeError as exc:
        raise SceneLoadError(f"{path}: not valid JSON ({exc})") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise SceneLoadError(f"{path}: malformed ({type(exc).__name__}: {exc}); expected 'classes' "
                             "[{id, name}] and 'id_to_label' [class id per object id]") from None
    out = []
    for cls in id_to_label:
        name = classes.get(cls, "unlabeled") if cls >= 0 else "unlabeled"
        out.append(RawInstance(labels.category(name), name))
    return out


def load_replica(path: Path, *, labels: LabelMap | None = None, up: str = "z",
                 floor_z: float | None = None) -> tuple[Scene, LoadReport]:
    """Load ``.../habitat/mesh_semantic.ply`` and the ``info_semantic.json`` beside it."""
    labels = labels or LabelMap()
    info = path.with_name("info_semantic.json")
    objects = read_info_semantic(info, labels)
    ply = read_ply(path, face_properties=("object_id",))
    tris, src = triangulate_polygons(ply.polygons)
    obj = ply.face["object_id"][src]
    if len(obj) and obj.max() >= len(objects):
        raise SceneLoadError(f"{path}: face object_id {int(obj.max())} out of range; {info.name} maps object "
                             f"ids 0..{len(objects) - 1} (id_to_label)")
    face_instance = np.where(obj >= 0, obj + 1, 0)
    vc = vertex_rgb(ply)
    report = LoadReport("replica", files=[str(path), str(info)], misc_labels=labels.misc,
                        unlabeled_faces=int((face_instance == 0).sum()))
    vertices = y_up_to_z_up(ply.vertices) if up == "y" else ply.vertices
    name = path.parent.parent.name if path.parent.name == "habitat" else path.parent.name
    mesh = LabelledMesh(vertices, tris, face_instance, objects,
                        face_rgb=vc[tris].mean(axis=1) if vc is not None else None)
    return assemble_scene(mesh, name=name, source="replica", where=str(path), floor_z=floor_z), report
