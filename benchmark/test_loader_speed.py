"""Performance benchmarks of the dataset loaders (issue #5, pytest-benchmark). Run:

    python -m pytest benchmark/test_loader_speed.py --benchmark-only --benchmark-columns=median,iqr,mean,rounds

Figures are written down in ``benchmark/README.md``. Loads bypass the scene cache (a cached
scene is an ``.ex2scene`` read, measured by the env benchmarks' first reset).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import scene_files as sf

from ex2_gym.scenes.loaders import load_dataset_scene
from ex2_gym.scenes.loaders.procthor import SAMPLE_HOUSE


def test_load_procthor_house(benchmark):
    """The shared ProcTHOR house (10 rooms, 177 objects): JSON -> models -> navigable map."""
    scene, _ = benchmark.pedantic(load_dataset_scene, args=(SAMPLE_HOUSE,), kwargs={"cache": False},
                                  rounds=5, iterations=1)
    assert len(scene.rooms) == 10


def _scan(root: Path, n: int) -> Path:
    """A ScanNet-style scan of about ``2 n²`` triangles: the two-room house, its floor replaced by
    a bumpy ``n x n`` grid (±1 cm), as scanned meshes are."""
    main = sf.write_scannet(root)
    ply = PlyData.read(str(main))
    v = np.stack([ply["vertex"][c] for c in "xyz"], 1).astype(np.float64)
    tris = np.vstack(ply["face"]["vertex_indices"])
    xs, ys = np.meshgrid(np.linspace(0, 6, n), np.linspace(0, 4, n))
    rng = np.random.default_rng(0)
    grid = np.stack([xs.ravel(), ys.ravel(), rng.uniform(-0.01, 0.01, xs.size)], 1)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    quads = np.stack([a, a + 1, a + n + 1, a + n], 1) + len(v)
    gtris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    floor_obj = 0
    verts = np.concatenate([v, grid])
    data = np.zeros(len(verts), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"),
                                       ("blue", "u1"), ("alpha", "u1")])
    data["x"], data["y"], data["z"] = verts.T
    data["red"] = 128
    faces = np.zeros(len(tris) + len(gtris), dtype=[("vertex_indices", "i4", (3,))])
    faces["vertex_indices"] = np.concatenate([tris, gtris])
    PlyData([PlyElement.describe(data, "vertex"), PlyElement.describe(faces, "face")]).write(str(main))
    segs = main.with_name("scene0000_00_vh_clean_2.0.010000.segs.json")
    import json

    doc = json.loads(segs.read_text())
    doc["segIndices"] = doc["segIndices"] + [floor_obj * 10 + 3] * len(grid)
    segs.write_text(json.dumps(doc))
    return main


@pytest.mark.parametrize("n", [300])
def test_load_scannet_scan(benchmark, tmp_path, n):
    """A scanned room of ~180,000 triangles: PLY + JSON -> labels -> floor -> navigable map."""
    main = _scan(tmp_path, n)
    scene, _ = benchmark.pedantic(load_dataset_scene, args=(main,), kwargs={"cache": False},
                                  rounds=3, iterations=1)
    assert len(scene.faces) > 2 * (n - 1) ** 2
