from __future__ import annotations

import math

import numpy as np
import pytest

from ex2_gym._open3d import import_open3d
from ex2_gym.scenes import load_scene
from ex2_gym.scenes.geometry import MeshBuilder
from ex2_gym.scenes.navmap import build_navmap
from ex2_gym.scenes.scene import Instance, Room, Scene
from ex2_gym.sim import Action, CameraConfig, Simulator


def _box_room() -> Scene:
    """A closed 6 x 4 m room (floor at z = 0, ceiling at 2.5) with one block at x = 4."""
    m = MeshBuilder()
    mat = m.material((0.8, 0.8, 0.8))
    m.box((0, 0, -0.1), (6, 4, 0), 1, mat)
    m.box((0, 0, 2.5), (6, 4, 2.6), 2, mat)
    for lo, hi in (((-0.1, 0, 0), (0, 4, 2.5)), ((6, 0, 0), (6.1, 4, 2.5)),
                   ((0, -0.1, 0), (6, 0, 2.5)), ((0, 4, 0), (6, 4.1, 2.5))):
        m.box(lo, hi, 3, mat)
    m.box((4, 1, 0), (4.5, 3, 2.0), 4, mat)
    v, f, fi, fm, mats = m.build()
    inst = (Instance(1, 2, "floor", 0), Instance(2, 17, "ceiling", 0), Instance(3, 1, "wall", 0),
            Instance(4, 7, "cabinet", 0))
    room = Room(0, "living_room", ((0, 0), (6, 0), (6, 4), (0, 4)))
    return Scene("box", "test", v, f, fi, fm, mats, inst, (room,), build_navmap(v, f))


def test_depth_is_planar_and_normalised():
    sim = Simulator(_box_room(), camera=CameraConfig(64, 48))
    sim.reset((1.0, 2.0, 0.0))  # facing +x, the block's face at x = 4 fills the centre
    frame = sim.render()
    row = frame.depth[24, 24:40, 0]
    np.testing.assert_allclose(row, 0.3, atol=1e-4)  # 3 m away, whatever the column
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (48, 64, 3)
    assert frame.depth.dtype == np.float32 and 0.0 <= frame.depth.min() <= frame.depth.max() <= 1.0
    assert frame.instance[24, 32] == 4 and frame.category[24, 32] == 7
    assert frame.instance[47, 32] == 1 and frame.instance[0, 32] == 2
    # the pixels per instance, counted while shading: what the info dict's visible objects read
    np.testing.assert_array_equal(frame.instance_counts, np.bincount(frame.instance.ravel(), minlength=5))


def test_rays_are_aimed_as_the_formula_says_and_reach_the_raycast():
    from ex2_gym.sim.kernels import aim_rays

    sim = Simulator(_box_room(), camera=CameraConfig(40, 30))
    renderer = sim.renderer
    rng = np.random.default_rng(3)
    for x, y, z, yaw in rng.uniform((0.5, 0.5, 0.3, -math.pi), (5.5, 3.5, 1.5, math.pi), size=(20, 4)):
        c, s = math.cos(yaw), math.sin(yaw)
        rays = np.zeros_like(renderer._rays)
        aim_rays(rays, renderer._right, x, y, z, c, s)
        right = renderer._right
        np.testing.assert_array_equal(rays[:, :3], np.float32([x, y, z])[None].repeat(len(rays), 0))
        np.testing.assert_array_equal(rays[:, 3], right * s + c)  # bit for bit: the numpy renderer's rays
        np.testing.assert_array_equal(rays[:, 4], right * -c + s)
    # each pose is cast from its own rays (the Open3D tensor shares the aimed array)
    sim.reset((1.0, 2.0, 0.0))
    east = sim.render().depth.copy()
    sim.reset((1.0, 2.0, math.pi))
    assert not np.array_equal(east, sim.render().depth)


