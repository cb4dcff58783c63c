"""Textured glTF meshes: their parts, nearest-texel sampling, and the colour of the textured
surface nearest to given points.

HM3D and Habitat's Matterport3D ship the labels and the appearance in two meshes of one scene
(``<id>.semantic.glb`` / ``<id>_semantic.ply`` and the textured ``<id>.glb``), triangulated
differently. :func:`surface_colours` transfers the appearance: for each labelled face centroid
it finds the closest point on the textured mesh (Open3D's ``compute_closest_points``), the
barycentric coordinates there interpolate the triangle's UVs, and the nearest texel gives the
colour. Both meshes must be in the same frame (they are, as distributed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ex2_gym.scenes.loaders.common import SceneLoadError, check_faces


@dataclass
class TexturedPart:
    """One mesh node of a glTF file, in the file's frame."""

    name: str
    vertices: np.ndarray  # (V, 3) float64, node transform applied
    faces: np.ndarray  # (F, 3) int64
    uv: np.ndarray | None  # (V, 2), trimesh's convention (origin bottom left)
    image: np.ndarray | None  # (H, W, 3) uint8 base-colour texture
    face_rgb: np.ndarray | None  # (F, 3) in [0, 1] when the part has colours but no texture
    lineage: tuple[str, ...] = ()  # node names from the scene root down to this node


def _texture(geometry: Any) -> np.ndarray | None:
    visual = getattr(geometry, "visual", None)
    material = getattr(visual, "material", None)
    image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
    if image is None or getattr(visual, "uv", None) is None:
        return None
    return np.asarray(image.convert("RGB"))


def _plain_rgb(geometry: Any, faces: np.ndarray) -> np.ndarray | None:
    try:
        visual = geometry.visual
        if visual.kind == "vertex":
            return np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3][faces].mean(axis=1) / 255.0
        if visual.kind == "face":
            return np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
        main = getattr(getattr(visual, "material", None), "main_color", None)
        if main is not None:
            return np.tile(np.asarray(main, dtype=np.float64)[:3] / 255.0, (len(faces), 1))
    except (AttributeError, ValueError, IndexError, TypeError):
        return None
    return None


def _check_gltf_files(path: Path) -> None:
    """A ``.gltf`` names its buffers and images by URI beside it: a missing one is an error that
    names it (trimesh would fail with a bare assertion)."""
    import json
    from urllib.parse import unquote

    if path.suffix.lower() != ".gltf":
        return
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return  # trimesh's own error names the file
    if not isinstance(doc, dict):
        return
    for kind in ("buffers", "images"):
        for k, item in enumerate(doc.get(kind) or []):
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:") and "://" not in uri:
                target = path.parent / unquote(uri)
                if not target.is_file():
                    raise SceneLoadError(f"{path}: {kind}[{k}] names the file {uri!r}, which is not at {target}; "
                                         "put it beside the .gltf (or load the .glb, which holds its buffers)")


def read_textured_parts(path: Path, what: str) -> list[TexturedPart]:
    """The mesh nodes of a glTF file with their textures; :class:`SceneLoadError` names ``what``
    was expected when the file cannot be read or holds no triangles."""
    import trimesh

    if not path.is_file():
        raise SceneLoadError(f"{path}: file not found; expected {what}")
    _check_gltf_files(path)
    try:
        tm: trimesh.Scene = trimesh.load(str(path), force="scene")  # type: ignore[assignment]  # a Scene, forced
    except Exception as exc:  # trimesh raises many types for a broken file
        raise SceneLoadError(f"{path}: cannot read the glTF file ({type(exc).__name__}: {exc}); "
                             f"expected {what}") from None
    parts = []
    parents = tm.graph.transforms.parents
    for node in tm.graph.nodes_geometry:
        transform, geom_name = tm.graph[node]
        geom = tm.geometry[geom_name]
        if len(getattr(geom, "faces", ())) == 0:
            continue
        faces = np.asarray(geom.faces, dtype=np.int64)
        check_faces(faces, len(geom.vertices), f"{path} (mesh {geom_name!r})")
        image = _texture(geom)
        uv = np.asarray(geom.visual.uv, dtype=np.float64) if image is not None else None
        vertices = trimesh.transform_points(np.asarray(geom.vertices, dtype=np.float64), transform)
        lineage = [node]
        while lineage[-1] in parents:
            lineage.append(parents[lineage[-1]])
        parts.append(TexturedPart(str(node), vertices, faces, uv, image,
                                  None if image is not None else _plain_rgb(geom, faces),
                                  tuple(str(n) for n in reversed(lineage))))
    if not parts:
        raise SceneLoadError(f"{path}: empty mesh (no triangles); expected {what}")
    return parts


def merge_parts(parts: list[TexturedPart]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All parts as one mesh: ``(vertices, faces, index of each face's part)``."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])
    owner = np.repeat(np.arange(len(parts)), [len(p.faces) for p in parts])
    return np.concatenate([p.vertices for p in parts]), faces, owner


def face_texels(part: TexturedPart) -> np.ndarray | None:
    """RGB ``uint8 (F, 3)`` of the texel nearest each face's UV centroid, or None untextured."""
    if part.image is None or part.uv is None:
        return None
    return texels(part.uv[part.faces].mean(axis=1), part.image)


def texels(uv: np.ndarray, image: np.ndarray) -> np.ndarray:
    """RGB ``uint8 (N, 3)`` of the texels nearest to UV points (trimesh's convention: origin at
    the bottom left; texel ``i`` covers ``[i, i + 1) / size``; UVs wrap)."""
    h, w = image.shape[:2]
    col = np.floor(uv[:, 0] * w).astype(np.int64) % w
    row = np.floor((1.0 - uv[:, 1]) * h).astype(np.int64) % h
    return image[row, col]


def surface_colours(points: np.ndarray, parts: list[TexturedPart]) -> np.ndarray:
    """RGB in [0, 1] of the textured surface nearest to each point (see the module docstring);
    NaN where the nearest part has neither texture nor colour."""
    from ex2_gym._open3d import import_open3d

    o3d = import_open3d()
    rc = o3d.t.geometry.RaycastingScene()
    for p in parts:
        rc.add_triangles(o3d.core.Tensor(p.vertices.astype(np.float32)),
                         o3d.core.Tensor(p.faces.astype(np.uint32)))
    out = rc.compute_closest_points(o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32)))
    geometry = out["geometry_ids"].numpy().astype(np.int64)
    tri = out["primitive_ids"].numpy().astype(np.int64)
    bary = out["primitive_uvs"].numpy().astype(np.float64)
    rgb = np.full((len(points), 3), np.nan)
    for g, p in enumerate(parts):
        sel = geometry == g
        if not sel.any():
            continue
        if p.image is not None and p.uv is not None:
            corners = p.uv[p.faces[tri[sel]]]  # (n, 3, 2)
            u, v = bary[sel, 0:1], bary[sel, 1:2]
            at = (1.0 - u - v) * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
            rgb[sel] = texels(at, p.image) / 255.0
        elif p.face_rgb is not None:
            rgb[sel] = p.face_rgb[tri[sel]]
    return rgb
