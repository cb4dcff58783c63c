"""Compiled kernels of the simulator's step (numba).

:func:`slide_forward` moves the body (:mod:`ex2_gym.sim.body`), :func:`mark_seen` updates the
seen-area map (:mod:`ex2_gym.sim.topdown`), :func:`aim_rays` writes the camera's rays for a pose
before Open3D's raycast, and :func:`shade_pixels` is the whole per-pixel
pass after Open3D's raycast in one loop: the per-face table gather, tri-planar texture
coordinates, the procedural texture (value noise, wood grain, tile grout), the lighting of
:mod:`ex2_gym.sim.renderer`, the colour clip, the depth clip and normalisation, the
instance and category lookups, and the count of pixels per instance. Every operation is in
float32, in the order the formula is written, so it is deterministic for a given machine.

Compiled functions are cached on disk (``cache=True``) under the package cache
(:func:`ex2_gym.scenes.cache_dir` ``/numba``, unless ``NUMBA_CACHE_DIR`` is set), so the JIT
cost (a few seconds) is paid once per machine and numba version, not per process.
"""

from __future__ import annotations

import math
import os

import numpy as np


def _configure_cache() -> None:
    if "NUMBA_CACHE_DIR" not in os.environ:
        from ex2_gym.scenes import cache_dir

        os.environ["NUMBA_CACHE_DIR"] = str(cache_dir() / "numba")


_configure_cache()

from numba import njit  # noqa: E402  (after the cache location is set)

MAX_DEPTH = np.float32(10.0)
_INV_MAX_DEPTH = np.float32(1.0 / 10.0)
K_AMBIENT, K_DIFFUSE, K_VIEW = np.float32(0.35), np.float32(0.4), np.float32(0.3)
_GROUT = np.float32(0.06)
_ZERO, _ONE, _TWO, _FOUR, _255 = (np.float32(v) for v in (0.0, 1.0, 2.0, 4.0, 255.0))
NOISE_SIZE = 256


@njit(cache=True, nogil=True)
def aim_rays(rays: np.ndarray, right: np.ndarray, x: float, y: float, z: float, c: float, s: float) -> None:
    """Write the origins and horizontal directions of ``rays (N, 6) float32`` for a camera at
    ``(x, y, z)`` with heading ``(cos, sin) = (c, s)``: origin (x, y, z) and direction
    (r s + c, −r c + s, up) for each pixel's ``right`` offset r (column 5, up, is fixed per
    pixel and left as it is). In float32, as the renderer stores rays, so the directions are
    those of the numpy expressions ``right * s + c`` and ``right * -c + s`` bit for bit."""
    x32, y32, z32, c32, s32 = np.float32(x), np.float32(y), np.float32(z), np.float32(c), np.float32(s)
    for i in range(rays.shape[0]):
        r = right[i]
        rays[i, 0] = x32
        rays[i, 1] = y32
        rays[i, 2] = z32
        rays[i, 3] = r * s32 + c32
        rays[i, 4] = r * -c32 + s32


@njit(cache=True, nogil=True)
def shade_pixels(rays: np.ndarray, t_hit: np.ndarray, primitive_ids: np.ndarray, face_table: np.ndarray,
                 noise: np.ndarray, inv_len: np.ndarray, face_instance: np.ndarray,
                 instance_category: np.ndarray, rgb: np.ndarray, depth: np.ndarray, instance: np.ndarray,
                 category: np.ndarray, instance_counts: np.ndarray) -> None:
    """Fill ``rgb (N, 3) uint8``, ``depth (N,) float32`` (planar, clipped to 10 m, divided by
    10), ``instance`` and ``category (N,) int32`` from the raycast of ``rays (N, 6)``, and add
    each pixel to its instance's count in ``instance_counts (I + 1,) int64`` (zeroed by the
    caller: the histogram ``np.bincount(instance, minlength=I + 1)``, void at 0).

    Per pixel, with ``tab`` the hit face's row of ``face_table (F + 1, 18)`` (a sentinel row F
    for misses; columns: material 0-10, normal 11-13, Lambert front/back 14-15, tri-planar axes
    16-17) and hit point p = o + t d (t = 0 for a miss)::

        u = px + tab16 (py − px),  v = pz + tab17 (py − pz)          tri-planar coordinates
        n = noise[(int(v tab4) & 255) · 256 + (int(u tab3) & 255)]
        g = tab7 (|4 frac(u tab5 + tab6 n) − 2| − 1) + tab8 (2n − 1) + 1    grain + noise
        g −= tab10 · [min(frac(u tab9), frac(v tab9)) < 0.06]             tile grout
        c = (n·d) / |d|;  λ = k_d · (tab15 if c > 0 else tab14) + k_v |c| + k_a
        rgb = clip(tab0..2 · g · λ · 255, 0, 255)
    """
    n_faces = face_table.shape[0] - 1
    size = NOISE_SIZE - 1
    for i in range(t_hit.shape[0]):
        t = t_hit[i]
        f = primitive_ids[i]
        if f > n_faces:
            f = n_faces
        inst = face_instance[f]
        instance[i] = inst
        instance_counts[inst] += 1
        category[i] = instance_category[inst]
        depth[i] = min(t, MAX_DEPTH) * _INV_MAX_DEPTH
        tf = t if np.isfinite(t) else _ZERO
        d0, d1, d2 = rays[i, 3], rays[i, 4], rays[i, 5]
        px = d0 * tf + rays[i, 0]
        py = d1 * tf + rays[i, 1]
        pz = d2 * tf + rays[i, 2]
        u = (py - px) * face_table[f, 16] + px
        v = (py - pz) * face_table[f, 17] + pz
        iv = (np.int32(v * face_table[f, 4]) & size) * NOISE_SIZE
        iu = np.int32(u * face_table[f, 3]) & size
        nz = noise[iv + iu]
        g = u * face_table[f, 5] + face_table[f, 6] * nz
        g = g - np.floor(g)
        g = abs(g * _FOUR - _TWO) - _ONE
        g = g * face_table[f, 7]
        g = g + (nz * _TWO - _ONE) * face_table[f, 8]
        g = g + _ONE
        gu = u * face_table[f, 9]
        gu = gu - np.floor(gu)
        gv = v * face_table[f, 9]
        gv = gv - np.floor(gv)
        if min(gu, gv) < _GROUT:
            g = g - face_table[f, 10]
        ndotv = face_table[f, 11] * d0 + face_table[f, 12] * d1 + face_table[f, 13] * d2
        ndotv = ndotv * inv_len[i]
        lam = face_table[f, 15] if ndotv > _ZERO else face_table[f, 14]
        lam = lam * K_DIFFUSE + abs(ndotv) * K_VIEW + K_AMBIENT
        g = g * lam * _255
        for c in range(3):
            col = face_table[f, c] * g
            if col < _ZERO:
                col = _ZERO
            elif col > _255:
                col = _255
            rgb[i, c] = np.uint8(col)




