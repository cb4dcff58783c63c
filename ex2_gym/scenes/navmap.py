"""Build a scene's navigable map from its mesh by vertical raycasting.

For every grid cell two rays are cast straight down from above the floor: one from the body's
height, one from the camera's height. Faces are wound outwards (``ex2_gym.scenes.geometry``),
so a ray that first meets a face from behind started inside a solid. A cell is

- *interior* when the body ray meets anything (there is a floor or furniture below);
- *free* when the body ray meets a floor, front-facing, within ``step_height`` of the floor
  level: the column the body occupies is empty;
- an *occluder* when the camera ray starts inside a solid (a wall, a wardrobe) or meets
  nothing: such cells hide what lies behind them at eye level.

The method works on any mesh with outward normals: procedural houses and loaded datasets alike.
"""

from __future__ import annotations

import numpy as np

from ex2_gym._open3d import import_open3d
from ex2_gym.scenes.scene import NavigableMap

DEFAULT_CELL = 0.025  # m; Habitat's navmesh cell is 0.05, half of it keeps 4 cm jambs visible
STEP_HEIGHT = 0.10  # m; bumps lower than this do not block the body


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals ``(F, 3) float32`` of counter-clockwise triangles."""
    v = vertices.astype(np.float64)
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.maximum(norm, 1e-12)).astype(np.float32)


def build_navmap(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    cell: float = DEFAULT_CELL,
    floor_z: float = 0.0,
    body_radius: float = 0.18,
    body_height: float = 1.5,
    camera_height: float = 1.25,
    step_height: float = STEP_HEIGHT,
) -> NavigableMap:
    """Rasterise the navigable map of a mesh (see the module docstring)."""
    o3d = import_open3d()
    lo = vertices[:, :2].min(axis=0) - 2 * cell
    hi = vertices[:, :2].max(axis=0) + 2 * cell
    cols, rows = (np.ceil((hi - lo) / cell)).astype(int)
    xs = lo[0] + (np.arange(cols) + 0.5) * cell
    ys = lo[1] + (np.arange(rows) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys)
    n = gx.size
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    normals_z = face_normals(vertices, faces)[:, 2]

    def cast_down(z0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rays = np.zeros((n, 6), dtype=np.float32)
        rays[:, 0], rays[:, 1], rays[:, 2] = gx.ravel(), gy.ravel(), z0
        rays[:, 5] = -1.0
        out = scene.cast_rays(o3d.core.Tensor(rays))
        t = out["t_hit"].numpy()
        hit = np.isfinite(t)
        prim = out["primitive_ids"].numpy().astype(np.int64)
        nz = np.where(hit, normals_z[np.where(hit, prim, 0)], 0.0)
        return hit, z0 - np.where(hit, t, 0.0), nz

    hit_b, z_b, nz_b = cast_down(floor_z + body_height)
    free = hit_b & (nz_b > 0.5) & (z_b <= floor_z + step_height) & (z_b >= floor_z - step_height)
    hit_c, _, nz_c = cast_down(floor_z + camera_height)
    occluder = ~hit_c | (nz_c <= 0.0)
    shape = (rows, cols)
    return NavigableMap(
        origin=(float(lo[0]), float(lo[1])), cell=cell, floor_z=floor_z,
        body_radius=body_radius, body_height=body_height, camera_height=camera_height,
        interior=hit_b.reshape(shape), free=free.reshape(shape),
        occluder=occluder.reshape(shape),
    )
