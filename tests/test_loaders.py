"""Dataset loaders: each format, written here in its own layout, loads into the same Scene."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import scene_files as sf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ex2_gym  # noqa: F401
from ex2_gym.scenes.labels import LabelMap, normalise, read_mapping
from ex2_gym.scenes.loaders import LoadOptions, SceneLoadError, detect_format, find_scenes, load_dataset_scene
from ex2_gym.scenes.loaders.common import read_ply
from ex2_gym.scenes.loaders.hm3d import category_table as hm3d_category_table
from ex2_gym.scenes.loaders.hm3d import parse_semantic_txt
from ex2_gym.scenes.loaders.matterport import parse_house
from ex2_gym.scenes.loaders.meshfile import read_obj
from ex2_gym.scenes.loaders.procthor import SAMPLE_HOUSE, load_procthor, read_houses
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40

SHARED_HOUSE_SHA256 = "727dfc9ea4b2dbd9d518adb15939d17b0753feb4191a38ff51a6c8aae565f949"

WRITERS = {
    "matterport": lambda root: sf.write_matterport_raw(root),
    "matterport-habitat": lambda root: sf.write_matterport_habitat(root),
    "replica": lambda root: sf.write_replica(root),
    "scannet": lambda root: sf.write_scannet(root),
    "hm3d": lambda root: sf.write_hm3d(root),
    "obj": lambda root: sf.write_obj(root / "rooms.obj"),
    "gltf": lambda root: sf.write_glb(root / "rooms.glb"),
}
#: formats whose files carry rooms, and the rooms' types
ROOM_TYPES = {"matterport": ["living_room", "kitchen"], "matterport-habitat": ["living_room", "kitchen"],
              "hm3d": ["region", "region"], "scannet": ["living_room_lounge"]}


def _faces_of(scene, inst_id):
    return scene.vertices[scene.faces[scene.face_instance == inst_id]].reshape(-1, 3)


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_each_format_loads_instances_categories_rooms_and_axes_exactly(tmp_path, fmt):
    main = WRITERS[fmt](tmp_path)
    detected, _, _ = detect_format(main)
    assert detected == fmt
    scene, report = load_dataset_scene(main, cache=False)
    assert report.format == fmt and scene.source == fmt
    # one instance per object, in the dataset's order, with its category and raw label
    assert [i.category_name for i in scene.instances] == [o.mpcat40 for o in sf.OBJECTS]
    raw = {"hm3d": list(sf.HM3D_NAMES), "obj": list(sf.MESH_NAMES), "gltf": list(sf.MESH_NAMES),
           "replica": ["floor", "wall", "wall", "chair", "couch", "table"]}  # Replica labels by class
    assert [i.raw_label for i in scene.instances] == raw.get(fmt, [o.label for o in sf.OBJECTS])
    # every face keeps its object: same triangles per object as written, same coordinates (Z up)
    v, tris, obj = sf.triangles()
    assert len(scene.faces) == len(tris) and (scene.face_instance > 0).all()
    for k, o in enumerate(sf.OBJECTS):
        pts = _faces_of(scene, k + 1)
        lo = np.min([b[0] for b in o.boxes], axis=0)
        hi = np.max([b[1] for b in o.boxes], axis=0)
        np.testing.assert_allclose(pts.min(axis=0), lo, atol=1e-5)
        np.testing.assert_allclose(pts.max(axis=0), hi, atol=1e-5)
    assert scene.navmap.floor_z == pytest.approx(0.0, abs=1e-6)
    assert [r.type for r in scene.rooms] == ROOM_TYPES.get(fmt, [])
    if fmt in ("matterport", "matterport-habitat", "hm3d"):
        assert [i.room for i in scene.instances] == [o.room for o in sf.OBJECTS]
    if fmt.startswith("matterport"):
        assert [r.footprint for r in scene.rooms] == [((x0, y0), (x1, y0), (x1, y1), (x0, y1))
                                                      for x0, y0, x1, y1 in sf.ROOMS]
    # both rooms are reachable through the doorway
    assert scene.navigable_area > 10.0


@pytest.mark.parametrize("fmt", ["matterport-habitat", "hm3d"])
def test_appearance_comes_from_the_textured_glb_beside_the_semantic_mesh(tmp_path, fmt):
    scene, report = load_dataset_scene(WRITERS[fmt](tmp_path), cache=False)
    assert any(f.endswith(".glb") and "semantic" not in f for f in report.files)
    for k, o in enumerate(sf.OBJECTS):
        rgb = scene.materials[scene.face_material[scene.face_instance == k + 1]][:, :3]
        right = np.abs(rgb - np.asarray(o.rgb) / 255.0).max(axis=1) <= 1 / 62
        # a box's bottom face lies on the floor's top face: both are nearest, either colour is right
        assert right.mean() >= 0.9, o.label


def test_without_the_textured_glb_surfaces_get_a_colour_per_category(tmp_path):
    scene, report = load_dataset_scene(sf.write_hm3d(tmp_path, textured=False), cache=False)
    assert any("colour per category" in n for n in report.notes)
    chair = scene.materials[scene.face_material[scene.face_instance == 4]][:, :3]
    assert len(np.unique(chair, axis=0)) == 1


def test_vertex_colours_become_the_appearance(tmp_path):
    scene, _ = load_dataset_scene(sf.write_scannet(tmp_path), cache=False)
    chair = next(i for i in scene.instances if i.category_name == "chair")
    rgb = scene.materials[scene.face_material[scene.face_instance == chair.id]][:, :3]
    np.testing.assert_allclose(rgb, np.broadcast_to(np.asarray(sf.OBJECTS[3].rgb) / 255.0, rgb.shape), atol=1 / 62)


def test_replica_quads_split_into_two_labelled_triangles(tmp_path):
    main = sf.write_replica(tmp_path)
    ply = read_ply(main, face_properties=("object_id",))
    assert ply.polygons.shape[1] == 4
    scene, _ = load_dataset_scene(main, cache=False)
    assert len(scene.faces) == 2 * len(ply.polygons)
    # object ids 0..2 are in id_to_label but own no face: the instance table is compacted
    assert len(scene.instances) == len(sf.OBJECTS)


def test_scannet_without_the_tsv_uses_nyu40_labels_then_names(tmp_path):
    main = sf.write_scannet(tmp_path / "a", table=False, labels_ply=True)
    scene, report = load_dataset_scene(main, cache=False)
    assert [i.category_name for i in scene.instances] == [o.mpcat40 for o in sf.OBJECTS]
    assert any(f.endswith(".labels.ply") for f in report.files)
    names_only, report = load_dataset_scene(sf.write_scannet(tmp_path / "b", table=False), cache=False)
    assert [i.category_name for i in names_only.instances] == [o.mpcat40 for o in sf.OBJECTS]
    assert not any(f.endswith((".labels.ply", ".tsv")) for f in report.files)


def test_scannet_reads_its_label_table_as_distributed(tmp_path):
    """The official table has a row with an empty mpcat40index (furnace) and rows whose index
    and name disagree (coat rack: 3, chair, named shelving): the scan loads, the empty row maps
    to misc, the name wins, and both are in the load report; CRLF line ends read too."""
    main = sf.write_scannet(tmp_path)
    table = tmp_path / "scannetv2-labels.combined.tsv"
    rows = table.read_text().splitlines()
    rows[4] = rows[4].replace("\tchair\t3", "\tsofa\t3")  # chair's row: index 3, name sofa
    rows += ["99\tfurnace\tfurnace\t1\t39\t\t\t\t\t\t\t\t\t\t\t\t",
             "100\tcoat rack\tcoat rack\t1\t39\t\t\t\t\t\t\t\t\t\t\tshelving\t3"]
    table.write_bytes(("\r\n".join(rows) + "\r\n").encode())
    scene, report = load_dataset_scene(main, cache=False)
    assert {i.raw_label: i.category_name for i in scene.instances}["chair"] == "sofa"
    notes = "\n".join(report.notes)
    assert "'furnace' has mpcat40index '', not a category: mapped to misc" in notes
    assert "'coat rack' has mpcat40index 3 (chair) but mpcat40 'shelving': mapped to 'shelving'" in notes
    from ex2_gym.scenes.loaders.scannet import read_label_table

    t = read_label_table(table)
    assert t["furnace"] == CATEGORY_INDEX["misc"] and t["coat rack"] == CATEGORY_INDEX["shelving"]
    (tmp_path / "bad.tsv").write_text("a\tb\n1\t2\n")
    with pytest.raises(SceneLoadError, match="expected the columns 'raw_category' and 'mpcat40index'"):
        read_label_table(tmp_path / "bad.tsv")


def test_hm3d_reads_colours_from_the_texture_and_counts_unknown_names(tmp_path):
    main = sf.write_hm3d(tmp_path)
    scene, report = load_dataset_scene(main, cache=False)
    assert report.misc_labels == {"blorpt": 1}
    assert report.unlabeled_faces == 0
    assert len(scene.rooms) == 2


def test_hm3d_names_map_through_hm3ds_own_table_before_the_rules(tmp_path):
    """HM3D's annotators typed ``chiar`` and ``bathtube``: its category table maps them, the
    generic rules would not; a user's mapping still comes first; a name in neither is misc."""
    txt = tmp_path / "x.semantic.txt"
    txt.write_text('HM3D Semantic Annotations\n1,FF0000,"chiar",0\n2,00FF00,"bathtube",0\n'
                   '3,0000FF,"cabient",1\n4,FFFF00,"blorpt",1\n')
    _, table = parse_semantic_txt(txt, LabelMap().with_table(hm3d_category_table()))
    assert [MPCAT40[i.category] for i in table] == ["chair", "bathtub", "cabinet", "misc"]
    assert LabelMap().category("chiar") == CATEGORY_INDEX["misc"]  # the rules alone miss it
    _, mine = parse_semantic_txt(txt, LabelMap({"chiar": "sofa"}).with_table(hm3d_category_table()))
    assert MPCAT40[mine[0].category] == "sofa"
    from ex2_gym.scenes.loaders.hm3d import CATEGORY_TABLE

    assert (CATEGORY_TABLE.parent / "LICENSE").read_text().startswith("MIT License")


