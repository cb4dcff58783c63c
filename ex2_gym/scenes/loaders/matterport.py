"""Matterport3D (Chang et al., 3DV 2017) houses, in the two layouts users have.

- **Raw release**: ``<id>/house_segmentations/<id>.ply`` with face properties ``material_id``,
  ``segment_id``, ``category_id`` and vertex colours, beside ``<id>.house``. A face's object is
  found through ``material_id`` -> the ``E`` line whose ``id`` equals it -> that line's
  ``object_index`` (``O`` line) -> the object's ``category_index`` (``C`` line) -> the ``C``
  line's ``mpcat40_index``. Faces whose ``material_id`` names no ``E`` line are void.
- **Habitat**: ``<id>_semantic.ply`` (face ``object_id`` = the ``.house`` object index) beside
  ``<id>.glb`` and ``<id>.house``. Geometry and labels come from the semantic PLY; each face
  takes the colour of the textured ``<id>.glb`` surface nearest to it
  (``ex2_gym.scenes.loaders.textures``), or a colour per category when the GLB is absent.

The ``.house`` file (``ASCII 1.1``; one record per line, fields separated by spaces, spaces in
names written ``#``) also gives the rooms: ``R`` lines (region index, level, a one-letter type
from :data:`REGION_TYPES`, bounding box) whose footprint is the polygon of their first ``S``
(surface) line's ``V`` vertices, or the box when a region has none. Both layouts are Z-up metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ex2_gym.scenes.labels import UNLABELED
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
from ex2_gym.scenes.loaders.textures import read_textured_parts, surface_colours
from ex2_gym.scenes.scene import Room, Scene
from ex2_gym.taxonomy import NUM_CATEGORIES

#: The ``R`` line's region label (Matterport3D's ``house_segmentations/README``).
REGION_TYPES: Final[dict[str, str]] = {
    "a": "bathroom", "b": "bedroom", "c": "closet", "d": "dining_room", "e": "entryway", "f": "family_room",
    "g": "garage", "h": "hallway", "i": "library", "j": "laundry_room", "k": "kitchen", "l": "living_room",
    "m": "meeting_room", "n": "lounge", "o": "office", "p": "porch", "r": "rec_room", "s": "stairs",
    "t": "toilet", "u": "utility_room", "v": "tv_room", "w": "gym", "x": "outdoor", "y": "balcony",
    "z": "other_room", "B": "bar", "C": "classroom", "D": "dining_booth", "S": "spa", "Z": "junk",
    "-": "unlabeled",
}


@dataclass
class House:
    """The records of a ``.house`` file that the loader uses."""

    rooms: list[Room]
    objects: list[RawInstance]  # by object index
    segment_object: dict[int, int]  # E line id -> object index


def parse_house(path: Path) -> House:
    """Parse a ``.house`` file; :class:`SceneLoadError` names the line and field that is wrong."""
    require(path, "Matterport3D .house file", "the <id>.house file from the house_segmentations release")
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError:
        raise SceneLoadError(f"{path}: not an ASCII .house file; expected the header 'ASCII 1.1'") from None
    if not lines or lines[0].strip() != "ASCII 1.1":
        raise SceneLoadError(f"{path}: wrong header {lines[0][:40] if lines else ''!r}; expected 'ASCII 1.1'")
    regions: dict[int, tuple[str, tuple[float, float, float, float]]] = {}
    surfaces: dict[int, int] = {}  # surface index -> region index
    surface_points: dict[int, list[tuple[float, float]]] = {}
    categories: dict[int, tuple[str, int]] = {}
    objects: dict[int, tuple[int, int]] = {}  # object -> (region, category index)
    segments: dict[int, int] = {}
    for n, line in enumerate(lines[1:], 2):
        t = line.split()
        if not t:
            continue
        try:
            if t[0] == "R":
                regions[int(t[1])] = (t[5], (float(t[9]), float(t[10]), float(t[12]), float(t[13])))
            elif t[0] == "S":
                surfaces[int(t[1])] = int(t[2])
            elif t[0] == "V":
                surface_points.setdefault(int(t[2]), []).append((float(t[4]), float(t[5])))
            elif t[0] == "C":
                mp = int(t[4])
                if not 0 <= mp < NUM_CATEGORIES:
                    raise SceneLoadError(f"{path}, line {n}: mpcat40_index {mp} out of range; expected "
                                         f"0..{NUM_CATEGORIES - 1}")
                categories[int(t[1])] = (t[3].replace("#", " "), mp)
            elif t[0] == "O":
                objects[int(t[1])] = (int(t[2]), int(t[3]))
            elif t[0] == "E":
                segments[int(t[3])] = int(t[2])
        except (IndexError, ValueError):
            raise SceneLoadError(f"{path}, line {n}: malformed {t[0]!r} record {line[:60]!r}; expected the "
                                 "fields of Matterport3D's .house format ASCII 1.1") from None
    if not objects:
        raise SceneLoadError(f"{path}: no 'O' (object) records; expected an annotated house")
    return _house(path, regions, surfaces, surface_points, categories, objects, segments)


def _house(path: Path, regions: dict[int, tuple[str, tuple[float, float, float, float]]], surfaces: dict[int, int],
           surface_points: dict[int, list[tuple[float, float]]], categories: dict[int, tuple[str, int]],
           objects: dict[int, tuple[int, int]], segments: dict[int, int]) -> House:
    """The house of a ``.house`` file's records: each object's category and region, each
    region's type and footprint (its floor surface's polygon, else its bounding box)."""
    n_obj = max(objects) + 1
    table = []
    for i in range(n_obj):
        region, cat = objects.get(i, (-1, -1))
        raw, mp = categories.get(cat, ("unlabeled", UNLABELED))
        table.append(RawInstance(mp, raw, region))
    rooms = []
    for rid in sorted(regions):
        label, (x0, y0, x1, y1) = regions[rid]
        pts = next((surface_points[s] for s in sorted(surfaces) if surfaces[s] == rid and
                    len(surface_points.get(s, ())) >= 3), None)
        footprint = tuple(pts) if pts else ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        rooms.append(Room(rid, REGION_TYPES.get(label, "unlabeled"), footprint))
    for seg, obj in segments.items():
        if not 0 <= obj < n_obj:
            raise SceneLoadError(f"{path}: segment {seg} names object {obj}; expected 0..{n_obj - 1}")
    return House(rooms, table, segments)


def load_matterport(path: Path, *, up: str = "z", floor_z: float | None = None) -> tuple[Scene, LoadReport]:
    """Load a house from its PLY (either layout, told apart by the face properties) and its
    ``.house`` file (beside the PLY, or in ``house_segmentations/``)."""
    habitat = path.name.endswith("_semantic.ply")
    house_id = path.name[: -len("_semantic.ply")] if habitat else path.stem
    house_path = path.with_name(f"{house_id}.house")
    require(house_path, "companion .house file",
            f"{house_path.name} beside {path.name} (Matterport3D's house_segmentations or Habitat's mp3d layout)")
    house = parse_house(house_path)
    report = LoadReport("matterport-habitat" if habitat else "matterport", files=[str(path), str(house_path)])
    if habitat:
        ply = read_ply(path, face_properties=("object_id",))
        tris, src = triangulate_polygons(ply.polygons)
        obj = ply.face["object_id"][src]
        if len(obj) and obj.max() >= len(house.objects):
            raise SceneLoadError(f"{path}: face object_id {int(obj.max())} out of range; {house_path.name} "
                                 f"has objects 0..{len(house.objects) - 1}")
        face_instance = np.where(obj >= 0, obj + 1, 0)
        glb = path.with_name(f"{house_id}.glb")
        rgb = None
        if glb.is_file():  # the appearance, in the same frame, triangulated differently
            rgb = surface_colours(ply.vertices[tris].mean(axis=1), read_textured_parts(glb, "Habitat's <id>.glb"))
            report.files.append(str(glb))
        else:
            report.notes.append(f"no {glb.name} beside the semantic mesh: surfaces get a colour per category")
    else:
        ply = read_ply(path, face_properties=("material_id", "segment_id", "category_id"))
        tris, src = triangulate_polygons(ply.polygons)
        mat = ply.face["material_id"][src]
        lookup = np.vectorize(lambda m: house.segment_object.get(int(m), -1) + 1, otypes=[np.int64])
        uniq, inv = np.unique(mat, return_inverse=True)
        face_instance = lookup(uniq)[inv] if len(uniq) else np.zeros(0, np.int64)
        vc = vertex_rgb(ply)
        rgb = vc[tris].mean(axis=1) if vc is not None else None
    report.unlabeled_faces = int((face_instance == 0).sum())
    vertices = y_up_to_z_up(ply.vertices) if up == "y" else ply.vertices
    mesh = LabelledMesh(vertices, tris, face_instance, house.objects, rooms=house.rooms, face_rgb=rgb)
    return assemble_scene(mesh, name=house_id, source=report.format, where=str(path), floor_z=floor_z), report
