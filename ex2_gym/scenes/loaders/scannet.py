"""ScanNet v2 (Dai et al., CVPR 2017) scans.

A scan folder ``<scan>/`` holds ``<scan>_vh_clean_2.ply`` (vertex colours, triangles),
``<scan>_vh_clean_2.0.010000.segs.json`` (``segIndices``: a segment id per vertex) and
``<scan>.aggregation.json`` (``segGroups``: ``objectId``, ``label``, ``segments``). A vertex's
object is the group holding its segment; a triangle takes the object of the majority of its
vertices (of its first vertex when all three differ). The category of an object comes from,
in order:

1. ``scannetv2-labels.combined.tsv`` (its ``raw_category`` -> ``mpcat40index`` columns) when the
   user has it: in the scan folder, one of its two parents, or passed as ``label_table=``. The
   table is read as ScanNet distributes it: a row whose ``mpcat40index`` is empty or not a
   category (``furnace`` has none) takes its ``mpcat40`` name when that is one, else maps to
   ``misc``; a row whose index and name disagree (``coat rack``: index 3, chair, name
   shelving) takes the name. Each such row is listed in the load report's notes;
2. else ``<scan>_vh_clean_2.labels.ply`` (vertex ``label`` = NYU40 class; values 0 and above 40
   are unlabeled): the majority NYU40 class of the object's vertices, through :data:`NYU40_TO_MPCAT40`;
3. else the object's label through the name rules of ``ex2_gym.scenes.labels``.

The scan is one room; its type is ``sceneType`` from ``<scan>.txt`` when present. Z-up metres.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Final

import numpy as np

from ex2_gym.scenes.labels import LabelMap, normalise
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
)
from ex2_gym.scenes.scene import Room, Scene
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40, NUM_CATEGORIES

LABEL_TABLE: Final[str] = "scannetv2-labels.combined.tsv"

#: NYU40 class (1..40) -> mpcat40 name, following the NYU40 names.
NYU40_TO_MPCAT40: Final[tuple[str, ...]] = (
    "unlabeled", "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door", "window", "shelving",
    "picture", "counter", "blinds", "table", "shelving", "curtain", "chest_of_drawers", "cushion", "mirror",
    "floor", "clothes", "ceiling", "objects", "appliances", "tv_monitor", "objects", "towel", "curtain",
    "objects", "board_panel", "misc", "chest_of_drawers", "toilet", "sink", "lighting", "bathtub", "objects",
    "misc", "furniture", "objects",
)


def _read_json(path: Path, what: str) -> dict[str, Any]:
    require(path, what, f"{path.name} from the ScanNet v2 release")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise SceneLoadError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise SceneLoadError(f"{path}: expected a JSON object")
    return doc


def read_label_table(path: Path, notes: list[str] | None = None) -> dict[str, int]:
    """``raw_category`` (normalised) -> mpcat40 index from ``scannetv2-labels.combined.tsv``, as
    distributed (module docstring); a line per row that needed a decision goes to ``notes``."""
    try:
        with path.open(newline="", encoding="utf-8", errors="replace") as fh:
            reader = csv.DictReader(fh, delimiter="\t")
            fields = [f.strip() for f in reader.fieldnames or []]
            reader.fieldnames = fields
            if not {"raw_category", "mpcat40index"} <= set(fields):
                raise SceneLoadError(f"{path}: expected the columns 'raw_category' and 'mpcat40index' of ScanNet's "
                                     f"label table (got {fields}); pass scannetv2-labels.combined.tsv")
            rows = list(enumerate(reader, 2))
    except OSError as exc:
        raise SceneLoadError(f"{path}: cannot read the label table ({exc.strerror})") from None
    out: dict[str, int] = {}
    for n, row in rows:
        raw = normalise(row.get("raw_category") or "")
        if not raw:
            continue
        cell = (row.get("mpcat40index") or "").strip()
        name = (row.get("mpcat40") or "").strip()
        idx = int(cell) if cell.isdigit() and int(cell) < NUM_CATEGORIES else None
        by_name = CATEGORY_INDEX.get(name)
        if idx is None:
            idx = by_name if by_name is not None else CATEGORY_INDEX["misc"]
            why = f"mpcat40 {name!r}" if by_name is not None else "misc"
            if notes is not None:
                notes.append(f"{path.name}, line {n}: {raw!r} has mpcat40index {cell!r}, not a category: "
                             f"mapped to {why}")
        elif by_name is not None and by_name != idx:
            if notes is not None:
                notes.append(f"{path.name}, line {n}: {raw!r} has mpcat40index {idx} ({MPCAT40[idx]}) but "
                             f"mpcat40 {name!r}: mapped to {name!r}")
            idx = by_name
        out.setdefault(raw, idx)
    return out


def _find_label_table(folder: Path) -> Path | None:
    for d in (folder, folder.parent, folder.parent.parent):
        if (d / LABEL_TABLE).is_file():
            return d / LABEL_TABLE
    return None


def load_scannet(path: Path, *, labels: LabelMap | None = None, label_table: Path | None = None,
                 floor_z: float | None = None) -> tuple[Scene, LoadReport]:
    """Load a scan from its ``<scan>_vh_clean_2.ply`` and the files beside it."""
    labels = labels or LabelMap()
    scan = path.name[: -len("_vh_clean_2.ply")]
    folder = path.parent
    segs_path = folder / f"{scan}_vh_clean_2.0.010000.segs.json"
    agg_path = folder / f"{scan}.aggregation.json"
    if not agg_path.is_file() and (folder / f"{scan}_vh_clean.aggregation.json").is_file():
        agg_path = folder / f"{scan}_vh_clean.aggregation.json"
    segs = _read_json(segs_path, "companion segments file")
    agg = _read_json(agg_path, "companion aggregation file")
    ply = read_ply(path)
    tris, _ = triangulate_polygons(ply.polygons)
    n_vert = len(ply.vertices)
    try:
        seg_ids = np.asarray(segs["segIndices"], dtype=np.int64)
        groups = [(int(g["objectId"]), str(g["label"]), [int(s) for s in g["segments"]]) for g in agg["segGroups"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise SceneLoadError(f"{segs_path.name} / {agg_path.name}: malformed ({type(exc).__name__}: {exc}); "
                             "expected 'segIndices' and 'segGroups' [{objectId, label, segments}]") from None
    if seg_ids.shape != (n_vert,):
        raise SceneLoadError(f"{segs_path}: 'segIndices' has {seg_ids.size} entries for the {n_vert} vertices "
                             f"of {path.name}; expected one segment id per vertex")
    report = LoadReport("scannet", files=[str(path), str(segs_path), str(agg_path)])
    seg_object: dict[int, int] = {}
    for k, (_, _, seg_list) in enumerate(groups):
        for s in seg_list:
            seg_object.setdefault(s, k + 1)
    uniq, inv = np.unique(seg_ids, return_inverse=True)
    vert_obj = np.asarray([seg_object.get(int(s), 0) for s in uniq], dtype=np.int64)[inv]
    tri_obj = vert_obj[tris]
    a, b, c = tri_obj[:, 0], tri_obj[:, 1], tri_obj[:, 2]
    face_instance = np.where((b == c) & (a != b), b, a)

    table_path = label_table or _find_label_table(folder)
    table = read_label_table(table_path, report.notes) if table_path else None
    nyu = None
    labels_ply = folder / f"{scan}_vh_clean_2.labels.ply"
    if table is not None:
        report.files.append(str(table_path))
    elif labels_ply.is_file():
        lp = read_ply(labels_ply, vertex_properties=("label",))
        if "label" not in lp.vertex or len(lp.vertices) != n_vert:
            raise SceneLoadError(f"{labels_ply}: expected a vertex property 'label' for each of the {n_vert} "
                                 f"vertices of {path.name}")
        nyu = np.asarray(lp.vertex["label"], dtype=np.int64)
        nyu = np.where((nyu >= 1) & (nyu <= 40), nyu, 0)
        report.files.append(str(labels_ply))
    instances = []
    for k, (_, raw, _) in enumerate(groups):
        if table is not None and normalise(raw) in table:
            cat = table[normalise(raw)]
        elif nyu is not None:
            votes = np.bincount(nyu[vert_obj == k + 1], minlength=41)
            cat = CATEGORY_INDEX[NYU40_TO_MPCAT40[int(np.argmax(votes)) if votes.sum() else 0]]
        else:
            cat = labels.category(raw)
        instances.append(RawInstance(cat, raw, 0))
    report.misc_labels = labels.misc
    report.unlabeled_faces = int((face_instance == 0).sum())
    scene_type = "room"
    info = folder / f"{scan}.txt"
    if info.is_file():
        for line in info.read_text(errors="replace").splitlines():
            if line.startswith("sceneType"):
                scene_type = "_".join(normalise(line.split("=", 1)[-1]).split()) or "room"
    lo, hi = ply.vertices[:, :2].min(axis=0), ply.vertices[:, :2].max(axis=0)
    room = Room(0, scene_type, ((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])))
    vc = vertex_rgb(ply)
    mesh = LabelledMesh(ply.vertices, tris, face_instance, instances, rooms=[room],
                        face_rgb=vc[tris].mean(axis=1) if vc is not None else None)
    return assemble_scene(mesh, name=scan, source="scannet", where=str(path), floor_z=floor_z), report
