"""Build a scene's navigable map from its mesh by raycasting, the way Recast voxelises.

A grid cell is blocked for the body when any surface lies in its column between
``floor_z + step_height`` and ``floor_z + body_height``. Two kinds of rays find them:

- *horizontal scan lines* along every grid row and column at heights spaced
  :data:`SCAN_STEP` apart through that band, listing all their crossings with the mesh: each
  crossing blocks its cell (walls, legs, panels: every non-horizontal surface);
- one *vertical ray* per cell, cast down from the body's height: a first hit above the step
  height (a table top, a bed) or on the back of a face (the ray started inside a solid) blocks
  the cell, and a hit at all marks the cell *interior* (there is a floor below).

Scan lines at camera height mark the *occluders*: cells with a surface at eye level, which
hide what lies behind them. Nothing here depends on solids being closed or faces not touching
(walls standing on the floor share its plane), so it applies to procedural houses and to
scanned datasets alike.
"""

from __future__ import annotations

import numpy as np

from ex2_gym._open3d import import_open3d
from ex2_gym.scenes.scene import NavigableMap

DEFAULT_CELL = 0.025  # m; Habitat's navmesh cell is 0.05, half of it keeps 4 cm jambs visible
STEP_HEIGHT = 0.10  # m; bumps lower than this do not block the body
SCAN_STEP = 0.1  # m between horizontal scan lines through the body's height band


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals ``(F, 3) float32`` of counter-clockwise triangles."""
    v = vertices.astype(np.float64)
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.maximum(norm, 1e-12)).astype(np.float32)


#: The largest floor extent (m, along x and along y) a navigable map is built for: 200 m is
#: far beyond any house, and its map at 2.5 cm cells is 8,000 x 8,000 cells (64 MB per layer).
MAX_EXTENT: float = 200.0


class SceneExtentError(ValueError):
    """A mesh too large (or with non-finite vertices) to build a navigable map for."""


def check_extent(vertices: np.ndarray, cell: float = DEFAULT_CELL) -> None:
    """Refuse, before anything is allocated, a mesh whose floor extent exceeds :data:`MAX_EXTENT`
    (or whose vertices are not finite): :class:`SceneExtentError` names the extent."""
    extent = vertices[:, :2].max(axis=0) - vertices[:, :2].min(axis=0) if len(vertices) else np.zeros(2)
    if not np.isfinite(extent).all() or (extent > MAX_EXTENT).any():
        raise SceneExtentError(
            f"the mesh spans {extent[0]:.4g} m x {extent[1]:.4g} m across the floor; its navigable map "
            f"({cell} m cells) is built only for scenes within {MAX_EXTENT:g} m x {MAX_EXTENT:g} m. Check the "
            "units (a scan in millimetres needs scaling by 0.001) and the up axis, or remove stray far vertices")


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
    two_sided: bool = False,
) -> NavigableMap:
    """Rasterise the navigable map of a mesh (see the module docstring). With ``two_sided``
    (dataset meshes, whose winding is not consistent), a surface within the step height of the
    floor is floor whichever way its faces point; otherwise (the procedural houses, wound
    consistently) a downward-facing hit is the inside of a solid and blocks the cell."""
    check_extent(vertices, cell)
    lo = vertices[:, :2].min(axis=0) - 2 * cell
    hi = vertices[:, :2].max(axis=0) + 2 * cell
    extent = hi - lo
    o3d = import_open3d()
    cols, rows = (np.ceil(extent / cell)).astype(int)
    xs = lo[0] + (np.arange(cols) + 0.5) * cell
    ys = lo[1] + (np.arange(rows) + 0.5) * cell
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    normals_z = face_normals(vertices, faces)[:, 2]
    shape = (rows, cols)

    # Vertical rays.
    gx, gy = np.meshgrid(xs, ys)
    rays = np.zeros((gx.size, 6), dtype=np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2] = gx.ravel(), gy.ravel(), floor_z + body_height
    rays[:, 5] = -1.0
    out = scene.cast_rays(o3d.core.Tensor(rays))
    t = out["t_hit"].numpy()
    interior = np.isfinite(t)
    prim = out["primitive_ids"].numpy().astype(np.int64)
    nz = np.where(interior, normals_z[np.where(interior, prim, 0)], 0.0)
    top = floor_z + body_height - np.where(interior, t, 0.0)
    blocked = interior & ((top > floor_z + step_height) | (~two_sided & (nz <= 0.0)))
    blocked = blocked.reshape(shape)
    interior = interior.reshape(shape)

    def scan(z: float) -> np.ndarray:
        """Cells crossed by a surface at height ``z`` (scan lines along rows and columns)."""
        hits = np.zeros(shape, dtype=bool)
        along_x = np.zeros((rows, 6), dtype=np.float32)
        along_x[:, 0], along_x[:, 1], along_x[:, 2], along_x[:, 3] = lo[0], ys, z, 1.0
        along_y = np.zeros((cols, 6), dtype=np.float32)
        along_y[:, 0], along_y[:, 1], along_y[:, 2], along_y[:, 4] = xs, lo[1], z, 1.0
        for lines, axis in ((along_x, 0), (along_y, 1)):
            res = scene.list_intersections(o3d.core.Tensor(lines))
            ids = res["ray_ids"].numpy().astype(np.int64)
            k = np.minimum((res["t_hit"].numpy() / cell).astype(np.int64), (cols, rows)[axis] - 1)
            if axis == 0:
                hits[ids, k] = True
            else:
                hits[k, ids] = True
        return hits

    n_scan = max(1, int(np.ceil((body_height - step_height) / SCAN_STEP)))
    for z in np.linspace(floor_z + step_height + 0.02, floor_z + body_height, n_scan):
        blocked |= scan(float(z))
    occluder = ~interior | scan(floor_z + camera_height)
    return NavigableMap(
        origin=(float(lo[0]), float(lo[1])), cell=cell, floor_z=floor_z,
        body_radius=body_radius, body_height=body_height, camera_height=camera_height,
        interior=interior, free=interior & ~blocked, occluder=occluder,
    )