def test_obj_objects_sharing_a_material_stay_separate(tmp_path):
    v, tris, face_obj, names, rgb = read_obj(sf.write_obj(tmp_path / "rooms.obj"))
    assert names == list(sf.MESH_NAMES)
    assert sorted(np.unique(face_obj)) == list(range(1, len(names) + 1))
    np.testing.assert_allclose(rgb, np.broadcast_to([0.6, 0.6, 0.55], rgb.shape))


def test_name_rules_and_mapping_file(tmp_path):
    m = LabelMap()
    cases = {"Couch.001": "sofa", "lamp": "lighting", "Painting_3": "picture", "dresser": "chest_of_drawers",
             "kitchen cabinet": "cabinet", "ArmChair": "chair", "coffee table": "table", "TVStand": "furniture",
             "chairs": "chair", "tv-screen": "tv_monitor", "unknown": "unlabeled", "zorblax": "misc"}
    assert {k: MPCAT40[m.category(k)] for k in cases} == cases
    assert m.misc == {"zorblax": 1}
    assert normalise("OfficeChair_02.001") == "office chair"
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"Zorblax": "plant", "couch": "seating"}))
    user = LabelMap(read_mapping(mapping))
    assert MPCAT40[user.category("zorblax.002")] == "plant" and MPCAT40[user.category("Couch")] == "seating"
    csv_map = tmp_path / "map.csv"
    csv_map.write_text("name,category\nzorblax,plant\n")
    assert read_mapping(csv_map) == {"zorblax": "plant"}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"zorblax": "plants"}))
    with pytest.raises(ValueError, match=r"bad\.json.*'plants'.*not an mpcat40 name"):
        read_mapping(bad)


