"""HM3D-Semantics v0.2 (Yadav et al., CVPR 2023) scenes.

``<id>.semantic.glb`` is a textured mesh whose texture is painted with one flat colour per
object instance; ``<id>.semantic.txt`` lists the instances: a header line
``HM3D Semantic Annotations``, then one CSV line per instance, ``id,HEX,"name",region``
(``HEX`` = the instance colour as 6 hex digits, ``region`` = room index). Each triangle's
instance is the colour of the texel nearest to the centroid of its UV triangle (OpenGL's
nearest-texel rule, so flat-painted faces read their exact colour); a colour that no line
lists makes the face void, counted in the report. Raw names map to mpcat40 through HM3D's own
category table (:data:`CATEGORY_TABLE`, habitat-sim's ``hm3dsem_category_mappings.tsv``, MIT;
it maps the annotators' typos such as ``chiar``), after a user's mapping and before the rules of
``ex2_gym.scenes.labels``; names that fall through to ``misc`` are counted in the report.

glTF is Y-up, so vertices are rotated to Z up. HM3D names regions but gives them no type or
outline: each region becomes a room of type ``region`` whose footprint is the bounding box of
its instances' faces. The semantic mesh carries no appearance: when the textured ``<id>.glb``
lies beside it (HM3D's ``glb`` and ``semantic-annots`` archives extracted into one folder),
each face takes the colour of the textured surface nearest to it
(``ex2_gym.scenes.loaders.textures``); otherwise a colour per category.
"""

from __future__ import annotations

import csv
import re
from functools import lru_cache
from pathlib import Path
from typing import Final

import numpy as np

from ex2_gym.scenes.labels import LabelMap
from ex2_gym.scenes.loaders.common import (
    LabelledMesh,
    LoadReport,
    RawInstance,
    SceneLoadError,
    assemble_scene,
    require,
    y_up_to_z_up,
)
from ex2_gym.scenes.loaders.textures import face_texels, merge_parts, read_textured_parts, surface_colours
from ex2_gym.scenes.scene import Room, Scene

HEADER = "HM3D Semantic Annotations"
#: HM3D-Semantics' raw name -> mpcat40 table, shipped with its licence (``hm3d_data/README.md``).
CATEGORY_TABLE: Final[Path] = Path(__file__).with_name("hm3d_data") / "hm3dsem_category_mappings.tsv"


@lru_cache(maxsize=1)
def category_table() -> dict[str, str]:
    """``raw_category -> mpcat40 name`` from :data:`CATEGORY_TABLE` (rows whose mpcat40 name is not
    one are left to the rules)."""
    from ex2_gym.taxonomy import CATEGORY_INDEX

    with CATEGORY_TABLE.open(newline="", encoding="utf-8") as fh:
        return {row["raw_category"]: row["mpcat40"].strip() for row in csv.DictReader(fh, delimiter="\t")
                if row.get("raw_category") and (row.get("mpcat40") or "").strip() in CATEGORY_INDEX}
_HEX = re.compile(r"^[0-9A-Fa-f]{6}$")


def parse_semantic_txt(path: Path, labels: LabelMap) -> tuple[dict[int, int], list[RawInstance]]:
    """``(colour as 0xRRGGBB -> index into the table, table)`` of an HM3D ``.semantic.txt``."""
    require(path, "companion .semantic.txt", f"{path.name} beside the .semantic.glb (HM3D-Semantics v0.2)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SceneLoadError(f"{path}: not UTF-8 text; expected HM3D's semantic annotation file") from None
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise SceneLoadError(f"{path}: wrong header {lines[0][:40] if lines else ''!r}; expected {HEADER!r}")
    colours: dict[int, int] = {}
    table: list[RawInstance] = []
    for n, row in enumerate(csv.reader(lines[1:]), 2):
        if not row:
            continue
        if len(row) != 4 or not _HEX.match(row[1].strip()):
            raise SceneLoadError(f"{path}, line {n}: {','.join(row)[:60]!r}; expected id,HEX,\"name\",region")
        try:
            region = int(row[3])
            int(row[0])
        except ValueError:
            raise SceneLoadError(f"{path}, line {n}: id and region must be integers, got {row[0]!r}, "
                                 f"{row[3]!r}") from None
        colour = int(row[1].strip(), 16)
        if colour in colours:
            raise SceneLoadError(f"{path}, line {n}: colour {row[1]} is used by two instances")
        colours[colour] = len(table)
        table.append(RawInstance(labels.category(row[2]), row[2], region))
    return colours, table


def load_hm3d(path: Path, *, labels: LabelMap | None = None, floor_z: float | None = None
              ) -> tuple[Scene, LoadReport]:
    """Load ``<id>.semantic.glb`` and the ``<id>.semantic.txt`` beside it."""
    labels = (labels or LabelMap()).with_table(category_table())
    scene_id = path.name[: -len(".semantic.glb")]
    txt = path.with_name(f"{scene_id}.semantic.txt")
    colours, table = parse_semantic_txt(txt, labels)
    parts = read_textured_parts(path, "HM3D's <id>.semantic.glb")
    inst = []
    untextured = 0
    for part in parts:
        px = face_texels(part)
        if px is None:
            untextured += len(part.faces)
            inst.append(np.zeros(len(part.faces), dtype=np.int64))
            continue
        keys = (px[:, 0].astype(np.int64) << 16) | (px[:, 1].astype(np.int64) << 8) | px[:, 2]
        uniq, inv = np.unique(keys, return_inverse=True)
        inst.append(np.asarray([colours.get(int(k), -1) + 1 for k in uniq], dtype=np.int64)[inv])
    raw_vertices, tris, _ = merge_parts(parts)
    face_instance = np.concatenate(inst)
    report = LoadReport("hm3d", files=[str(path), str(txt)], misc_labels=labels.misc,
                        unlabeled_faces=int((face_instance == 0).sum()))
    if untextured:
        report.notes.append(f"{untextured} faces have no texture and are void")
    rgb = None
    textured = path.with_name(f"{scene_id}.glb")
    if textured.is_file():
        rgb = surface_colours(raw_vertices[tris].mean(axis=1), read_textured_parts(textured, "HM3D's <id>.glb"))
        report.files.append(str(textured))
    else:
        report.notes.append(f"no {textured.name} beside the semantic mesh: surfaces get a colour per category")
    vertices = y_up_to_z_up(raw_vertices)
    rooms = []
    regions = sorted({t.room for t in table if t.room >= 0})
    tri_xy = vertices[tris][:, :, :2]
    for r in regions:
        members = [i + 1 for i, t in enumerate(table) if t.room == r]
        sel = np.isin(face_instance, members)
        if not sel.any():
            continue
        lo, hi = tri_xy[sel].reshape(-1, 2).min(axis=0), tri_xy[sel].reshape(-1, 2).max(axis=0)
        rooms.append(Room(r, "region", ((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1]))))
    mesh = LabelledMesh(vertices, tris, face_instance, table, rooms=rooms, face_rgb=rgb)
    return assemble_scene(mesh, name=scene_id, source="hm3d", where=str(path), floor_z=floor_z), report
