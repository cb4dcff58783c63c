"""A CPU RGB-D and semantic renderer on Open3D's ``RaycastingScene`` (Embree).

One ray per pixel from a pinhole camera. Ray directions are built with a forward component of
exactly 1, so the ray parameter of a hit *is* the planar z-depth (not the ray length), with no
per-pixel normalisation. Colour is shaded at the hit point:

    colour = base · texture(u, v) · (k_a + k_d · max(0, n·L) + k_v · |n·v|)

with ``texture`` the material's procedural pattern (wood grain, tiles with grout, noise) in
tri-planar coordinates ``(u, v)`` of the hit point, ``n`` the face normal turned towards the
camera, ``L`` a fixed directional light and ``v`` the viewing direction (a head-light term that
keeps walls facing the camera distinguishable). Everything after the raycast runs in one
compiled pass per pixel, :func:`ex2_gym.sim.kernels.shade_pixels`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from ex2_gym._open3d import import_open3d
from ex2_gym.scenes.navmap import face_normals
from ex2_gym.scenes.scene import Scene
from ex2_gym.sim.kernels import NOISE_SIZE as _NOISE_SIZE

MAX_DEPTH: Final[float] = 10.0  # m; depth is clipped here and normalised by it (Habitat's convention)
_LIGHT: Final = np.array([0.45, 0.3, 0.84]) / np.linalg.norm([0.45, 0.3, 0.84])


def _noise_texture() -> np.ndarray:
    """A fixed, tileable value-noise texture in [0, 1] (two octaves)."""
    rng = np.random.default_rng(20200101)
    out = np.zeros((_NOISE_SIZE, _NOISE_SIZE), dtype=np.float64)
    for cells, weight in ((16, 0.65), (64, 0.35)):
        g = rng.random((cells, cells))
        t = (np.arange(_NOISE_SIZE) + 0.5) * cells / _NOISE_SIZE - 0.5
        i0 = np.floor(t).astype(int) % cells
        i1 = (i0 + 1) % cells
        f = t - np.floor(t)
        f = f * f * (3 - 2 * f)
        rows = g[i0] * (1 - f)[:, None] + g[i1] * f[:, None]
        out += weight * (rows[:, i0] * (1 - f) + rows[:, i1] * f)
    out = (out - out.min()) / (out.max() - out.min())
    return out.astype(np.float32)


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera: resolution in pixels, horizontal field of view in radians."""

    width: int = 128
    height: int = 128
    hfov: float = math.pi / 2

    @property
    def vfov(self) -> float:
        return 2.0 * math.atan(math.tan(self.hfov / 2) * self.height / self.width)


@dataclass
class Frame:
    """One rendered view. ``depth`` is normalised planar depth in [0, 1]."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W, 1) float32
    instance: np.ndarray  # (H, W) int32, 0 = void
    category: np.ndarray  # (H, W) int32, mpcat40 index
    instance_counts: np.ndarray  # (I + 1,) int64: pixels per instance id (0 = void)


class Renderer:
    """Renders a :class:`~ex2_gym.scenes.scene.Scene` from a camera pose."""

    def __init__(self, scene: Scene, camera: CameraConfig = CameraConfig()) -> None:
        o3d = import_open3d()
        self._o3d = o3d
        self.camera = camera
        self._rc = o3d.t.geometry.RaycastingScene()
        self._rc.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(scene.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(scene.faces, dtype=np.uint32)),
        )
        n_faces = len(scene.faces)
        # Per-face tables with one sentinel row at index F for rays that miss.
        self._face_instance = np.append(scene.face_instance, 0).astype(np.int32)
        self.instance_category = scene.instance_category
        normals = face_normals(scene.vertices, scene.faces).astype(np.float64)
        mats = scene.materials.astype(np.float64).copy()
        mats[:, 9] = 1.0 / np.where(mats[:, 9] > 0, mats[:, 9], 1.0)  # tiles: store 1 / size
        lam = normals @ _LIGHT
        an = np.abs(normals)
        use_y_for_u = (an[:, 0] >= an[:, 1]) & (an[:, 0] >= an[:, 2])  # x-facing: u = y
        use_y_for_v = an[:, 2] >= np.maximum(an[:, 0], an[:, 1])  # z-facing: v = y
        table = np.column_stack([
            mats[scene.face_material], normals, np.maximum(lam, 0.0), np.maximum(-lam, 0.0),
            use_y_for_u, use_y_for_v,
        ])
        #: Per-face shading table (one sentinel row at index F for rays that miss): material
        #: columns 0-10, normal 11-13, Lambert term front 14 / back 15, tri-planar axes 16-17.
        self._face_table = np.ascontiguousarray(
            np.vstack([table, np.zeros((1, table.shape[1]))]), dtype=np.float32)  # (F + 1, 18): a row per face
        self._n_faces = n_faces
        self._noise = _noise_texture().ravel()
        w, h = camera.width, camera.height
        fx = (w / 2) / math.tan(camera.hfov / 2)
        self._right = np.tile(((np.arange(w) + 0.5 - w / 2) / fx).astype(np.float32), h)
        self._up = np.repeat(((h / 2 - np.arange(h) - 0.5) / fx).astype(np.float32), w)
        self._rays = np.zeros((w * h, 6), dtype=np.float32)
        self._rays[:, 5] = self._up
        self._inv_len = (1.0 / np.sqrt(1.0 + self._right**2 + self._up**2)).astype(np.float32)
        self._rays_tensor = o3d.core.Tensor.from_numpy(self._rays)  # shares the array's memory: aimed in place

    def __getstate__(self) -> dict[str, object]:
        raise TypeError("Renderer holds an Open3D scene; pickle the Simulator instead")

    def cast(self, x: float, y: float, z: float, yaw: float) -> dict[str, np.ndarray]:
        """Cast the camera's rays; return the raw ``t_hit`` and ``primitive_ids``."""
        from ex2_gym.sim.kernels import aim_rays

        aim_rays(self._rays, self._right, x, y, z, math.cos(yaw), math.sin(yaw))
        out = self._rc.cast_rays(self._rays_tensor)
        return {"t_hit": out["t_hit"].numpy(), "primitive_ids": out["primitive_ids"].numpy()}

    def render(self, x: float, y: float, z: float, yaw: float) -> Frame:
        """Render RGB, normalised planar depth, instance and category masks from a pose."""
        from ex2_gym.sim.kernels import shade_pixels

        hit = self.cast(x, y, z, yaw)
        w, h = self.camera.width, self.camera.height
        rgb = np.empty((h * w, 3), dtype=np.uint8)
        depth = np.empty(h * w, dtype=np.float32)
        inst = np.empty(h * w, dtype=np.int32)
        category = np.empty(h * w, dtype=np.int32)
        counts = np.zeros(len(self.instance_category), dtype=np.int64)
        shade_pixels(self._rays, hit["t_hit"], hit["primitive_ids"], self._face_table, self._noise, self._inv_len,
                     self._face_instance, self.instance_category, rgb, depth, inst, category, counts)
        return Frame(rgb=rgb.reshape(h, w, 3), depth=depth.reshape(h, w, 1), instance=inst.reshape(h, w),
                     category=category.reshape(h, w), instance_counts=counts)