def test_mapping_file_applies_through_the_loader_and_the_cache_key(tmp_path):
    main = sf.write_obj(tmp_path / "rooms.obj")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"couch": "seating"}))
    plain, _ = load_dataset_scene(main)
    mapped, _ = load_dataset_scene(main, options=LoadOptions(mapping=str(mapping)))
    assert plain.instances[4].category_name == "sofa" and mapped.instances[4].category_name == "seating"


# -- ProcTHOR -----------------------------------------------------------------------------
def _procthor_objects(objs):
    for o in objs:
        yield o
        yield from _procthor_objects(o.get("children", []) or [])


def test_bundled_procthor_house_is_the_shared_file_byte_for_byte():
    assert hashlib.sha256(SAMPLE_HOUSE.read_bytes()).hexdigest() == SHARED_HOUSE_SHA256
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor" / SAMPLE_HOUSE.name
    if shared.is_file():
        assert shared.read_bytes() == SAMPLE_HOUSE.read_bytes()


def test_procthor_house_has_its_10_rooms_and_every_object_placed():
    from ex2_gym.scenes.loaders.procthor import ASSET_DATABASE, OBJECT_TYPES, read_asset_database

    house = json.loads(SAMPLE_HOUSE.read_text())
    scene, report = load_procthor(SAMPLE_HOUSE)
    assert len(scene.rooms) == 10
    assert sorted(r.type for r in scene.rooms) == sorted(["kitchen"] + ["living_room"] * 3 + ["bedroom"] * 3
                                                        + ["bathroom"] * 3)
    for room, src in zip(scene.rooms, house["rooms"]):
        assert room.footprint == tuple((p["x"], p["z"]) for p in src["floorPolygon"])
    objs = list(_procthor_objects(house["objects"]))
    assert len(objs) == 177
    placed = scene.instances[-len(objs):]
    assert [i.raw_label for i in placed] == [o["id"].split("|")[0] for o in objs]
    assert all(i.category_name == OBJECT_TYPES[i.raw_label] for i in placed)
    assert report.misc_labels == {}
    db = read_asset_database(str(ASSET_DATABASE))
    for inst, o in zip(placed, objs):
        pts = _faces_of(scene, inst.id)
        assert len(pts), o["id"]
        rot = o["rotation"]
        if abs(rot["x"]) > 1 or abs(rot["z"]) > 1:
            continue  # tipped over (a baseball bat lying down): its box is not axis-aligned
        sx, sy, sz = db[o["assetId"]][1]
        centre = np.array([o["position"]["x"], o["position"]["z"], o["position"]["y"]])
        # back into the asset's frame: Unity turns +z towards +x for a positive y rotation
        t = np.radians(rot["y"])
        d = pts - centre
        local = np.stack([np.cos(t) * d[:, 0] - np.sin(t) * d[:, 1], np.sin(t) * d[:, 0] + np.cos(t) * d[:, 1],
                          d[:, 2]], axis=1)
        half = np.array([sx, sz, sy]) / 2
        np.testing.assert_allclose(local.max(axis=0), half, atol=1e-3, err_msg=o["id"])
        np.testing.assert_allclose(local.min(axis=0), -half, atol=1e-3, err_msg=o["id"])
    # the agent's start pose in the house metadata is navigable
    pos = house["metadata"]["agent"]["position"]
    r, c = scene.navmap.world_to_cell(pos["x"], pos["z"])
    assert scene.navmap.navigable()[r, c]
    counts = scene.category_counts()
    assert counts["door"] == len(house["doors"]) and counts["window"] == len(house["windows"])


def test_procthor_jsonl_collection_expands_to_houses(tmp_path):
    import gzip

    text = json.dumps(json.loads(SAMPLE_HOUSE.read_text()))  # one house per line
    path = tmp_path / "train.jsonl.gz"
    path.write_bytes(gzip.compress((text + "\n" + text + "\n").encode()))
    assert len(read_houses(path)) == 2
    names = find_scenes(path)
    assert names == [f"{path}#0", f"{path}#1"]
    scene, _ = load_dataset_scene(names[1])
    assert scene.name == "train#1" and len(scene.rooms) == 10
    with pytest.raises(SceneLoadError, match="out of range"):
        load_dataset_scene(f"{path}#5")


def test_procthor_missing_asset_names_the_object_and_the_fix(tmp_path):
    house = json.loads(SAMPLE_HOUSE.read_text())
    house["objects"][0]["assetId"] = "No_Such_Asset"
    path = tmp_path / "house.json"
    path.write_text(json.dumps(house))
    with pytest.raises(SceneLoadError, match=r"house\.json.*'No_Such_Asset'.*assets=PATH"):
        load_dataset_scene(path, cache=False)


def test_episode_of_explore_explain_runs_on_the_procthor_house():
    env = gym.make("ExploreExplain-v0", scene=str(SAMPLE_HOUSE), width=64, height=64, sensors=("rgb", "depth",
                                                                                               "semantic"))
    obs, info = env.reset(seed=3)
    env.action_space.seed(3)
    assert info["scene"] == "procthor_train_1"
    seen = set()
    for _ in range(60):
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        seen |= set(np.unique(obs["semantic"]).tolist())
        assert obs["rgb"].shape == (64, 64, 3) and not (term or trunc)
    assert info["area_seen"] > 0
    assert {MPCAT40.index("wall"), MPCAT40.index("floor")} <= seen
    env.close()
    explicit = gym.make("ExploreExplain-v0", scene=str(SAMPLE_HOUSE), format="procthor", width=32, height=32)
    explicit.reset(seed=0)
    explicit.close()


def test_env_on_a_folder_of_scans_draws_scenes_from_the_collection(tmp_path):
    sf.write_scannet(tmp_path / "a", scan="scene0001_00")
    sf.write_scannet(tmp_path / "b", scan="scene0002_00")
    env = gym.make("ExploreExplain-v0", scene=str(tmp_path), width=32, height=32)
    assert len(env.unwrapped.scene_names) == 2
    seen = {env.reset(seed=s)[1]["scene"] for s in range(8)}
    assert seen == {"scene0001_00", "scene0002_00"}
    env.close()


