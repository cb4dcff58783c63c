"""``Simulator``: one agent in one scene: pose, motion, rendering and the top-down map."""

from __future__ import annotations

import math

import numpy as np

from ex2_gym.scenes.navmap import build_navmap
from ex2_gym.scenes.scene import NavigableMap, Scene, largest_component
from ex2_gym.sim.body import AgentConfig, Body
from ex2_gym.sim.renderer import CameraConfig, Frame, Renderer
from ex2_gym.sim.topdown import SEEN_RANGE, TopDownMap


class Simulator:
    """Holds a scene, the agent's pose, and renders what the agent sees.

    Pickles by value: the Open3D scene is rebuilt on unpickling.
    """

    def __init__(self, scene: Scene, agent: AgentConfig = AgentConfig(),
                 camera: CameraConfig = CameraConfig(), seen_range: float = SEEN_RANGE) -> None:
        self.scene = scene
        self.agent = agent
        self.camera = camera
        self.seen_range = seen_range
        self._setup()

    def _setup(self) -> None:
        nav = self.scene.navmap
        if (nav.body_radius, nav.body_height, nav.camera_height) != (
                self.agent.body_radius, self.agent.body_height, self.agent.camera_height):
            nav = build_navmap(
                self.scene.vertices, self.scene.faces, cell=nav.cell, floor_z=nav.floor_z,
                body_radius=self.agent.body_radius, body_height=self.agent.body_height,
                camera_height=self.agent.camera_height,
            )
        self.navmap: NavigableMap = nav
        self.body = Body(nav, self.agent)
        self.renderer = Renderer(self.scene, self.camera)
        self.topdown = TopDownMap(nav, self.camera.hfov, self.camera.vfov,
                                  self.agent.camera_height, self.seen_range)
        self._start_cells = np.argwhere(largest_component(nav.navigable()))
        self.x = self.y = self.yaw = 0.0

    def __getstate__(self) -> dict[str, object]:
        return {"scene": self.scene, "agent": self.agent, "camera": self.camera,
                "seen_range": self.seen_range, "pose": self.pose,
                "seen": self.topdown.seen.copy(), "trajectory": list(self.topdown.trajectory)}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.scene = state["scene"]  # type: ignore[assignment]
        self.agent = state["agent"]  # type: ignore[assignment]
        self.camera = state["camera"]  # type: ignore[assignment]
        self.seen_range = state["seen_range"]  # type: ignore[assignment]
        self._setup()
        self.x, self.y, self.yaw = state["pose"]  # type: ignore[misc]
        self.topdown.restore_seen(state["seen"])  # type: ignore[arg-type]
        self.topdown.trajectory.extend(state["trajectory"])  # type: ignore[arg-type]

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw

    def sample_start(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A pose drawn uniformly from the largest navigable region, with a uniform heading."""
        r, c = self._start_cells[int(rng.integers(len(self._start_cells)))]
        x, y = self.navmap.cell_to_world(r, c)
        return float(x), float(y), float(rng.uniform(-math.pi, math.pi))

    def reset(self, pose: tuple[float, float, float]) -> float:
        """Place the agent; clear the seen map; return the area seen from the start pose."""
        x, y, yaw = (float(v) for v in pose)
        if not self.body.can_stand(x, y):
            raise ValueError(
                f"start pose ({x:.3f}, {y:.3f}) is not navigable in {self.scene.name}: the body "
                f"(radius {self.agent.body_radius} m) would overlap geometry or leave the scene"
            )
        self.x, self.y, self.yaw = x, y, math.remainder(yaw, 2 * math.pi)
        self.topdown.reset()
        return self.topdown.observe(self.x, self.y, self.yaw)

    def step(self, action: int, error: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[bool, float]:
        """Apply an action (with an actuation ``error``: :meth:`Body.step`); return (collided,
        newly seen area in m²)."""
        self.x, self.y, self.yaw, collided = self.body.step(self.x, self.y, self.yaw, action, error)
        return collided, self.topdown.observe(self.x, self.y, self.yaw)

    @property
    def instance_category(self) -> np.ndarray:
        """``(I + 1,) int32``: the mpcat40 index of each instance id (0 = void)."""
        return self.renderer.instance_category

    def render(self) -> Frame:
        return self.render_with(self.renderer)

    def render_with(self, renderer: Renderer) -> Frame:
        """What ``renderer`` (another camera on this scene, e.g. a captioner's) sees from the
        agent's camera pose."""
        return renderer.render(self.x, self.y, self.navmap.floor_z + self.agent.camera_height, self.yaw)
