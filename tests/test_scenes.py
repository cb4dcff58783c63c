from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from ex2_gym.scenes import SceneFileError, cache_dir, house_names, load_scene
from ex2_gym.scenes.procedural import SPLITS, generate_house, parse_house_name
from ex2_gym.scenes.scene import Scene
from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40, OBJECT_CATEGORIES, SPEAKER_CATEGORIES


def test_taxonomy_has_42_rows_and_15_speaker_categories():
    assert len(MPCAT40) == 42 and MPCAT40[0] == "void" and MPCAT40[41] == "unlabeled"
    assert MPCAT40[CATEGORY_INDEX["tv_monitor"]] == "tv_monitor"
    assert len(SPEAKER_CATEGORIES) == 15
    assert set(SPEAKER_CATEGORIES) <= set(OBJECT_CATEGORIES)


def test_splits_have_matterport_sizes():
    assert SPLITS == {"train": 61, "val": 11, "test": 18}
    assert house_names("test")[7] == "test/07"
    with pytest.raises(ValueError, match=r"test/00\.\.test/17"):
        parse_house_name("test/18")
    with pytest.raises(ValueError, match="unknown split"):
        house_names("kitchen")


def _object_counts(scene: Scene) -> dict[str, int]:
    return {k: v for k, v in scene.category_counts().items() if k in OBJECT_CATEGORIES}


def check_house(scene: Scene) -> None:
    """The acceptance counts of a procedural house."""
    assert 3 <= len(scene.rooms) <= 8
    assert 50.0 <= scene.navigable_area <= 300.0, scene.navigable_area
    objects = _object_counts(scene)
    assert sum(objects.values()) >= 25 and len(objects) >= 10, objects
    cats = scene.category_counts()
    for context in ("wall", "floor", "ceiling", "door", "window"):
        assert cats.get(context, 0) >= 1, context
    # every room reachable: each room's interior overlaps the one navigable region
    from ex2_gym.scenes.scene import largest_component

    nav = scene.navmap
    region = largest_component(nav.navigable())
    for room in scene.rooms:
        (x0, y0), _, (x1, y1), _ = room.footprint
        r0, c0 = nav.world_to_cell(x0, y0)
        r1, c1 = nav.world_to_cell(x1, y1)
        assert region[r0:r1, c0:c1].sum() * nav.cell**2 > 1.0, (scene.name, room.type)


def test_a_house_meets_the_counts(house):
    check_house(house)
    assert {"bed", "sofa", "toilet", "chair"} & set(house.category_counts())


def test_rebuild_is_byte_identical(tmp_path):
    a = generate_house("val", 2).save(tmp_path / "a.ex2scene")
    b = generate_house("val", 2).save(tmp_path / "b.ex2scene")
    assert a.read_bytes() == b.read_bytes()


def test_houses_differ_in_layout():
    a, b = generate_house("train", 0), generate_house("train", 1)
    fa = sorted(r.footprint for r in a.rooms)
    fb = sorted(r.footprint for r in b.rooms)
    assert fa != fb


def test_save_load_roundtrip(tmp_path, house):
    path = house.save(tmp_path / "h.ex2scene")
    back = Scene.load(path)
    np.testing.assert_array_equal(back.vertices, house.vertices)
    np.testing.assert_array_equal(back.face_instance, house.face_instance)
    np.testing.assert_array_equal(back.navmap.free, house.navmap.free)
    assert back.instances == house.instances and back.rooms == house.rooms


def _rewrite(path, tmp_path, edit):
    out = tmp_path / "edited.ex2scene"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            dst.writestr(name, edit(name, data))
    return out


def test_reader_rejects_unknown_version(tmp_path, house):
    path = house.save(tmp_path / "h.ex2scene")

    def bump(name, data):
        if name != "meta.json":
            return data
        meta = json.loads(data)
        meta["version"] = 99
        return json.dumps(meta).encode()

    with pytest.raises(SceneFileError, match="'version' is 99"):
        Scene.load(_rewrite(path, tmp_path, bump))