def test_a_folder_of_loose_obj_files_names_the_format_to_pass(tmp_path):
    from ex2_gym.scenes import resolve_scene_names

    (tmp_path / "rooms").mkdir()
    sf.write_obj(tmp_path / "rooms" / "a.obj")
    sf.write_obj(tmp_path / "rooms" / "b.obj")
    with pytest.raises(SceneLoadError, match=r"holds 2 \.obj file\(s\) \(a\.obj, b\.obj\).*--format obj"):
        resolve_scene_names(str(tmp_path / "rooms"))
    assert len(resolve_scene_names(str(tmp_path / "rooms"), format="obj")) == 2
    (tmp_path / "empty").mkdir()
    with pytest.raises(SceneLoadError, match=r"no scenes found below this folder.*Or pass format="):
        resolve_scene_names(str(tmp_path / "empty"))


# -- CLI ----------------------------------------------------------------------------------
def test_ex2_scene_info_and_preview_on_the_procthor_house(tmp_path, capsys):
    from ex2_gym.scene_cli import main

    assert main(["info", str(SAMPLE_HOUSE)]) == 0
    out = capsys.readouterr().out
    assert "(procthor)" in out and "rooms       10" in out and "navigable" in out and "mapped to misc: none" in out
    assert "271" in out  # instances
    assert main(["info", str(SAMPLE_HOUSE), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["rooms"]) == 10 and doc["instances_per_category"]["chair"] == 13
    share = doc["pixel_share"]  # what the agent sees, by pixels, not by instance count
    assert abs(sum(share.values()) - 1.0) < 0.01 and next(iter(share)) == "wall" and share["floor"] > 0.1
    assert "in view     wall " in out
    png = tmp_path / "p.png"
    assert main(["preview", str(SAMPLE_HOUSE), "-o", str(png), "--size", "64"]) == 0
    assert png.stat().st_size > 20_000


def test_ex2_scene_info_on_a_procedural_house(capsys):
    from ex2_gym.scene_cli import main

    assert main(["info", "test/03"]) == 0
    assert "test/03  (procedural-v1)" in capsys.readouterr().out


def test_ex2_scene_info_lists_misc_labels(tmp_path, capsys):
    from ex2_gym.scene_cli import main

    assert main(["info", str(sf.write_hm3d(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "(hm3d)" in out and "'blorpt'" in out


def test_ex2_scene_bad_input_is_a_clear_message(tmp_path, capsys):
    from ex2_gym.scene_cli import main

    (tmp_path / "x.txt").write_text("hello")
    assert main(["info", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err
    assert "x.txt: unrecognised scene file" in err and "Traceback" not in err


def test_episode_sets_on_dataset_scenes_run_in_ex2_bench(tmp_path, monkeypatch, capsys):
    import shutil
    import subprocess
    import sys

    from ex2_gym.evaluation.episodes import load_episode_set
    from ex2_gym.scene_cli import main

    data = tmp_path / "data"
    sf.write_scannet(data / "a", scan="scene0001_00")
    sf.write_scannet(data / "b", scan="scene0002_00", table=False)
    out = tmp_path / "set.json"
    assert main(["episodes", str(data), "-o", str(out), "--per-scene", "2", "--steps", "40", "--seed", "5"]) == 0
    doc, episodes = load_episode_set(str(out))
    assert len(episodes) == 4 and doc["generator"].startswith("datasets-v") and doc["steps"] == 40
    # scenes are named relative to the folder they were drawn from: no machine's paths in the set
    assert {e.scene for e in episodes} == {"a/scans/scene0001_00/scene0001_00_vh_clean_2.ply",
                                        "b/scans/scene0002_00/scene0002_00_vh_clean_2.ply"}
    assert str(tmp_path) not in out.read_text()
    assert main(["episodes", str(data), "-o", str(out)]) == 2  # never overwritten
    moved = tmp_path / "elsewhere" / "scannet"
    shutil.copytree(data, moved)  # the same scenes on "another machine"

    def bench(*extra, env=None):
        return subprocess.run([sys.executable, "-m", "ex2_gym.evaluation.cli", "--agent", "baselines.random", "--split",
                               str(out), *extra], capture_output=True, text=True, timeout=600, env=env,
                              cwd=Path(__file__).resolve().parents[1])

    res = bench("--out", str(tmp_path / "run"))
    assert res.returncode == 2 and "pass --scene-root DIR" in res.stderr and "Traceback" not in res.stderr
    res = bench("--out", str(tmp_path / "run"), "--scene-root", str(tmp_path))
    assert res.returncode == 2 and "is not under the scene root" in res.stderr
    res = bench("--out", str(tmp_path / "run"), "--scene-root", str(moved))
    assert res.returncode == 0, res.stderr
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert results["episodes"] == 4 and results["summary"]["area"]["mean"] > 0
    import os

    res = bench("--out", str(tmp_path / "run2"), env=os.environ | {"EX2_SCENE_ROOT": str(data)})
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "run2" / "results.json").read_text())["summary"] == results["summary"]

    # its submission replays from the moved copy, found through score's own --scene-root
    from ex2_gym.evaluation.cli import main as bench_main

    sub = tmp_path / "run.ex2sub"
    assert bench_main(["submit", str(tmp_path / "run"), "-o", str(sub), "--split", str(out)]) == 0
    monkeypatch.delenv("EX2_SCENE_ROOT", raising=False)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exited:
        bench_main(["score", str(sub), "--split", str(out), "--out", str(tmp_path / "replay")])
    assert exited.value.code == 2 and "pass --scene-root DIR" in capsys.readouterr().err
    assert bench_main(["score", str(sub), "--split", str(out), "--scene-root", str(moved),
                       "--out", str(tmp_path / "replay")]) == 0
    replayed = json.loads((tmp_path / "replay" / "results.json").read_text())
    assert replayed["summary"] == results["summary"]


def test_a_set_names_its_scenes_relative_to_the_folder_they_were_given_in(tmp_path, capsys):
    """``ex2-scene episodes``'s default scene root is the folder the scenes were given in: a
    folder argument itself (however many scenes are below it), or a scene's own folder (a
    file, or a folder that is one scan); the printed ``--scene-root`` is that folder."""
    from ex2_gym.evaluation.episodes import load_episode_set
    from ex2_gym.scene_cli import main

    data = tmp_path / "data"
    sf.write_scannet(data / "a", scan="scene0001_00")
    scan = data / "a" / "scans" / "scene0001_00"
    for i, (argument, scene, root) in enumerate([
            (data, "a/scans/scene0001_00/scene0001_00_vh_clean_2.ply", data),
            (scan / "scene0001_00_vh_clean_2.ply", "scene0001_00_vh_clean_2.ply", scan),
            (scan, "scene0001_00", scan.parent)]):
        out = tmp_path / f"set{i}.json"
        capsys.readouterr()
        assert main(["episodes", str(argument), "-o", str(out), "--per-scene", "1", "--steps", "10"]) == 0
        assert capsys.readouterr().out.endswith(f"run it with ex2-bench --scene-root {root}\n")
        _, episodes = load_episode_set(str(out))
        assert [e.scene for e in episodes] == [scene]


# -- errors -------------------------------------------------------------------------------
def test_missing_companion_files_are_named(tmp_path):
    main = sf.write_matterport_raw(tmp_path)
    main.with_suffix(".house").unlink()
    with pytest.raises(SceneLoadError, match=r"2azQ1b91cZZ\.house: missing companion \.house file"):
        load_dataset_scene(main, cache=False)
    rep = sf.write_replica(tmp_path / "r")
    (rep.parent / "info_semantic.json").unlink()
    with pytest.raises(SceneLoadError, match=r"info_semantic\.json: missing"):
        load_dataset_scene(rep, cache=False)
    hm = sf.write_hm3d(tmp_path / "h")
    hm.with_name("TEEsavR23oF.semantic.txt").unlink()
    with pytest.raises(SceneLoadError, match=r"semantic\.txt: missing"):
        load_dataset_scene(hm, cache=False)
    sn = sf.write_scannet(tmp_path / "s")
    (sn.parent / "scene0000_00.aggregation.json").unlink()
    with pytest.raises(SceneLoadError, match=r"aggregation\.json: missing"):
        load_dataset_scene(sn, cache=False)


def test_wrong_ply_headers_are_named(tmp_path):
    bad = tmp_path / "house_segmentations"
    bad.mkdir()
    (bad / "x.ply").write_bytes(b"plx\nformat ascii 1.0\n")
    (bad / "x.house").write_text(sf.house_text("x"))
    with pytest.raises(SceneLoadError, match=r"x\.ply: wrong PLY header.*'ply'"):
        load_dataset_scene(bad / "x.ply", cache=False)
    rep = sf.write_replica(tmp_path / "r")  # a PLY without the face property the format needs
    v, tris, _ = sf.triangles()
    from plyfile import PlyData

    PlyData([sf._vertex_element(v, np.zeros(len(v), int)), sf._face_element(tris, {})]).write(str(rep))
    with pytest.raises(SceneLoadError, match=r"wrong PLY header: face properties.*object_id"):
        load_dataset_scene(rep, cache=False)
    (tmp_path / "t.house").write_text("ASCII 1.0\n")
    with pytest.raises(SceneLoadError, match=r"t\.house: wrong header.*'ASCII 1\.1'"):
        parse_house(tmp_path / "t.house")


def test_out_of_range_indices_are_named(tmp_path):
    rep = sf.write_replica(tmp_path)
    info = rep.parent / "info_semantic.json"
    doc = json.loads(info.read_text())
    doc["id_to_label"] = doc["id_to_label"][:5]
    info.write_text(json.dumps(doc))
    with pytest.raises(SceneLoadError, match=r"object_id 8 out of range.*0\.\.4"):
        load_dataset_scene(rep, cache=False)
    obj = tmp_path / "bad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(SceneLoadError, match=r"bad\.obj: face 1 indexes a vertex outside 1\.\.3"):
        load_dataset_scene(obj, cache=False)
    hab = sf.write_matterport_habitat(tmp_path / "m")
    house = hab.with_name("2azQ1b91cZZ.house")
    kept = [line for line in house.read_text().splitlines() if not line.startswith(("O 5 ", "E 5 "))]
    house.write_text("\n".join(kept) + "\n")
    with pytest.raises(SceneLoadError, match="object_id 5 out of range"):
        load_dataset_scene(hab, cache=False)


def test_nan_vertices_empty_meshes_and_no_floor_are_named(tmp_path):
    nan = tmp_path / "nan.obj"
    nan.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneLoadError, match=r"nan\.obj: vertex 0 has NaN"):
        load_dataset_scene(nan, cache=False)
    empty = tmp_path / "empty.obj"
    empty.write_text("o nothing\nv 0 0 0\n")
    with pytest.raises(SceneLoadError, match=r"empty\.obj: empty mesh"):
        load_dataset_scene(empty, cache=False)
    small = tmp_path / "table.obj"  # a lone table top: no floor to stand on
    small.write_text("o table\nv 0 0.7 0\nv 0.3 0.7 0\nv 0.3 0.7 -0.3\nv 0 0.7 -0.3\nf 1 2 3 4\n")
    with pytest.raises(SceneLoadError, match=r"table\.obj: no navigable floor.*up='y'"):
        load_dataset_scene(small, cache=False)


def test_nothing_is_cached_from_a_failed_load(tmp_path, monkeypatch):
    monkeypatch.setenv("EX2_GYM_CACHE", str(tmp_path / "cache"))
    nan = tmp_path / "nan.obj"
    nan.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneLoadError):
        load_dataset_scene(nan)
    assert not (tmp_path / "cache").exists() or not any(p.is_file() for p in (tmp_path / "cache").rglob("*"))
    good = sf.write_obj(tmp_path / "rooms.obj")
    load_dataset_scene(good)
    cached = sorted(p.suffix for p in (tmp_path / "cache").rglob("*") if p.is_file())
    assert cached == [".ex2scene", ".json"]
    # an edited file is reloaded, not served stale from the cache
    text = good.read_text().replace("o Couch", "o Dresser")
    good.write_text(text)
    os.utime(good, ns=(good.stat().st_atime_ns, good.stat().st_mtime_ns + 10**9))
    again, _ = load_dataset_scene(good)
    assert again.instances[4].category_name == "chest_of_drawers"


def test_unrecognised_paths_and_formats(tmp_path):
    with pytest.raises(SceneLoadError, match="no such file"):
        detect_format(tmp_path / "nope.glb")
    with pytest.raises(SceneLoadError, match="format='nope': unknown"):
        detect_format(tmp_path, "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SceneLoadError, match="no scene found"):
        detect_format(tmp_path / "empty")
    with pytest.raises(ValueError, match="up='x'"):
        LoadOptions(up="x")


# -- property tests: malformed input raises the documented error, never something else ----
_settings = settings(max_examples=60, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])
_tokens = st.lists(st.sampled_from(["R", "S", "V", "C", "O", "E", "H", "0", "1", "-1", "2.5", "x", "#", "1e9",
                                    "nan", "chair", ""]), max_size=20).map(" ".join)


@_settings
@given(lines=st.lists(_tokens, max_size=12), header=st.sampled_from(["ASCII 1.1", "ASCII 1.0", ""]))
def test_house_parser_raises_only_scene_load_errors(tmp_path, lines, header):
    path = tmp_path / "h.house"
    path.write_text("\n".join([header, *lines]))
    try:
        parse_house(path)
    except SceneLoadError:
        pass


@_settings
@given(rows=st.lists(st.lists(st.sampled_from(["1", "x", "9D7D2A", "GGGGGG", '"chair"', "-3", "", "a,b"]),
                              max_size=6).map(",".join), max_size=8),
       header=st.sampled_from(["HM3D Semantic Annotations", "HM3D", ""]))
def test_hm3d_txt_parser_raises_only_scene_load_errors(tmp_path, rows, header):
    path = tmp_path / "x.semantic.txt"
    path.write_text("\n".join([header, *rows]))
    try:
        parse_semantic_txt(path, LabelMap())
    except SceneLoadError:
        pass


@_settings
@given(body=st.lists(st.lists(st.sampled_from(["v", "f", "o", "g", "usemtl", "1", "-1", "0", "2/3", "x", "1e40",
                                               "-7", "3//4"]), max_size=6).map(" ".join), max_size=20))
def test_obj_loader_raises_only_scene_load_errors(tmp_path, body):
    path = tmp_path / "m.obj"
    path.write_text("\n".join(body))
    try:
        load_dataset_scene(path, cache=False)
    except SceneLoadError:
        pass


@_settings
@given(tail=st.binary(max_size=300), header=st.sampled_from([
    b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nproperty int object_id\n"
    b"end_header\n", b"ply\nformat ascii 1.0\n", b"ply\n", b"garbage"]))
def test_ply_reader_raises_only_scene_load_errors(tmp_path, tail, header):
    path = tmp_path / "p.ply"
    path.write_bytes(header + tail)
    try:
        read_ply(path, face_properties=("object_id",))
    except SceneLoadError:
        pass


_json = st.recursive(st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True) | st.text(max_size=5),
                     lambda children: st.lists(children, max_size=4) | st.dictionaries(
                         st.sampled_from(["rooms", "walls", "objects", "doors", "windows", "id", "floorPolygon",
                                          "polygon", "x", "y", "z", "roomId", "assetId", "position", "holePolygon",
                                          "wall0", "children", "rotation", "roomType"]), children, max_size=6),
                     max_leaves=30)


@_settings
@given(doc=_json)
def test_procthor_loader_raises_only_scene_load_errors(tmp_path, doc):
    path = tmp_path / "h.json"
    path.write_text(json.dumps(doc))
    try:
        load_dataset_scene(path, cache=False)
    except SceneLoadError:
        pass


def _tiny_house() -> dict:
    """A one-room ProcTHOR house (4 x 3 m, a door and a window, a chair with a book on it)."""
    poly = [{"x": 0.0, "y": 0, "z": 0.0}, {"x": 0.0, "y": 0, "z": 3.0}, {"x": 4.0, "y": 0, "z": 3.0},
            {"x": 4.0, "y": 0, "z": 0.0}]
    walls = []
    for a, b in zip(poly, poly[1:] + poly[:1]):
        wid = f"wall|1|{a['x']:.2f}|{a['z']:.2f}|{b['x']:.2f}|{b['z']:.2f}"
        walls.append({"id": wid, "roomId": "room|1", "polygon": [a, b, {**a, "y": 2.5}, {**b, "y": 2.5}]})
    return {"rooms": [{"id": "room|1", "roomType": "Bedroom", "floorPolygon": poly}], "walls": walls,
            "doors": [{"id": "door|1|2", "assetId": "Doorway_1", "wall0": walls[0]["id"], "wall1": None,
                       "holePolygon": [{"x": 1.0, "y": 0, "z": 0}, {"x": 2.0, "y": 2.1, "z": 0}], "openness": 0}],
            "windows": [{"id": "window|1|0", "assetId": "Window_1", "wall0": walls[2]["id"],
                         "holePolygon": [{"x": 1.0, "y": 0.8, "z": 0}, {"x": 2.0, "y": 1.8, "z": 0}]}],
            "objects": [{"id": "Chair|1|0", "assetId": "Chair_002_1", "position": {"x": 2.0, "y": 0.48, "z": 1.5},
                         "rotation": {"x": 0, "y": 30, "z": 0},
                         "children": [{"id": "Book|surface|1|1", "assetId": "Book_17",
                                       "position": {"x": 2.0, "y": 0.98, "z": 1.5}, "rotation": {"y": 0}}]}]}


def test_tiny_procthor_house_loads(tmp_path):
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(_tiny_house()))
    scene, _ = load_dataset_scene(path, cache=False)
    assert [r.type for r in scene.rooms] == ["bedroom"]
    assert [i.raw_label for i in scene.instances][-2:] == ["Chair", "Book"]
    assert scene.category_counts()["door"] == 1 and scene.category_counts()["window"] == 1


def _paths(doc, prefix=()):
    """Every (path, value) in a JSON document."""
    yield prefix, doc
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield from _paths(v, (*prefix, k))


_TINY_PATHS = [p for p, _ in _paths(_tiny_house()) if p]


@_settings
@given(where=st.sampled_from(_TINY_PATHS), value=_json)
def test_procthor_loader_on_a_corrupted_house_raises_only_scene_load_errors(tmp_path, where, value):
    doc = _tiny_house()
    node = doc
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] = value
    path = tmp_path / "h.json"
    path.write_text(json.dumps(doc))
    try:
        load_dataset_scene(path, cache=False)
    except SceneLoadError:
        pass


