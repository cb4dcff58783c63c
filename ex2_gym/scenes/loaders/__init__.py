"""Dataset loaders: a user's copy of a dataset, read as distributed, into the same ``Scene``.

=====================  ======================================================================
format                 what to point at (a file, or the folder holding it)
=====================  ======================================================================
``matterport``         ``<id>/house_segmentations/<id>.ply`` (+ ``<id>.house`` beside it)
``matterport-habitat`` ``<id>/<id>_semantic.ply`` (+ ``<id>.house``, ``<id>.glb`` if present)
``hm3d``               ``<id>.semantic.glb`` (+ ``<id>.semantic.txt``, ``<id>.glb`` if present)
``replica``            ``<scene>/habitat/mesh_semantic.ply`` (+ ``info_semantic.json``)
``scannet``            ``<scan>/<scan>_vh_clean_2.ply`` (+ segs, aggregation, optional labels)
``procthor``           a house ``.json``, or ProcTHOR-10K's ``.jsonl[.gz]`` with ``#<index>``
``obj`` / ``gltf``     an ``.obj``, ``.glb`` or ``.gltf`` file with named objects
=====================  ======================================================================

:func:`detect_format` recognises each by its file names; :func:`load_dataset_scene` loads a
scene, caching it under ``<cache>/scenes/datasets/`` keyed by the loader version, the options
and the size and modification time of every file read (so an edited file is reloaded; a
failed load caches nothing). :func:`find_scenes` lists the scenes below a folder, which is how
a collection (an HM3D split, a ScanNet ``scans/`` folder, a ProcTHOR ``.jsonl``) becomes a list
of scene names for the env and for episode sets.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from ex2_gym.scenes.labels import LabelMap, read_mapping
from ex2_gym.scenes.loaders.common import LOADER_VERSION, LoadReport, SceneLoadError
from ex2_gym.scenes.scene import Scene

__all__ = ["FORMATS", "LoadOptions", "LoadReport", "SceneLoadError", "detect_format", "find_scenes",
           "load_dataset_scene", "loose_files_hint"]

FORMATS: Final[tuple[str, ...]] = ("matterport", "matterport-habitat", "hm3d", "replica", "scannet", "procthor",
                                   "obj", "gltf")
_MESH_SUFFIXES: Final[tuple[str, ...]] = (".obj", ".glb", ".gltf")


@dataclass(frozen=True)
class LoadOptions:
    """Options of a load (all optional): a label ``mapping`` file (raw name -> mpcat40),
    the ``up`` axis (``"y"`` or ``"z"``) of formats without a fixed one, a ``floor_z`` to
    override floor detection, ProcTHOR's asset database ``assets`` and ScanNet's
    ``label_table``."""

    mapping: str | None = None
    up: str | None = None
    floor_z: float | None = None
    assets: str | None = None
    label_table: str | None = None

    def __post_init__(self) -> None:
        if self.up not in (None, "y", "z"):
            raise ValueError(f"up={self.up!r}: expected 'y' or 'z'")
        if self.floor_z is not None and (isinstance(self.floor_z, bool) or not isinstance(self.floor_z, (int, float))
                                         or not math.isfinite(self.floor_z) or abs(self.floor_z) > 1e4):
            raise ValueError(f"floor_z={self.floor_z!r}: expected a finite floor height in metres (within 10 km of "
                             "the origin), or leave it out to detect the floor")


def _split_index(spec: str) -> tuple[Path, int | None]:
    """``"houses.jsonl.gz#12"`` -> (path, 12)."""
    if "#" in spec:
        head, _, tail = spec.rpartition("#")
        if tail.isdigit():
            return Path(head), int(tail)
    return Path(spec), None


def _format_of_file(path: Path) -> str | None:
    name = path.name
    low = name.lower()
    if low.endswith(".semantic.glb"):
        return "hm3d"
    if low.endswith("_semantic.ply") and not low == "mesh_semantic.ply":
        return "matterport-habitat"
    if low == "mesh_semantic.ply":
        return "replica"
    if low.endswith("_vh_clean_2.ply"):
        return "scannet"
    if low.endswith(".ply") and path.parent.name == "house_segmentations":
        return "matterport"
    if low.endswith((".json", ".jsonl", ".jsonl.gz")):
        return "procthor"
    if low.endswith(".obj"):
        return "obj"
    if low.endswith((".glb", ".gltf")):
        return "gltf"
    return None


def _main_files(folder: Path) -> list[tuple[str, Path]]:
    """The scene files directly in ``folder`` (and its ``habitat/`` or ``house_segmentations/``)."""
    found: list[tuple[str, Path]] = []
    for sub in ("house_segmentations", "habitat"):
        if (folder / sub).is_dir():
            found += [(f, p) for p in sorted((folder / sub).iterdir())
                      if (f := _format_of_file(p)) in ("matterport", "replica")]
    for p in sorted(folder.iterdir()) if folder.is_dir() else ():
        f = _format_of_file(p)
        if f in ("hm3d", "matterport-habitat", "replica", "scannet"):
            found.append((f, p))
    return found


def detect_format(spec: str | os.PathLike[str], format: str | None = None) -> tuple[str, Path, int | None]:
    """``(format, the scene's main file, house index or None)`` of a file or a one-scene folder.

    Raises :class:`SceneLoadError` naming the path and what is recognised."""
    path, index = _split_index(os.fspath(spec))
    if format is not None and format not in FORMATS:
        raise SceneLoadError(f"format={format!r}: unknown; expected one of {', '.join(FORMATS)}")
    if not path.exists():
        raise SceneLoadError(f"{path}: no such file or folder")
    if path.is_file() and path.suffix == ".house":
        sid = path.stem
        for cand, fmt in ((path.parent / f"{sid}.ply", "matterport"), (path.parent / f"{sid}_semantic.ply",
                                                                        "matterport-habitat")):
            if cand.is_file() and (fmt == "matterport-habitat" or path.parent.name == "house_segmentations"
                                   or format == "matterport"):
                return fmt, cand, None
        raise SceneLoadError(f"{path}: missing the mesh of this house; expected {sid}.ply (raw "
                             f"house_segmentations) or {sid}_semantic.ply (Habitat) beside it")
    if path.is_file() and path.name.endswith(".semantic.txt"):
        return "hm3d", path.with_name(path.name[: -len(".txt")] + ".glb"), None
    if path.is_file():
        kind = format or _format_of_file(path)
        if kind is None:
            raise SceneLoadError(f"{path}: unrecognised scene file; expected one of the formats "
                                 f"{', '.join(FORMATS)} (see ex2_gym.scenes.loaders) or pass format=")
        if kind == "matterport" and path.parent.name != "house_segmentations" and format is None:
            raise SceneLoadError(f"{path}: pass format='matterport' for a house PLY outside house_segmentations/")
        return kind, path, index
    found = [(f, p) for f, p in _main_files(path) if format in (None, f)]
    if len(found) == 1:
        return found[0][0], found[0][1], None
    if not found:
        raise SceneLoadError(f"{path}: no scene found in this folder; expected the files of one of "
                             f"{', '.join(FORMATS)} (see ex2_gym.scenes.loaders).{loose_files_hint(path)}")
    raise SceneLoadError(f"{path}: holds {len(found)} scenes ({', '.join(p.name for _, p in found[:4])}...); "
                         "name one, or use find_scenes() / pass the folder as a collection")


def loose_files_hint(root: str | os.PathLike[str], limit: int = 10_000) -> str:
    """What to do about a folder in which :func:`find_scenes` found nothing: the loose OBJ, glTF
    and JSON files below it (scenes only once their format is named), e.g. ``" It holds 4
    .glb/.gltf file(s) (a.glb, b.glb, c.glb, ...), which are read as scenes only when their
    format is named: pass --format gltf (format='gltf' in Python)."``, for the format with the
    most files; ``""`` when there are none. Looks at ``limit`` files at most."""
    by_format: dict[str, list[str]] = {}
    seen = 0
    for _folder, dirs, files in os.walk(root):
        dirs.sort()
        for name in sorted(files):
            seen += 1
            fmt = _format_of_file(Path(name))
            if fmt in ("obj", "gltf", "procthor"):
                by_format.setdefault(fmt, []).append(name)
        if seen >= limit:
            break
    if not by_format:
        return ""
    fmt, names = max(by_format.items(), key=lambda kv: len(kv[1]))
    kinds = {"obj": ".obj", "gltf": ".glb/.gltf", "procthor": ".json"}[fmt]
    listed = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
    return (f" It holds {len(names)} {kinds} file(s) ({listed}), which are read as scenes only when their format is "
            f"named: pass --format {fmt} (format={fmt!r} in Python).")


def find_scenes(root: str | os.PathLike[str], format: str | None = None) -> list[str]:
    """Every scene below ``root`` (recursively), as names :func:`load_dataset_scene` accepts;
    a ProcTHOR ``.jsonl[.gz]`` expands to ``<file>#<index>`` per house. Loose OBJ, glTF and
    ProcTHOR JSON files are listed only when ``format`` names theirs (any ``.json`` or ``.glb``
    could be one)."""
    root = Path(root)
    if root.is_file():
        fmt, main, index = detect_format(root, format)
        if fmt == "procthor" and index is None and ".jsonl" in root.name:
            from ex2_gym.scenes.loaders.procthor import read_houses

            return [f"{root}#{k}" for k in range(len(read_houses(root)))]
        return [os.fspath(root)]
    out: list[str] = []
    for folder, dirs, _files in os.walk(root):
        dirs.sort()
        for fmt, p in _main_files(Path(folder)):
            if format in (None, fmt) and os.fspath(p) not in out:
                out.append(os.fspath(p))
        for name in sorted(_files):
            p = Path(folder) / name
            kind = _format_of_file(p)
            if kind in ("obj", "gltf", "procthor") and format == kind:
                out.extend(find_scenes(p, kind))
    return out


def _stat(path: Path) -> list[Any]:
    try:
        st = path.stat()
        return [os.fspath(path.resolve()), st.st_size, st.st_mtime_ns]
    except OSError:
        return [os.fspath(path), None, None]


def _companions(fmt: str, main: Path) -> list[Path]:
    n = main.name
    if fmt == "matterport":
        return [main.with_suffix(".house")]
    if fmt == "matterport-habitat":
        return [main.with_name(n[: -len("_semantic.ply")] + s) for s in (".house", ".glb")]
    if fmt == "hm3d":
        return [main.with_name(n[: -len(".semantic.glb")] + s) for s in (".semantic.txt", ".glb")]
    if fmt == "replica":
        return [main.with_name("info_semantic.json")]
    if fmt == "scannet":
        scan = n[: -len("_vh_clean_2.ply")]
        return [main.with_name(f"{scan}{s}") for s in ("_vh_clean_2.0.010000.segs.json", ".aggregation.json",
                                                        "_vh_clean.aggregation.json", "_vh_clean_2.labels.ply",
                                                        ".txt")] + [
            d / "scannetv2-labels.combined.tsv" for d in (main.parent, main.parent.parent, main.parent.parent.parent)]
    if fmt == "obj":
        return [main.with_suffix(".mtl")]
    return []


def _cache_paths(fmt: str, main: Path, index: int | None, options: LoadOptions) -> tuple[Path, Path]:
    from ex2_gym.scenes import cache_dir

    files = [main, *_companions(fmt, main)]
    for extra in (options.mapping, options.assets, options.label_table):
        if extra:
            files.append(Path(extra))
    key = json.dumps({"loader": LOADER_VERSION, "format": fmt, "index": index, "up": options.up,
                      "floor_z": options.floor_z, "files": [_stat(p) for p in files]}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    stem = main.name.split(".")[0] + (f"-{index}" if index is not None else "")
    base = cache_dir() / "scenes" / f"datasets-v{LOADER_VERSION}" / f"{fmt}-{stem}-{digest}"
    return base.with_suffix(".ex2scene"), base.with_suffix(".report.json")


def load_dataset_scene(spec: str | os.PathLike[str], format: str | None = None,
                       options: LoadOptions = LoadOptions(), *, cache: bool = True) -> tuple[Scene, LoadReport]:
    """Load one dataset scene (file, one-scene folder, or ``houses.jsonl#k``) with its report."""
    fmt, main, index = detect_format(spec, format)
    scene_path, report_path = _cache_paths(fmt, main, index, options)
    if cache and scene_path.is_file() and report_path.is_file():
        try:
            return Scene.load(scene_path), LoadReport.from_json(json.loads(report_path.read_text()))
        except (SceneLoadError, ValueError, KeyError, OSError):
            pass  # a damaged cache entry is rebuilt below
    scene, report = _load(fmt, main, index, options)
    if cache:
        scene.save(scene_path)
        tmp = report_path.with_name(report_path.name + f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(report.to_json(), indent=1, sort_keys=True))
        os.replace(tmp, report_path)
    return scene, report


def _load(fmt: str, main: Path, index: int | None, options: LoadOptions) -> tuple[Scene, LoadReport]:
    try:
        labels = LabelMap(read_mapping(options.mapping) if options.mapping else None)
    except ValueError as exc:
        raise SceneLoadError(str(exc)) from None
    up, floor_z = options.up, options.floor_z
    if fmt in ("matterport", "matterport-habitat"):
        from ex2_gym.scenes.loaders.matterport import load_matterport

        return load_matterport(main, up=up or "z", floor_z=floor_z)
    if fmt == "hm3d":
        from ex2_gym.scenes.loaders.hm3d import load_hm3d

        return load_hm3d(main, labels=labels, floor_z=floor_z)
    if fmt == "replica":
        from ex2_gym.scenes.loaders.replica import load_replica

        return load_replica(main, labels=labels, up=up or "z", floor_z=floor_z)
    if fmt == "scannet":
        from ex2_gym.scenes.loaders.scannet import load_scannet

        return load_scannet(main, labels=labels, floor_z=floor_z,
                            label_table=Path(options.label_table) if options.label_table else None)
    if fmt == "procthor":
        from ex2_gym.scenes.loaders.procthor import load_procthor, read_houses

        houses = read_houses(main)
        if index is None and len(houses) != 1:
            raise SceneLoadError(f"{main}: holds {len(houses)} houses; name one as '{main}#<index>'")
        k = index or 0
        if not 0 <= k < len(houses):
            raise SceneLoadError(f"{main}#{k}: house index out of range; the file holds houses 0..{len(houses) - 1}")
        name = main.name.split(".")[0] + (f"#{k}" if index is not None else "")
        return load_procthor(main, house=houses[k], name=name, labels=labels,
                             assets=Path(options.assets) if options.assets else None)
    from ex2_gym.scenes.loaders.meshfile import load_mesh_file

    return load_mesh_file(main, labels=labels, up=up, floor_z=floor_z)