def test_reader_rejects_corrupt_files(tmp_path, house):
    path = house.save(tmp_path / "h.ex2scene")
    truncated = tmp_path / "truncated.ex2scene"
    truncated.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(SceneFileError, match=r"truncated\.ex2scene"):
        Scene.load(truncated)
    junk = tmp_path / "junk.ex2scene"
    junk.write_text("not a scene")
    with pytest.raises(SceneFileError, match="corrupt scene file"):
        Scene.load(junk)

    def nan_vertices(name, data):
        if name != "vertices.npy":
            return data
        import io

        v = np.lib.format.read_array(io.BytesIO(data)).copy()
        v[3, 1] = np.nan
        buf = io.BytesIO()
        np.lib.format.write_array(buf, v)
        return buf.getvalue()

    with pytest.raises(SceneFileError, match="NaN"):
        Scene.load(_rewrite(path, tmp_path, nan_vertices))
    with pytest.raises(SceneFileError, match="no such scene file"):
        Scene.load(tmp_path / "missing.ex2scene")


@pytest.mark.parametrize("edit, message", [
    (lambda m: m["instances"][0].update(id=1.7), r"field 'instances\[0\]\.id' is 1\.7; expected an integer"),
    (lambda m: m["instances"][1].update(category="4"), r"'instances\[1\]\.category' is '4'; expected an integer"),
    (lambda m: m["instances"][0].update(category=99), r"'instances\[0\]\.category' is 99; expected a value < 42"),
    (lambda m: m["navmap"].update(cell=float("nan")), r"'navmap\.cell' is nan; expected a finite number"),
    (lambda m: m["navmap"].update(shape=[10**9, 10**9]), r"'navmap\.shape\[0\]' is 1000000000; expected a value <="),
    (lambda m: m["rooms"][0].update(footprint=[[0, 0, 0]]), r"'rooms\[0\]\.footprint\[0\]'"),
    (lambda m: m.pop("navmap"), r"field 'navmap' is missing"),
    (lambda m: m.update(name="a \ud800"), r"field 'name'.*lone surrogate"),
])
def test_reader_names_the_bad_meta_field(tmp_path, house, edit, message):
    """Every field of meta.json is typed: a wrong one is one line naming the file and the field."""
    path = house.save(tmp_path / "h.ex2scene")

    def change(name, data):
        if name != "meta.json":
            return data
        meta = json.loads(data)
        edit(meta)
        return json.dumps(meta).encode()

    with pytest.raises(SceneFileError, match=message) as info:
        Scene.load(_rewrite(path, tmp_path, change))
    assert "meta.json" in str(info.value) and "\n" not in str(info.value)


def test_reader_refuses_arrays_of_the_wrong_kind(tmp_path, house):
    path = house.save(tmp_path / "h.ex2scene")

    def strings(name, data):
        if name != "vertices.npy":
            return data
        import io

        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.array([["a", "b", "c"]] * 3))
        return buf.getvalue()

    with pytest.raises(SceneFileError, match="'vertices' is a <U1 array; expected floats"):
        Scene.load(_rewrite(path, tmp_path, strings))


def test_cache_folder_follows_the_environment_variable(monkeypatch, tmp_path):
    monkeypatch.setenv("EX2_GYM_CACHE", str(tmp_path / "cache"))
    assert cache_dir() == tmp_path / "cache"
    load_scene.cache_clear()
    load_scene("val/04")
    assert (tmp_path / "cache" / "scenes" / "procedural-v1" / "val" / "04.ex2scene").is_file()
    load_scene.cache_clear()


@pytest.mark.slow
def test_all_90_houses_build_and_meet_the_counts():
    seen: set[str] = set()
    for split in SPLITS:
        for name in house_names(split):
            scene = load_scene(name)
            check_house(scene)
            seen |= set(_object_counts(scene))
    categories = seen | {"wall", "floor", "ceiling", "door", "window"}
    assert len(categories) >= 25, sorted(categories)