@_settings
@given(data=st.data())
def test_ply_loader_on_corrupted_bytes_raises_only_scene_load_errors(tmp_path, data):
    main = tmp_path / "room_0" / "habitat" / "mesh_semantic.ply"
    if not main.exists():
        sf.write_replica(tmp_path)
        (tmp_path / "good.ply").write_bytes(main.read_bytes())
    raw = bytearray((tmp_path / "good.ply").read_bytes())
    for _ in range(data.draw(st.integers(1, 8))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(len(raw) // 2, len(raw)))
    main.write_bytes(bytes(raw[:cut]))
    try:
        load_dataset_scene(main, cache=False)
    except SceneLoadError:
        pass


def test_a_floor_whose_faces_point_down_is_still_the_floor(tmp_path):
    """A common export bug: the floor's winding is reversed. The floor must be found at z = 0
    (not on the table or couch tops) and the room must be as navigable as the correct mesh."""
    def write(path, flip):
        v, tris, obj = sf.triangles()
        lines = []
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
        for k, name in enumerate(sf.MESH_NAMES):
            lines.append(f"o {name}")
            for a, b, c in tris[obj == k]:
                lines.append(f"f {a + 1} {c + 1} {b + 1}" if flip and k == 0 else f"f {a + 1} {b + 1} {c + 1}")
        path.write_text("\n".join(lines) + "\n")
        return path

    good, _ = load_dataset_scene(write(tmp_path / "good.obj", False), options=LoadOptions(up="z"))
    bad, _ = load_dataset_scene(write(tmp_path / "bad.obj", True), options=LoadOptions(up="z"))
    assert abs(bad.navmap.floor_z) < 0.02 and abs(good.navmap.floor_z) < 0.02
    area = lambda s: s.navmap.navigable().sum() * s.navmap.cell ** 2  # noqa: E731
    assert area(bad) == pytest.approx(area(good), rel=0.02) and area(bad) > 10.0


def test_two_storeys_load_the_lowest_even_when_the_upper_one_is_larger(tmp_path):
    """The docs promise the lowest storey: a 26 m² ground floor under an 84 m² upper storey."""
    v, tris, obj = sf.triangles()
    upper = v * np.array([1.8, 1.8, 1.0]) + np.array([0.0, 0.0, 3.0])
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.concatenate([v, upper])]
    for storey, offset in ((0, 0), (1, len(v))):
        for k, name in enumerate(sf.MESH_NAMES):
            lines.append(f"o {name}_{storey}")
            lines += [f"f {a + 1 + offset} {b + 1 + offset} {c + 1 + offset}" for a, b, c in tris[obj == k]]
    path = tmp_path / "two.obj"
    path.write_text("\n".join(lines) + "\n")
    scene, _ = load_dataset_scene(path, options=LoadOptions(up="z"))
    assert abs(scene.navmap.floor_z) < 0.02
    assert 10.0 < scene.navmap.navigable().sum() * scene.navmap.cell ** 2 < 26.0


def test_a_mesh_read_with_the_wrong_up_axis_is_announced(tmp_path):
    import warnings

    path = sf.write_obj(tmp_path / "rooms.obj")  # a Y-up OBJ
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_dataset_scene(path, options=LoadOptions(up="y"), cache=False)  # right: no warning
    with pytest.warns(UserWarning, match="wrong up axis: its largest flat level covers"), \
            pytest.warns(UserWarning, match="navigable floor is split"):  # a wall read as the floor
        load_dataset_scene(path, options=LoadOptions(up="z"), cache=False)


def test_floor_z_outside_the_mesh_is_refused(tmp_path):
    path = sf.write_obj(tmp_path / "rooms.obj")
    with pytest.raises(SceneLoadError, match=r"floor_z=100.0 is outside the mesh's heights"):
        load_dataset_scene(path, options=LoadOptions(floor_z=100.0))


def test_a_procthor_house_without_doors_is_announced(tmp_path):
    house = json.loads(SAMPLE_HOUSE.read_text())
    house["doors"] = []
    path = tmp_path / "closed.json"
    path.write_text(json.dumps(house))
    with pytest.warns(UserWarning, match="no 'doors': every room is closed off"), \
            pytest.warns(UserWarning, match="navigable floor is split into 10 regions"):
        load_procthor(path)


def test_a_scene_edited_on_disk_is_loaded_again_in_the_same_process(tmp_path):
    import time

    from ex2_gym.scenes import load_scene

    path = sf.write_obj(tmp_path / "rooms.obj")
    first = load_scene(str(path))
    assert load_scene(str(path)) is first  # unchanged files: served from memory
    time.sleep(0.01)
    (tmp_path / "rooms.mtl").write_text("newmtl shared\nKd 0.1 0.6 0.1\n")  # only the material changed
    second = load_scene(str(path))
    assert second is not first and not np.array_equal(second.materials, first.materials)


def _two_room_house(door_at: float = 0.5, ids: str = "typed") -> dict:
    """Two 4 x 4 m rooms side by side (x 0-4 and 4-8), each with its own walls along its floor
    polygon, so the two walls of the shared wall line run in opposite directions; a doorway
    ``door_at``..``door_at + 1`` m along the first room's wall (its ``wall0``), and a chair and a
    bed whose ids carry their types (``typed``) or not (other generators' ``2|0``)."""
    def room(k: int, x0: float) -> tuple[dict, list[dict]]:
        poly = [{"x": x0, "y": 0, "z": 0.0}, {"x": x0, "y": 0, "z": 4.0}, {"x": x0 + 4, "y": 0, "z": 4.0},
                {"x": x0 + 4, "y": 0, "z": 0.0}]
        walls = [{"id": f"wall|{k}|{a['x']:.2f}|{a['z']:.2f}|{b['x']:.2f}|{b['z']:.2f}", "roomId": f"room|{k}",
                  "polygon": [a, b, {**a, "y": 2.5}, {**b, "y": 2.5}]} for a, b in zip(poly, poly[1:] + poly[:1])]
        return {"id": f"room|{k}", "roomType": "Bedroom", "floorPolygon": poly}, walls

    (r1, w1), (r2, w2) = room(1, 0.0), room(2, 4.0)
    wall0 = next(w for w in w1 if w["id"] == "wall|1|4.00|4.00|4.00|0.00")  # runs from z 4 to 0
    wall1 = next(w for w in w2 if w["id"] == "wall|2|4.00|0.00|4.00|4.00")  # runs from z 0 to 4
    chair_id, bed_id = ("Chair|1|0", "Bed|2|0") if ids == "typed" else ("2|0", "small|2|0")
    return {"rooms": [r1, r2], "walls": w1 + w2,
            "doors": [{"id": "door|1|2", "assetId": "Doorway_1", "room0": "room|1", "room1": "room|2",
                       "wall0": wall0["id"], "wall1": wall1["id"],
                       "holePolygon": [{"x": door_at, "y": 0, "z": 0}, {"x": door_at + 1.0, "y": 2.1, "z": 0}]}],
            "windows": [],
            "objects": [{"id": chair_id, "assetId": "Chair_002_1", "position": {"x": 1.0, "y": 0.48, "z": 3.0},
                         "rotation": {"y": 0}},
                        {"id": bed_id, "assetId": "Bed_1", "position": {"x": 6.5, "y": 0.5, "z": 2.5},
                         "rotation": {"y": 90}}]}


@pytest.mark.parametrize("door_at", [0.4, 1.5, 2.6])
def test_a_procthor_doorway_opens_both_walls_whichever_way_they_run(tmp_path, door_at):
    import warnings

    from scipy.ndimage import label

    path = tmp_path / "two.json"
    path.write_text(json.dumps(_two_room_house(door_at)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "split into regions" warning
        scene, _ = load_dataset_scene(path, cache=False)
    regions, n = label(scene.navmap.navigable())
    assert n == 1 and scene.navigable_area > 15.0  # both rooms (one is under 13 m² of it), through the doorway
    # the doorway is where wall0 says, 4 - door_at .. 3 - door_at along z, in both walls
    r, c = scene.navmap.world_to_cell(4.0, 4.0 - door_at - 0.5)
    assert scene.navmap.navigable()[r, c]


def test_procthor_objects_take_type_and_room_from_the_asset_database_and_floor_plan(tmp_path):
    path = tmp_path / "untyped.json"
    path.write_text(json.dumps(_two_room_house(ids="untyped")))
    scene, report = load_dataset_scene(path, cache=False)
    placed = {i.raw_label: i for i in scene.instances if i.raw_label in ("Chair", "Bed")}
    assert placed["Chair"].category_name == "chair" and placed["Bed"].category_name == "bed"
    assert (placed["Chair"].room, placed["Bed"].room) == (0, 1)
    assert not any("object id" in n for n in report.notes)


def test_a_walled_up_house_warns_with_its_regions(tmp_path):
    house = _two_room_house()
    house["doors"][0]["wall1"] = None  # the second room's wall keeps no hole
    path = tmp_path / "walled.json"
    path.write_text(json.dumps(house))
    with pytest.warns(UserWarning, match=r"split into 2 regions \(\d+\.\d, \d+\.\d m²\); episodes start in the"):
        load_dataset_scene(path, cache=False)


def test_ex2_scene_info_gives_the_share_of_misc_by_pixels_not_by_instances(tmp_path, capsys):
    """One misc instance (a room shell the name rules do not know) filling most of every view is
    one instance, but most of the pixels: ``info`` says both."""
    from ex2_gym.scene_cli import main

    path = sf.write_obj(tmp_path / "rooms.obj")
    text = path.read_text()
    first = next(line for line in text.splitlines() if line.startswith(("o ", "g ")))
    path.write_text(text.replace(first, first.split()[0] + " blorptshell", 1))  # the first object: the floor
    assert main(["info", str(path), "--up", "y"]) == 0
    out = capsys.readouterr().out
    assert "'blorptshell'" in out and "1 instances, " in out and "% of the pixels in view" in out
    share = int(out.split("1 instances, ")[1].split(" %")[0])
    assert share >= 10  # the floor fills much of every view


def test_a_gltf_whose_buffer_file_is_missing_names_it(tmp_path):
    path = tmp_path / "rooms.gltf"
    path.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "rooms%20data.bin", "byteLength": 8}],
                                "meshes": [], "nodes": [], "scenes": [{"nodes": []}], "scene": 0}))
    with pytest.raises(SceneLoadError, match=r"buffers\[0\] names the file 'rooms%20data.bin', which is not at .*"
                                             r"rooms data.bin; put it beside the .gltf"):
        load_dataset_scene(path, cache=False)