def test_forward_into_a_wall_stops_and_flags_collision():
    sim = Simulator(_box_room())
    sim.reset((3.0, 2.0, 0.0))
    hits = [sim.step(Action.MOVE_FORWARD)[0] for _ in range(8)]
    assert hits[0] is False and hits[-1] is True
    assert sim.x <= 4.0 - 0.18  # the body's surface never passes the block's face


def test_sliding_along_a_wall_at_an_angle():
    sim = Simulator(_box_room())
    sim.reset((1.0, 2.0, math.radians(60)))  # towards the north wall at y = 4
    for _ in range(12):
        sim.step(Action.MOVE_FORWARD)
    assert sim.y < 4.0 - 0.18
    x_at_wall = sim.x
    collided, _ = sim.step(Action.MOVE_FORWARD)
    assert collided and sim.x > x_at_wall + 0.05  # slid along +x


def test_turns_are_15_degrees():
    sim = Simulator(_box_room())
    sim.reset((1.0, 1.0, 0.0))
    sim.step(Action.TURN_LEFT)
    assert sim.yaw == pytest.approx(math.radians(15))
    sim.step(Action.TURN_RIGHT)
    sim.step(Action.TURN_RIGHT)
    assert sim.yaw == pytest.approx(-math.radians(15))


def _clearance_to_geometry(rc, o3d, x: float, y: float) -> float:
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    heights = np.linspace(0.12, 1.5, 12)
    a, h = np.meshgrid(ang, heights)
    rays = np.zeros((a.size, 6), dtype=np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2] = x, y, h.ravel()
    rays[:, 3], rays[:, 4] = np.cos(a.ravel()), np.sin(a.ravel())
    t = rc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    return float(t.min())


@pytest.mark.parametrize("name", ["test/00", "test/05", "val/03"])
def test_random_walk_never_overlaps_geometry_or_leaves_the_house(name):
    scene = load_scene(name)
    sim = Simulator(scene)
    o3d = import_open3d()
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(scene.vertices), o3d.core.Tensor(scene.faces.astype(np.uint32)))
    rng = np.random.default_rng(7)
    sim.reset(sim.sample_start(rng))
    nav = scene.navmap
    positions = []
    for _ in range(3000):
        # forward-biased random walk so that the body meets walls and furniture often
        sim.step(int(rng.choice(3, p=[0.7, 0.15, 0.15])))
        positions.append((sim.x, sim.y))
    for x, y in positions[::5]:
        r, c = nav.world_to_cell(x, y)
        assert nav.interior[r, c] and nav.free[r, c], (x, y)
        assert _clearance_to_geometry(rc, o3d, x, y) >= 0.18 - 1e-3, (x, y)


def test_simulator_pickles(house):
    import pickle

    sim = Simulator(house)
    sim.reset(sim.sample_start(np.random.default_rng(0)))
    sim.step(Action.MOVE_FORWARD)
    clone = pickle.loads(pickle.dumps(sim))
    assert clone.pose == sim.pose
    np.testing.assert_array_equal(clone.render().rgb, sim.render().rgb)
    assert clone.topdown.seen_area == sim.topdown.seen_area


def test_seen_area_grows_and_is_resolution_independent(house):
    a = Simulator(house, camera=CameraConfig(64, 64))
    b = Simulator(house, camera=CameraConfig(200, 200))
    pose = a.sample_start(np.random.default_rng(3))
    assert a.reset(pose) == pytest.approx(b.reset(pose))
    for _ in range(24):  # a full turn
        a.step(Action.TURN_LEFT)
        b.step(Action.TURN_LEFT)
    assert a.topdown.seen_area == pytest.approx(b.topdown.seen_area)
    assert 0 < a.topdown.seen_area <= math.pi * 3.2**2
    assert a.topdown.seen_area == np.count_nonzero(a.topdown.seen) * a.topdown.cell**2  # the running count is exact
    a.reset(pose)
    assert a.topdown.seen_area == np.count_nonzero(a.topdown.seen) * a.topdown.cell**2 > 0
