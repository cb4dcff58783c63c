"""``ex2-preview``: a picture of a scene: the agent's RGB, depth and semantic views, and a
labelled top-down map of the whole scene (room types, object categories).

With ``--steps N`` it first runs an episode of N uniformly random actions from ``--seed`` and
draws the trajectory and the area seen on the map; the views are then the agent's last ones."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ex2_gym.interrupts import MAX_EPISODE_STEPS, one_line_interrupt
from ex2_gym.scenes import Scene, SceneFileError, load_scene
from ex2_gym.sim import CameraConfig, Simulator
from ex2_gym.taxonomy import CONTEXTUAL_CATEGORIES, MPCAT40, PALETTE


def _best_view(sim: Simulator, tries: int = 64, seed: int = 0) -> tuple[float, float, float]:
    """The start pose, among ``tries`` drawn from a fixed seed, that sees the most categories."""
    rng = np.random.default_rng(seed)
    best, best_score = sim.sample_start(rng), -1
    for _ in range(tries):
        pose = sim.sample_start(rng)
        sim.reset(pose)
        cats = np.unique(sim.render().category)
        score = sum(MPCAT40[c] not in CONTEXTUAL_CATEGORIES for c in cats)
        if score > best_score:
            best, best_score = pose, score
    return best


def topdown_semantic(scene: Scene, cell: float = 0.03) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """An orthographic top view (``uint8 (H, W, 3)``) coloured by mpcat40 category and shaded by
    height, cast from below the ceiling; and its extent ``(x0, x1, y0, y1)``."""
    from ex2_gym._open3d import import_open3d

    o3d = import_open3d()
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                     o3d.core.Tensor(scene.faces.astype(np.uint32)))
    lo, hi = scene.vertices[:, :2].min(0), scene.vertices[:, :2].max(0)
    xs = np.arange(lo[0], hi[0], cell) + cell / 2
    ys = np.arange(lo[1], hi[1], cell) + cell / 2
    gx, gy = np.meshgrid(xs, ys[::-1])
    cat = scene.instance_category
    ceiling = {i.id for i in scene.instances if i.category_name == "ceiling"}
    top = float(min((scene.vertices[scene.faces[scene.face_instance == i]][..., 2].min()
                     for i in ceiling), default=scene.vertices[:, 2].max()))
    top = min(top - 0.01, scene.navmap.floor_z + 2.25)  # below ceiling beams and lamps' shades
    rays = np.zeros((gx.size, 6), dtype=np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = gx.ravel(), gy.ravel(), top, -1.0
    out = rc.cast_rays(o3d.core.Tensor(rays))
    t = out["t_hit"].numpy()
    prim = out["primitive_ids"].numpy().astype(np.int64)
    hit = np.isfinite(t)
    c = np.where(hit, cat[scene.face_instance[np.where(hit, prim, 0)]], 0)
    height = np.where(hit, top - t, 0.0)
    col = np.asarray(PALETTE, dtype=np.float32)[c] * (0.6 + 0.4 * np.clip(height / 2.0, 0, 1))[:, None]
    name = np.asarray(MPCAT40)[c]
    col[name == "floor"] = (228.0, 226.0, 220.0)
    col[(name == "wall") | (name == "void")] = (30.0, 30.0, 30.0)
    col[~hit] = 255.0
    nav = scene.navmap  # walls: cells whose geometry fills eye height (ray starts inside them)
    r, cc = nav.world_to_cell(gx.ravel(), gy.ravel())
    inside = (r >= 0) & (r < nav.shape[0]) & (cc >= 0) & (cc < nav.shape[1])
    wall = np.zeros(len(r), dtype=bool)
    wall[inside] = (nav.occluder & nav.interior)[r[inside], cc[inside]] & (name[inside] == "floor")
    col[wall] = (30.0, 30.0, 30.0)
    img = col.reshape(gx.shape + (3,)).astype(np.uint8)
    return img, (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def write_preview(scene: Scene, out: Path, size: int = 256, steps: int = 0, seed: int = 0) -> Path:
    """Write the preview PNG of ``scene`` to ``out`` (after a random episode of ``steps``);
    ``out`` may be a folder (the file is then ``preview-<scene>.png`` in it). Returns the
    path written."""
    import re

    import matplotlib

    out = Path(out)
    if out.is_dir():
        out = out / f"preview-{re.sub(r'[^A-Za-z0-9._-]+', '-', scene.name).strip('-.') or 'scene'}.png"
    elif out.suffix.lower() != ".png":
        raise ValueError(f"-o {str(out)!r}: a preview is a PNG file; name it ending in .png (or pass a folder)")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sim = Simulator(scene, camera=CameraConfig(size, size))
    if steps > 0:
        rng = np.random.default_rng(seed)
        sim.reset(sim.sample_start(rng))
        for action in rng.integers(0, 3, size=steps):
            sim.step(int(action))
    else:
        sim.reset(_best_view(sim))
    pose = sim.pose
    frame = sim.render()
    semantic = np.asarray(PALETTE, dtype=np.uint8)[frame.category]
    fig = plt.figure(figsize=(16, 9), dpi=100)
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.9])
    for k, (img, title) in enumerate(((frame.rgb, "RGB"), (frame.depth[..., 0], "depth (normalised)"),
                                      (semantic, "semantic (mpcat40)"))):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(img, cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=1 if img.ndim == 2 else None)
        ax.set_title(title)
        ax.axis("off")
    ax = fig.add_subplot(grid[1, :])
    top, extent = topdown_semantic(scene)
    ax.imshow(top, extent=extent)
    for room in scene.rooms:
        p = np.asarray(room.footprint)
        cx, cy = p.mean(0)
        ax.text(cx, cy, room.type.replace("_", " "), ha="center", va="center", fontsize=11,
                weight="bold", color="black", bbox={"facecolor": "white", "alpha": 0.7, "pad": 2})
    centroids: dict[int, np.ndarray] = {}
    tri_centres = scene.vertices[scene.faces].mean(axis=1)
    for inst in scene.instances:
        if inst.category_name in CONTEXTUAL_CATEGORIES or inst.category_name in (
                "lighting", "beam", "objects", "misc", "unlabeled"):
            continue  # small things would bury the furniture's labels
        centroids[inst.id] = tri_centres[scene.face_instance == inst.id][:, :2].mean(0)
    for iid, (x, y) in centroids.items():
        name = scene.instances[iid - 1].category_name
        ax.text(x, y, name, ha="center", va="center", fontsize=6.5, color="black")
    td = sim.topdown
    if steps > 0:
        rows, cols = td.seen.shape
        seen = np.zeros((rows, cols, 4), dtype=np.float32)
        seen[td.seen] = (0.1, 0.8, 0.2, 0.35)
        ax.imshow(seen[::-1], extent=(td.origin[0], td.origin[0] + cols * td.cell,
                                       td.origin[1], td.origin[1] + rows * td.cell))
        path = np.asarray(td.trajectory)
        ax.plot(path[:, 0], path[:, 1], "-", color="red", lw=1.2, alpha=0.8)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    x, y, yaw = pose
    ax.annotate("", xy=(x + 0.7 * math.cos(yaw), y + 0.7 * math.sin(yaw)), xytext=(x, y),
                arrowprops={"arrowstyle": "->", "color": "red", "lw": 2})
    ax.plot([x], [y], "o", color="red")
    title = (f"{scene.name}: {len(scene.rooms)} rooms, {len(scene.instances)} instances, "
             f"{scene.navigable_area:.0f} m² navigable (agent: red arrow)")
    if steps > 0:
        title += f"; random agent, {steps} steps: {td.seen_area:.1f} m² seen (green)"
    ax.set_title(title)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


@one_line_interrupt("ex2-preview", "nothing was written")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ex2-preview", description=__doc__)
    parser.add_argument("scene", help="a procedural house (e.g. test/07) or an .ex2scene file")
    parser.add_argument("-o", "--out", type=Path, default=Path("preview.png"), help="PNG to write")
    parser.add_argument("--size", type=int, default=256, help="view resolution in pixels")
    parser.add_argument("--steps", type=int, default=0,
                        help="run an episode of this many random actions first (0: best view)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episode's start and actions")
    args = parser.parse_args(argv)
    if not 0 <= args.steps <= MAX_EPISODE_STEPS or not 16 <= args.size <= 2048:
        parser.error(f"--steps must be 0 to {MAX_EPISODE_STEPS:,} and --size within 16..2048")
    from ex2_gym.paths import output_file_problem

    problem = output_file_problem(args.out, folder_ok=True)
    if problem:
        parser.exit(2, f"ex2-preview: error: {problem}\n")
    try:
        scene = load_scene(args.scene)
        path = write_preview(scene, args.out, args.size, args.steps, args.seed)
    except (ValueError, SceneFileError) as exc:
        parser.exit(2, f"ex2-preview: error: {exc}\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