@njit(cache=True, nogil=True)
def _can_stand(ok: np.ndarray, x: float, y: float, ox: float, oy: float, inv_cell: float) -> bool:
    c = int(math.floor((x - ox) * inv_cell))
    r = int(math.floor((y - oy) * inv_cell))
    return 0 <= r < ok.shape[0] and 0 <= c < ok.shape[1] and ok[r, c]


@njit(cache=True, nogil=True)
def slide_forward(x: float, y: float, dx: float, dy: float, n_sub: int, ok: np.ndarray, grad: np.ndarray,
                  ox: float, oy: float, inv_cell: float) -> tuple[float, float, bool]:
    """A forward move of ``n_sub`` sub-steps ``(dx, dy)`` on the navigable map ``ok``
    (:class:`ex2_gym.sim.body.Body` explains the sliding); returns the new ``x, y`` and
    whether the body collided. ``grad (rows, cols, 2)`` is the clearance gradient (x, y)."""
    clear = True
    for k in range(1, n_sub + 1):
        if not _can_stand(ok, x + k * dx, y + k * dy, ox, oy, inv_cell):
            clear = False
            break
    if clear:  # the common case: nothing in the way
        return x + n_sub * dx, y + n_sub * dy, False
    collided = False
    for _ in range(n_sub):
        if _can_stand(ok, x + dx, y + dy, ox, oy, inv_cell):
            x, y = x + dx, y + dy
            continue
        collided = True
        moved = False
        c = int(math.floor((x - ox) * inv_cell))
        r = int(math.floor((y - oy) * inv_cell))
        if 0 <= r < ok.shape[0] and 0 <= c < ok.shape[1]:
            nx, ny = grad[r, c, 0], grad[r, c, 1]
            norm = math.hypot(nx, ny)
            if norm > 1e-9:
                nx, ny = nx / norm, ny / norm
                dot = dx * nx + dy * ny
                if dot < 0:
                    tx, ty = dx - dot * nx, dy - dot * ny
                    if _can_stand(ok, x + tx, y + ty, ox, oy, inv_cell):
                        x, y, moved = x + tx, y + ty, True
        if not moved:
            if abs(dx) > 1e-12 and _can_stand(ok, x + dx, y, ox, oy, inv_cell):
                x = x + dx
            elif abs(dy) > 1e-12 and _can_stand(ok, x, y + dy, ox, oy, inv_cell):
                y = y + dy
    return x, y, collided


@njit(cache=True, nogil=True)
def mark_seen(gx: float, gy: float, c: float, s: float, fwd: np.ndarray, left: np.ndarray, inside: np.ndarray,
              width: int, occluder: np.ndarray, floor: np.ndarray, seen: np.ndarray) -> int:
    """Trace the seen-area sample pattern (:class:`ex2_gym.sim.topdown.TopDownMap`) from grid
    position ``(gx, gy)`` at heading ``(cos, sin) = (c, s)``: along each ray, samples are
    visible up to the first occluder (excluded) and when ``inside`` the frustum; visible floor
    cells are marked in ``seen``. Returns how many cells were newly marked. Coordinates are
    computed in float32, as the pattern is stored."""
    gx32, gy32, c32, s32 = np.float32(gx), np.float32(gy), np.float32(c), np.float32(s)
    new = 0
    for i in range(fwd.shape[0]):
        for j in range(fwd.shape[1]):
            col = np.int32(gx32 + c32 * fwd[i, j] - s32 * left[i, j])
            row = np.int32(gy32 + s32 * fwd[i, j] + c32 * left[i, j])
            cell = row * width + col
            if occluder[cell]:
                break
            if inside[i, j] and floor[cell] and not seen[cell]:
                seen[cell] = True
                new += 1
    return new


__all__ = ["K_AMBIENT", "K_DIFFUSE", "K_VIEW", "MAX_DEPTH", "NOISE_SIZE", "aim_rays", "mark_seen", "shade_pixels",
           "slide_forward"]
