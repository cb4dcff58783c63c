"""Mesh building from primitives: boxes, cylinders and frusta, spheres, with materials.

Procedural scenes are assembled from these parts. Every face carries an instance id and a
material row (see ``ex2_gym.scenes.scene.MATERIAL_FIELDS``); faces are wound
counter-clockwise seen from outside, so normals point out of solids (the navigable-map builder
relies on it to tell the inside of a solid from its outside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

# Box corner i has coordinates (i & 1, (i >> 1) & 1, (i >> 2) & 1) in the unit cube.
_BOX_CORNERS: Final = np.array(
    [[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64
)
_BOX_FACES: Final = np.array(
    [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
     [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]],
    dtype=np.int64,
)


@dataclass(frozen=True)
class Pattern:
    """Procedural texture parameters of a material (see ``MATERIAL_FIELDS``)."""

    scale_u: float = 4.0
    scale_v: float = 4.0
    grain_freq: float = 0.0
    grain_warp: float = 0.0
    grain_amp: float = 0.0
    noise_amp: float = 0.0
    tile_size: float = 0.0
    grout_amp: float = 0.0


PLAIN: Final = Pattern()
PLASTER: Final = Pattern(scale_u=6.0, scale_v=6.0, noise_amp=0.10)
WOOD: Final = Pattern(scale_u=3.0, scale_v=40.0, grain_freq=9.0, grain_warp=1.2,
                      grain_amp=0.16, noise_amp=0.08)
FLOORBOARD: Final = Pattern(scale_u=2.0, scale_v=30.0, grain_freq=6.0, grain_warp=1.5,
                            grain_amp=0.14, noise_amp=0.08, tile_size=0.18, grout_amp=0.25)
TILES: Final = Pattern(scale_u=8.0, scale_v=8.0, noise_amp=0.08, tile_size=0.3, grout_amp=0.35)
SMALL_TILES: Final = Pattern(scale_u=10.0, scale_v=10.0, noise_amp=0.06, tile_size=0.12,
                             grout_amp=0.3)
FABRIC: Final = Pattern(scale_u=60.0, scale_v=60.0, noise_amp=0.22)
STONE: Final = Pattern(scale_u=3.0, scale_v=3.0, noise_amp=0.3)
FOLIAGE: Final = Pattern(scale_u=25.0, scale_v=25.0, noise_amp=0.45)
PAINTING: Final = Pattern(scale_u=5.0, scale_v=5.0, noise_amp=0.6, grain_freq=3.0,
                          grain_warp=2.0, grain_amp=0.25)


class MeshBuilder:
    """Accumulates triangles with per-face instance ids and material indices."""

    def __init__(self) -> None:
        self._vertices: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._instance: list[np.ndarray] = []
        self._material: list[np.ndarray] = []
        self._count = 0
        self._materials: list[tuple[float, ...]] = []
        self._material_index: dict[tuple[float, ...], int] = {}

    def material(self, rgb: tuple[float, float, float], pattern: Pattern = PLAIN) -> int:
        """Index of the material with base colour ``rgb`` (0..1) and texture ``pattern``."""
        row = tuple(round(float(c), 4) for c in np.clip(rgb, 0.0, 1.0)) + (
            pattern.scale_u, pattern.scale_v, pattern.grain_freq, pattern.grain_warp,
            pattern.grain_amp, pattern.noise_amp, pattern.tile_size, pattern.grout_amp,
        )
        if row not in self._material_index:
            self._material_index[row] = len(self._materials)
            self._materials.append(row)
        return self._material_index[row]

    def add(self, vertices: np.ndarray, faces: np.ndarray, instance: int | np.ndarray,
            material: int | np.ndarray) -> None:
        """Append triangles; ``instance`` and ``material`` are one value or one per face."""
        self._vertices.append(np.asarray(vertices, dtype=np.float64))
        self._faces.append(np.asarray(faces, dtype=np.int64) + self._count)
        n = len(faces)
        self._instance.append(np.broadcast_to(np.asarray(instance, dtype=np.int32), (n,)).copy())
        self._material.append(np.broadcast_to(np.asarray(material, dtype=np.int32), (n,)).copy())
        self._count += len(vertices)

    def box(self, lo: tuple[float, float, float], hi: tuple[float, float, float],
            instance: int, material: int, frame: Frame | None = None) -> None:
        """An axis-aligned box (in ``frame``'s coordinates, world if ``None``)."""
        lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        v = lo_a + _BOX_CORNERS * (hi_a - lo_a)
        self.add(frame.apply(v) if frame else v, _BOX_FACES, instance, material)

    def cylinder(self, center: tuple[float, float], z0: float, z1: float, r0: float,
                 instance: int, material: int, frame: Frame | None = None,
                 r1: float | None = None, segments: int = 12) -> None:
        """A vertical cylinder, or a frustum when ``r1`` (top radius) differs from ``r0``."""
        r1 = r0 if r1 is None else r1
        a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
        c, s = np.cos(a), np.sin(a)
        bottom = np.stack([center[0] + r0 * c, center[1] + r0 * s, np.full(segments, z0)], 1)
        top = np.stack([center[0] + r1 * c, center[1] + r1 * s, np.full(segments, z1)], 1)
        v = np.concatenate([bottom, top, [[center[0], center[1], z0], [center[0], center[1], z1]]])
        i = np.arange(segments)
        j = (i + 1) % segments
        n = segments
        side = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
        cap_b = np.stack([np.full(n, 2 * n), j, i], 1)
        cap_t = np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)
        self.add(frame.apply(v) if frame else v, np.concatenate([side, cap_b, cap_t]),
                 instance, material)

    def sphere(self, center: tuple[float, float, float], radius: tuple[float, float, float],
               instance: int, material: int, frame: Frame | None = None,
               rings: int = 6, segments: int = 10) -> None:
        """An ellipsoid with semi-axes ``radius``."""
        th = np.linspace(0.0, math.pi, rings + 1)[1:-1]
        ph = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
        st, ct = np.sin(th)[:, None], np.cos(th)[:, None]
        ring = np.stack([st * np.cos(ph), st * np.sin(ph), np.broadcast_to(ct, (len(th), segments))], -1)
        unit = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]])
        v = np.asarray(center) + unit * np.asarray(radius)
        faces = []
        m = segments
        for k in range(m):
            faces.append([0, 1 + k, 1 + (k + 1) % m])
        for r in range(len(th) - 1):
            for k in range(m):
                a0, a1 = 1 + r * m + k, 1 + r * m + (k + 1) % m
                b0, b1 = a0 + m, a1 + m
                faces += [[a0, b0, b1], [a0, b1, a1]]
        last = len(unit) - 1
        base = 1 + (len(th) - 1) * m
        for k in range(m):
            faces.append([last, base + (k + 1) % m, base + k])
        self.add(frame.apply(v) if frame else v, np.asarray(faces), instance, material)

    def build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(vertices float32, faces int32, face_instance, face_material, materials float32)``."""
        return (
            np.concatenate(self._vertices).astype(np.float32),
            np.concatenate(self._faces).astype(np.int32),
            np.concatenate(self._instance),
            np.concatenate(self._material),
            np.asarray(self._materials, dtype=np.float32),
        )


@dataclass(frozen=True)
class Frame:
    """A rigid placement on the floor: rotation ``yaw`` about Z, then translation."""

    x: float
    y: float
    yaw: float = 0.0
    z: float = 0.0

    def apply(self, v: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        out = np.empty_like(v)
        out[:, 0] = c * v[:, 0] - s * v[:, 1] + self.x
        out[:, 1] = s * v[:, 0] + c * v[:, 1] + self.y
        out[:, 2] = v[:, 2] + self.z
        return out

    def point(self, u: float, v: float) -> tuple[float, float]:
        """World (x, y) of the local point (u, v)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * u - s * v + self.x, s * u + c * v + self.y
