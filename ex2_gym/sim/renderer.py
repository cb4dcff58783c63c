"""A CPU RGB-D and semantic renderer on Open3D's ``RaycastingScene`` (Embree).

One ray per pixel from a pinhole camera. Ray directions are built with a forward component of
exactly 1, so the ray parameter of a hit *is* the planar z-depth (not the ray length), with no
per-pixel normalisation. Colour is shaded at the hit point:

    colour = base · texture(u, v) · (k_a + k_d · max(0, n·L) + k_v · |n·v|)

with ``texture`` the material's procedural pattern (wood grain, tiles with grout, noise) in
tri-planar coordinates ``(u, v)`` of the hit point, ``n`` the face normal turned towards the
camera, ``L`` a fixed directional light and ``v`` the viewing direction (a head-light term that
keeps walls facing the camera distinguishable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from ex2_gym._open3d import import_open3d
from ex2_gym.scenes.navmap import face_normals
from ex2_gym.scenes.scene import Scene

MAX_DEPTH: Final[float] = 10.0  # m; depth is clipped here and normalised by it (Habitat's convention)
_LIGHT: Final = np.array([0.45, 0.3, 0.84]) / np.linalg.norm([0.45, 0.3, 0.84])
_K_AMBIENT, _K_DIFFUSE, _K_VIEW = 0.35, 0.4, 0.3
_NOISE_SIZE: Final[int] = 256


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
            np.vstack([table, np.zeros((1, table.shape[1]))]).T, dtype=np.float32)  # (18, F + 1)
        self._n_faces = n_faces
        self._noise = _noise_texture().ravel()
        w, h = camera.width, camera.height
        fx = (w / 2) / math.tan(camera.hfov / 2)
        self._right = np.tile(((np.arange(w) + 0.5 - w / 2) / fx).astype(np.float32), h)
        self._up = np.repeat(((h / 2 - np.arange(h) - 0.5) / fx).astype(np.float32), w)
        self._rays = np.zeros((w * h, 6), dtype=np.float32)
        self._rays[:, 5] = self._up
        self._inv_len = (1.0 / np.sqrt(1.0 + self._right**2 + self._up**2)).astype(np.float32)

    def __getstate__(self) -> dict[str, object]:
        raise TypeError("Renderer holds an Open3D scene; pickle the Simulator instead")

    def cast(self, x: float, y: float, z: float, yaw: float) -> dict[str, np.ndarray]:
        """Cast the camera's rays; return the raw ``t_hit`` and ``primitive_ids``."""
        c, s = math.cos(yaw), math.sin(yaw)
        rays = self._rays
        rays[:, 0], rays[:, 1], rays[:, 2] = x, y, z
        np.multiply(self._right, s, out=rays[:, 3])
        rays[:, 3] += c
        np.multiply(self._right, -c, out=rays[:, 4])
        rays[:, 4] += s
        out = self._rc.cast_rays(self._o3d.core.Tensor.from_numpy(rays))
        return {"t_hit": out["t_hit"].numpy(), "primitive_ids": out["primitive_ids"].numpy()}

    def render(self, x: float, y: float, z: float, yaw: float) -> Frame:
        """Render RGB, normalised planar depth, instance and category masks from a pose."""
        hit = self.cast(x, y, z, yaw)
        t = hit["t_hit"]
        prim = np.minimum(hit["primitive_ids"], self._n_faces).astype(np.intp)
        rays = self._rays
        w, h = self.camera.width, self.camera.height
        inst = self._face_instance.take(prim)
        category = self.instance_category.take(inst)
        depth = np.minimum(t, MAX_DEPTH)
        depth *= 1.0 / MAX_DEPTH
        rgb = self._shade(rays, t, prim)
        return Frame(
            rgb=rgb.reshape(h, w, 3),
            depth=depth.reshape(h, w, 1).astype(np.float32, copy=False),
            instance=inst.reshape(h, w),
            category=category.reshape(h, w),
        )

    def _shade(self, rays: np.ndarray, t: np.ndarray, prim: np.ndarray) -> np.ndarray:
        tab = np.take(self._face_table, prim, axis=1)  # (18, N), contiguous rows
        tf = np.where(np.isfinite(t), t, np.float32(0.0))
        d0, d1, d2 = rays[:, 3], rays[:, 4], rays[:, 5]
        px = d0 * tf
        px += rays[:, 0]
        py = d1 * tf
        py += rays[:, 1]
        pz = d2 * tf
        pz += rays[:, 2]
        # tri-planar texture coordinates: u = y on x-facing faces, v = y on z-facing faces
        u = py - px
        u *= tab[16]
        u += px
        v = py - pz
        v *= tab[17]
        v += pz
        size = _NOISE_SIZE - 1
        iv = (v * tab[4]).astype(np.int32)
        iv &= size
        iv *= _NOISE_SIZE
        iu = (u * tab[3]).astype(np.int32)
        iu &= size
        iv += iu
        noise = self._noise.take(iv)
        g = u * tab[5]
        g += tab[6] * noise
        g -= np.floor(g)
        g *= 4.0
        g -= 2.0
        np.abs(g, out=g)
        g -= 1.0
        g *= tab[7]  # wood grain: a triangle wave
        noise *= 2.0
        noise -= 1.0
        noise *= tab[8]
        g += noise
        g += 1.0
        gu = u * tab[9]
        gu -= np.floor(gu)
        gv = v * tab[9]
        gv -= np.floor(gv)
        grout = np.minimum(gu, gv) < 0.06
        g -= tab[10] * grout
        ndotv = tab[11] * d0
        ndotv += tab[12] * d1
        ndotv += tab[13] * d2
        ndotv *= self._inv_len
        lam = np.where(ndotv > 0, tab[15], tab[14])  # the side facing the camera
        lam *= _K_DIFFUSE
        np.abs(ndotv, out=ndotv)
        ndotv *= _K_VIEW
        lam += ndotv
        lam += _K_AMBIENT
        g *= lam
        g *= 255.0
        col = tab[0:3] * g
        np.clip(col, 0.0, 255.0, out=col)
        return col.T.astype(np.uint8)
