"""``ex2-scene``: inspect, preview and draw episodes on any scene: a procedural house, an
``.ex2scene`` file, or a dataset scene (Matterport3D, HM3D, Replica, ScanNet, ProcTHOR, OBJ,
glTF; see ``ex2_gym.scenes.loaders``).

    ex2-scene info PATH                 what was loaded: format, triangles, instances per
                                        category, the share of the pixels in view per
                                        category, rooms, navigable m², labels mapped to misc
    ex2-scene preview PATH -o out.png   RGB, depth and semantic views and a labelled map
    ex2-scene episodes PATH... -o set.json --per-scene 8
                                        an episode set for ``ex2-bench --split set.json``

PATH may be a folder of many scenes for ``episodes`` (every scene found below it).
Exit status 2 on bad input, with a message naming the file and the fix.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from ex2_gym.interrupts import one_line_interrupt
from ex2_gym.paths import output_file_problem
from ex2_gym.scenes.scene import Scene, SceneFileError


def _options(args: argparse.Namespace) -> dict[str, Any]:
    out = {"mapping": args.mapping, "up": args.up, "floor_z": args.floor_z, "assets": args.assets,
           "label_table": args.label_table}
    return {k: v for k, v in out.items() if v is not None}


def _load(spec: str, args: argparse.Namespace) -> tuple[Scene, dict[str, Any]]:
    """The scene and what its loader reported (``format``, ``files``, ``misc_labels`` ...)."""
    from ex2_gym.scenes import _is_path, load_scene
    from ex2_gym.scenes.loaders import LoadOptions, LoadReport, load_dataset_scene

    options = LoadOptions(**_options(args))  # checked whatever the scene, so no flag is ignored silently
    if spec.endswith(".ex2scene") or not _is_path(spec):
        given = sorted(k for k in _options(args))
        if given or args.format:
            flags = ", ".join(f"--{k.replace('_', '-')}" for k in given + (["format"] if args.format else []))
            verb = "is" if len(given) + bool(args.format) == 1 else "are"
            raise ValueError(f"{flags}: {verb} for dataset scenes; {spec!r} is "
                             f"{'an .ex2scene file' if spec.endswith('.ex2scene') else 'a procedural house'}, "
                             "which has none: leave them out")
        scene = load_scene(spec)
        return scene, LoadReport(scene.source, files=[spec]).to_json()
    scene, report = load_dataset_scene(spec, args.format, options)
    return scene, report.to_json()


def describe(scene: Scene, report: dict[str, Any]) -> dict[str, Any]:
    """The facts ``ex2-scene info`` prints, as a JSON-ready dict."""
    import numpy as np

    bbox_lo, bbox_hi = scene.vertices.min(axis=0), scene.vertices.max(axis=0)
    return {
        "name": scene.name, "format": report["format"], "files": report["files"],
        "vertices": int(len(scene.vertices)), "triangles": int(len(scene.faces)),
        "bounds_m": [[round(float(v), 3) for v in bbox_lo], [round(float(v), 3) for v in bbox_hi]],
        "floor_z": round(scene.navmap.floor_z, 3),
        "instances": len(scene.instances),
        "instances_per_category": dict(sorted(scene.category_counts().items(), key=lambda kv: (-kv[1], kv[0]))),
        "rooms": [{"id": r.id, "type": r.type, "area_m2": round(r.area, 2)} for r in scene.rooms],
        "navigable_m2": round(scene.navigable_area, 2),
        "void_faces": int(np.sum(scene.face_instance == 0)),
        "misc_labels": dict(sorted(report["misc_labels"].items(), key=lambda kv: (-kv[1], kv[0]))),
        "pixel_share": pixel_share(scene),
        "notes": report.get("notes", []),
    }


#: ``ex2-scene info`` measures what the agent sees from this many navigable poses (64x64 views).
SHARE_VIEWS = 16


def pixel_share(scene: Scene, views: int = SHARE_VIEWS, seed: int = 0) -> dict[str, float]:
    """The share of the pixels of ``views`` views from random navigable poses (64x64, the
    default camera) that each category covers, largest first: what the agent sees, where an
    instance count misleads (one ``misc`` room shell may fill most of every view)."""
    import numpy as np

    from ex2_gym.sim import CameraConfig, Simulator
    from ex2_gym.sim.renderer import Renderer
    from ex2_gym.taxonomy import MPCAT40

    sim = Simulator(scene)
    renderer = Renderer(scene, CameraConfig(64, 64, sim.camera.hfov))
    rng = np.random.default_rng(seed)
    counts = np.zeros(len(MPCAT40), dtype=np.int64)
    for _ in range(views):
        sim.reset(sim.sample_start(rng))
        counts += np.bincount(sim.render_with(renderer).category.ravel(), minlength=len(MPCAT40))
    share = counts / max(int(counts.sum()), 1)
    return {MPCAT40[i]: round(float(share[i]), 4) for i in np.argsort(-share) if share[i] > 0}


def _print_info(d: dict[str, Any]) -> None:
    print(f"{d['name']}  ({d['format']})")
    for f in d["files"]:
        print(f"  file        {f}")
    print(f"  mesh        {d['triangles']:,} triangles, {d['vertices']:,} vertices; bounds {d['bounds_m'][0]} .. "
          f"{d['bounds_m'][1]} m; floor at z = {d['floor_z']} m")
    print(f"  navigable   {d['navigable_m2']:.1f} m²")
    print(f"  instances   {d['instances']} ({d['void_faces']:,} void faces)")
    for cat, n in d["instances_per_category"].items():
        print(f"    {cat:<18}{n:>5}")
    print(f"  rooms       {len(d['rooms'])}")
    for r in d["rooms"]:
        print(f"    {r['id']:>3}  {r['type']:<18}{r['area_m2']:>8.1f} m²")
    share = d.get("pixel_share", {})
    if share:
        top = ", ".join(f"{cat} {100 * v:.0f} %" for cat, v in list(share.items())[:8])
        print(f"  in view     {top} (of the pixels of {SHARE_VIEWS} views from navigable poses)")
    if d["misc_labels"]:
        misc = share.get("misc", 0.0)
        print(f"  mapped to misc ({sum(d['misc_labels'].values())} instances, {100 * misc:.0f} % of the pixels "
              "in view; add them to a --mapping file):")
        for raw, n in d["misc_labels"].items():
            print(f"    {raw!r:<30}{n:>5}")
    else:
        print("  mapped to misc: none")
    for note in d["notes"]:
        print(f"  note        {note}")


@one_line_interrupt("ex2-scene", "nothing was written (an output goes in place whole, or not at all)")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ex2-scene", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--format", default=None, help="dataset format (default: detected from the file names)")
    common.add_argument("--mapping", default=None, help="label mapping file: JSON {raw name: mpcat40} or CSV")
    common.add_argument("--up", choices=("y", "z"), default=None,
                        help="up axis of OBJ, glTF, Replica or Matterport files")
    common.add_argument("--floor-z", type=float, default=None, help="floor height (default: detected)")
    common.add_argument("--assets", default=None, help="ProcTHOR asset database (default: the bundled copy)")
    common.add_argument("--label-table", default=None, help="ScanNet's scannetv2-labels.combined.tsv")
    p_info = sub.add_parser("info", parents=[common], help="print what a scene holds")
    p_info.add_argument("scene")
    p_info.add_argument("--json", action="store_true", help="print JSON instead of text")
    p_prev = sub.add_parser("preview", parents=[common], help="write a preview picture")
    p_prev.add_argument("scene")
    p_prev.add_argument("-o", "--out", type=Path, default=Path("preview.png"))
    p_prev.add_argument("--size", type=int, default=256, help="view resolution in pixels (16..2048)")
    p_prev.add_argument("--steps", type=int, default=0, help="random actions to run first (0: best view)")
    p_prev.add_argument("--seed", type=int, default=0)
    p_eps = sub.add_parser("episodes", parents=[common], help="draw an episode set for ex2-bench")
    p_eps.add_argument("scenes", nargs="+", help="scene files or folders (every scene below a folder)")
    p_eps.add_argument("-o", "--out", type=Path, required=True, help="episode set file to write (.json)")
    p_eps.add_argument("--per-scene", type=int, default=8)
    p_eps.add_argument("--seed", type=int, default=0)
    p_eps.add_argument("--steps", type=int, default=1000, help="episode length")
    p_eps.add_argument("--name", default=None, help="set name (default: the file stem)")
    p_eps.add_argument("--scene-root", default=None,
                       help="folder the set names its scenes relative to (default: the one the scenes were given "
                            "in: a folder argument, or a scene's own folder; the deepest holding them all); ex2-bench "
                            "takes the same folder, on any machine, as --scene-root or EX2_SCENE_ROOT")
    args = parser.parse_args(argv)

    def fail(msg: str) -> int:
        print(f"ex2-scene: error: {msg}", file=sys.stderr)
        return 2

    try:
        if args.command == "info":
            scene, report = _load(args.scene, args)
            d = describe(scene, report)
            print(json.dumps(d, indent=1)) if args.json else _print_info(d)
        elif args.command == "preview":
            if args.steps < 0 or not 16 <= args.size <= 2048:
                return fail("--steps must be >= 0 and --size within 16..2048")
            problem = output_file_problem(args.out, folder_ok=True)
            if problem:
                return fail(problem)
            from ex2_gym.preview import write_preview

            scene, _ = _load(args.scene, args)
            print(f"wrote {write_preview(scene, args.out, args.size, args.steps, args.seed)}")
        else:
            return _episodes(args, fail)
    except (SceneFileError, ValueError, OSError) as exc:
        return fail(str(exc))
    return 0


def drawn_from(scenes: list[tuple[str, tuple[str, ...]]]) -> str | None:
    """The folder a set drawn from the arguments ``scenes`` (each with the scene names it
    expands to) names its scenes relative to: the deepest folder holding every argument, where
    a folder of scenes holds itself and a scene (a file, or a folder that is one scene) is held
    by its parent. So ``ex2-scene episodes data/`` gives ``data``, however many scenes are below
    it; ``None`` when an argument is not on disk (a procedural house)."""
    from ex2_gym.evaluation.episodes import split_index

    folders = []
    for arg, names in scenes:
        path = split_index(arg)[0]
        if not os.path.exists(path):
            return None
        expanded = os.path.isdir(path) and names != (arg,)
        folders.append(os.path.abspath(path) if expanded else os.path.dirname(os.path.abspath(path)))
    return os.path.commonpath(folders)


def _episodes(args: argparse.Namespace, fail: Any) -> int:
    from ex2_gym.evaluation.episodes import draw_scene_episodes
    from ex2_gym.interrupts import MAX_EPISODE_STEPS, MAX_EPISODES_PER_SCENE
    from ex2_gym.scenes import resolve_scene_names

    if not 1 <= args.per_scene <= MAX_EPISODES_PER_SCENE or not 1 <= args.steps <= MAX_EPISODE_STEPS:
        return fail(f"--per-scene {args.per_scene!s:.20} and --steps {args.steps!s:.20}: expected 1 to "
                    f"{MAX_EPISODES_PER_SCENE:,} episodes per scene and 1 to {MAX_EPISODE_STEPS:,} steps an episode")
    problem = output_file_problem(args.out)
    if problem:
        return fail(problem)
    if args.out.exists():
        return fail(f"{args.out} exists; an episode set is never overwritten (pass another -o)")
    from ex2_gym.evaluation.episodes import SET_NAME

    if args.name == "":
        return fail("--name '': pass the set's name, or leave --name out to name it after the file "
                    f"({args.out.stem!r})")
    set_name = args.name or args.out.stem
    if not SET_NAME.fullmatch(set_name):
        return fail(f"--name {set_name!r:.60}: a set's name names output folders, so it must be at most 100 letters, "
                    "digits, '.', '_' and '-' (e.g. --name my-scans)")
    by_arg = [(s, resolve_scene_names(s, args.format)) for s in args.scenes]
    names = [n for _, ns in by_arg for n in ns]
    root = args.scene_root if args.scene_root is not None else drawn_from(by_arg)
    doc = draw_scene_episodes(set_name, names, args.per_scene, args.seed, args.steps,
                              format=args.format, scene_options=_options(args), scene_root=root)
    from ex2_gym.paths import write_atomic

    write_atomic(args.out, json.dumps(doc, indent=1) + "\n")
    where = ""
    if doc.get("scene_paths") == "relative":
        where = f"; its scenes are named relative to {root}: run it with ex2-bench --scene-root {root}"
    print(f"wrote {args.out}: {len(doc['episodes'])} episodes in {len(names)} scenes, "
          f"checksum {doc['checksum'][:12]}{where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
