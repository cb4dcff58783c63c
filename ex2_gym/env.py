"""``ExploreExplain-v0``: the Gymnasium environment of the eX² task."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Final, Literal, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pydantic import AfterValidator, BeforeValidator, Field

from ex2_gym.scenes import load_scene, resolve_scene_names
from ex2_gym.schema import Arguments, check_arguments, from_numpy
from ex2_gym.sim import MAX_DEPTH, Action, AgentConfig, CameraConfig, Simulator
from ex2_gym.taxonomy import NUM_CATEGORIES, PALETTE, SPEAKER_CATEGORIES, speaker_category_indices

SENSORS: Final[tuple[str, ...]] = ("rgb", "depth", "semantic", "instance")
#: The most visible instances the info dict lists (``max_visible``).
MAX_VISIBLE: Final[int] = 4096
REWARDS: Final[tuple[str | None, ...]] = (None, "coverage")


def _names(what: str, example: str, allowed: str = "") -> BeforeValidator:
    """A sequence of names read as a tuple; one string (``"rgb"``) is refused, not split."""
    def check(value: Any) -> Any:
        if isinstance(value, str):
            raise ValueError(f"a sequence of {what} such as {example}, not one string{allowed}")
        if isinstance(value, Sequence) and not isinstance(value, (bytes, bytearray)):
            return tuple(value)
        return value
    return BeforeValidator(check)


def _scene_format(value: str | None) -> str | None:
    from ex2_gym.scenes.loaders import FORMATS

    if value is not None and value not in FORMATS:
        raise ValueError(f"None (detected from the files) or one of {', '.join(FORMATS)}")
    return value


Pixels = Annotated[int, BeforeValidator(from_numpy), Field(ge=8, le=2048,
                                                           description="an integer number of pixels in 8..2048")]


class EnvArguments(Arguments):
    """The env's keyword arguments besides the scene, the agent and the noise (the schema layer,
    :mod:`ex2_gym.schema`): each refused with its key, its value and what it allows. Every field is
    required: the defaults are ``ExploreExplainEnv.__init__``'s, which passes them all."""

    width: Pixels
    height: Pixels
    hfov: Annotated[float, BeforeValidator(from_numpy), Field(
        gt=0, lt=180, description="a horizontal field of view in degrees, 0 < hfov < 180")]
    sensors: Annotated[tuple[Literal["rgb", "depth", "semantic", "instance"], ...],
                       _names("names", "('rgb', 'depth')", f"; allowed: {SENSORS}"),
                       Field(min_length=1, description=f"a non-empty subset of {SENSORS}")]
    reward: Annotated[Literal["coverage"] | None, Field(description=f"one of {REWARDS}")]
    render_mode: Annotated[Literal["rgb_array"] | None, Field(description="None or 'rgb_array'")]
    max_visible: Annotated[int, BeforeValidator(from_numpy), Field(
        ge=1, le=MAX_VISIBLE, description=f"a whole number of instances from 1 to {MAX_VISIBLE} (the info dict "
                                          "holds that many of the largest visible; default 32)")]
    speaker_categories: Annotated[tuple[str, ...], _names("mpcat40 names", "('chair', 'bed')"),
                                  Field(description="a sequence of mpcat40 names such as ('chair', 'bed')")
                                  ]
    format: Annotated[str | None, AfterValidator(_scene_format), Field(
        description="None (detected from the files) or a scene format name")]


_PALETTE = np.asarray(PALETTE, dtype=np.uint8)


class ExploreExplainEnv(gym.Env[dict[str, np.ndarray], int]):
    """An agent explores an unseen indoor house; no goal, no extrinsic reward.

    ## Description
    The navigation setting of *Explore and Explain: Self-supervised Navigation and Recounting*
    (Bigazzi et al., ICPR 2020, Section III): an agent in a multi-room house moves with three
    discrete actions and observes RGB-D images. Curiosity (``ex2_gym.curiosity_model``), speaker
    policies and captioners build on the observation and the info dict. Scenes are procedural
    semantic houses by default (``ex2_gym.scenes.procedural``) or ``.ex2scene`` files.

    ## Action Space
    ``Discrete(3)``: 0 ``move_forward`` (0.25 m), 1 ``turn_left`` (15°), 2 ``turn_right`` (15°)
    (:class:`ex2_gym.sim.Action`). Moving into an obstacle slides along it and sets
    ``info["collision"]``.

    ## Observation Space
    ``Dict`` of the requested ``sensors``:

    - ``rgb``: ``Box(0, 255, (H, W, 3), uint8)``, shaded colour;
    - ``depth``: ``Box(0, 1, (H, W, 1), float32)``, planar z-depth clipped to 10 m and divided
      by 10 (Habitat's convention; a threshold D > 0.5 means 5 m);
    - ``semantic``: ``Box(0, 41, (H, W), int32)``, the mpcat40 category of each pixel;
    - ``instance``: ``Box(0, 2**31 - 1, (H, W), int32)``, the instance id (0 = void).

    ## Rewards
    ``reward=None`` (default): 0.0, the task is self-supervised and intrinsic rewards come
    from wrappers. ``reward="coverage"``: the area newly seen at this step, m².

    ## Starting State
    A pose drawn uniformly from the scene's largest navigable region with a uniform heading,
    from ``self.np_random``; ``options={"start_pose": (x, y, yaw)}`` (metres, radians) fixes it.
    When ``scene`` is a split, each reset draws a house of the split with ``self.np_random``;
    ``options={"scene": "test/07"}`` fixes it.

    ## Episode End
    Never terminates. Registered with ``max_episode_steps=1000`` (the paper's episode length),
    so ``gymnasium.make`` truncates after 1,000 steps.

    ## Info
    At every ``reset`` and ``step`` (fixed shapes, so values batch in ``gymnasium.vector``):

    - ``scene`` (``str``): scene name, e.g. ``"test/07"``;
    - ``step`` (``int``): steps taken in this episode;
    - ``pose`` (``float32 (3,)``): ``x, y`` in metres and ``yaw`` in radians, Z up; with
      ``noise``, the agent's dead-reckoned estimate, which drifts (``ex2_gym.sim.noise``);
    - ``true_pose`` (``float32 (3,)``): the true pose, for the scorers (agents never see it);
    - ``noise`` (``str``): the noise preset, ``"none"`` or ``"locobot"``;
    - ``collision`` (``bool``): the last move hit an obstacle;
    - ``area_seen`` (``float``): floor area seen so far, m² (``ex2_gym.sim.topdown``);
    - ``new_area`` (``float``): area first seen at this step, m²;
    - ``mean_depth`` (``float``): mean normalised depth of the view, the depth-driven
      speaker's D;
    - ``num_speaker_objects`` (``int``): visible instances of the speaker categories, the
      object-driven speaker's O;
    - ``num_visible`` (``int``): visible instances (all categories);
    - ``visible_ids``, ``visible_categories`` (``int32 (K,)``), ``visible_fractions``
      (``float32 (K,)``): the ``K = max_visible`` largest visible instances, their mpcat40
      categories and the fraction of image pixels each covers, largest first, padded with 0;
    - ``category_fractions`` (``float32 (42,)``): fraction of image pixels per mpcat40
      category.

    ## Arguments
    - ``scene``: a house (``"test/07"``), a split to draw houses from (``"train"``, ``"val"``,
      ``"test"``), a path to an ``.ex2scene`` file, a dataset scene or collection (a file or
      folder of Matterport3D, HM3D, Replica, ScanNet, ProcTHOR, OBJ or glTF: see
      ``ex2_gym.scenes.loaders``; loaded once, then cached), or a sequence of these. Default
      ``"test"``.
    - ``format``: the dataset format of path scenes, detected from the file names when ``None``.
    - ``scene_options``: loader options (``mapping``, ``up``, ``floor_z``, ``assets``,
      ``label_table``: :class:`~ex2_gym.scenes.loaders.LoadOptions`).
    - ``width``, ``height``: image size in pixels (8..2048), default 128x128.
    - ``hfov``: horizontal field of view in degrees (0, 180), default 90.
    - ``sensors``: subset of ``("rgb", "depth", "semantic", "instance")``, default rgb + depth.
    - ``reward``: ``None`` or ``"coverage"``.
    - ``render_mode``: ``None`` or ``"rgb_array"`` (RGB, depth, semantic and top-down map).
    - ``agent``: an :class:`~ex2_gym.sim.AgentConfig` (step, turn, body radius, heights).
    - ``max_visible``: ``K`` above, default 32.
    - ``speaker_categories``: the categories counted by O (default the paper's 15).
    - ``noise``: ``None`` (or ``"none"``) or ``"locobot"``: actuation noise (PyRobot's LoCoBot
      model), depth noise and a drifting pose estimate, seeded from the reset seed
      (``ex2_gym.sim.noise``). The semantic views, the info dict's counts and the scores stay
      noise-free: they are the bench's ground truth.

    ## Version History
    - v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scene: str | Sequence[str] = "test",
        width: int = 128,
        height: int = 128,
        hfov: float = 90.0,
        sensors: Sequence[str] = ("rgb", "depth"),
        reward: str | None = None,
        render_mode: str | None = None,
        agent: AgentConfig | None = None,
        max_visible: int = 32,
        speaker_categories: Sequence[str] = SPEAKER_CATEGORIES,
        format: str | None = None,
        scene_options: dict[str, Any] | None = None,
        noise: str | None = None,
    ) -> None:
        from ex2_gym.sim.noise import preset

        self.noise = preset(noise)  # raises naming the presets
        names = _scene_arg(scene)
        from ex2_gym.scenes.loaders import LoadOptions

        args = check_arguments(EnvArguments, {  # before any scene loads, whatever the scene names
            "width": width, "height": height, "hfov": hfov, "sensors": sensors, "reward": reward,
            "render_mode": render_mode, "max_visible": max_visible, "speaker_categories": speaker_categories,
            "format": format})
        LoadOptions(**(scene_options or {}))  # raises on unknown options before any scene loads
        self.scene_format = args.format
        self.scene_options: tuple[tuple[str, Any], ...] = tuple(sorted((scene_options or {}).items()))
        self.scene_names: tuple[str, ...] = tuple(n for s in names for n in resolve_scene_names(s, args.format))
        self.camera = CameraConfig(args.width, args.height, math.radians(args.hfov))
        if agent is not None and not isinstance(agent, AgentConfig):
            raise TypeError(f"agent={agent!r:.60}: expected an ex2_gym.sim.AgentConfig, e.g. "
                            "agent=AgentConfig(forward_step=0.25, body_radius=0.18)")
        self.agent = agent or AgentConfig()
        self.sensors: tuple[str, ...] = tuple(dict.fromkeys(args.sensors))
        self.reward_type = args.reward
        self.render_mode = args.render_mode
        self.max_visible = args.max_visible
        self._speaker = np.zeros(NUM_CATEGORIES, dtype=bool)
        try:
            self._speaker[list(speaker_category_indices(args.speaker_categories))] = True
        except ValueError as exc:
            raise ValueError(f"speaker_categories={list(args.speaker_categories)!r:.80}: {exc}") from None

        h, w = self.camera.height, self.camera.width
        all_spaces: dict[str, spaces.Box] = {
            "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "depth": spaces.Box(0.0, 1.0, (h, w, 1), np.float32),
            "semantic": spaces.Box(0, NUM_CATEGORIES - 1, (h, w), np.int32),
            "instance": spaces.Box(0, np.iinfo(np.int32).max, (h, w), np.int32),
        }
        # gymnasium's Dict and Discrete are typed with their element types, not as Env's spaces
        self.observation_space = spaces.Dict({k: all_spaces[k] for k in self.sensors})  # type: ignore[assignment]
        self.action_space = spaces.Discrete(len(Action))  # type: ignore[assignment]
        self._sims: dict[str, Simulator] = {}
        self.sim: Simulator | None = None
        self._steps = 0
        self._collision = False
        self._new_area = 0.0
        self._noise_rng: np.random.Generator | None = None
        self._odometry: tuple[float, float, float] = (0.0, 0.0, 0.0)

    # -- Gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"reset(options={options!r:.60}): expected a dict, e.g. options={{'scene': 'test/07'}} "
                            "or {'start_pose': (x, y, yaw)}")
        options = dict(options or {})
        unknown = set(options) - {"scene", "start_pose"}
        if unknown:
            raise ValueError(f"reset options {sorted(unknown)}: allowed keys are 'scene', 'start_pose'")
        if "scene" in options:
            (one,) = _scene_arg(options["scene"], "options['scene']", many=False)
            names = resolve_scene_names(one, self.scene_format)
            name = names[int(self.np_random.integers(len(names)))]
        else:
            name = self.scene_names[int(self.np_random.integers(len(self.scene_names)))]
        self.sim = self._simulator(name)
        if options.get("start_pose") is not None:
            raw = options["start_pose"]
            if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__") or len(raw) != 3:
                raise ValueError(f"start_pose={raw!r}: expected finite (x, y, yaw), m and rad")
            try:
                if any(isinstance(v, (bool, np.bool_, str, bytes)) for v in raw):
                    raise TypeError
                pose = tuple(float(v) for v in raw)
            except (TypeError, ValueError):
                raise ValueError(f"start_pose={raw!r}: expected finite (x, y, yaw), m and rad") from None
            if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                raise ValueError(f"start_pose={options['start_pose']!r}: expected finite (x, y, yaw), m and rad")
        else:
            pose = self.sim.sample_start(self.np_random)
        self._new_area = self.sim.reset(pose)
        self._steps = 0
        self._collision = False
        from ex2_gym.sim.noise import episode_rng

        self._noise_rng = episode_rng(seed, self.np_random) if not self.noise.off else None
        self._odometry = self.sim.pose  # dead reckoning from the start, which the agent is told
        return self._observe()

    def step(self, action: int) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(action, bool) or not self.action_space.contains(action):
            raise ValueError(
                f"action {action!r} is not in Discrete(3): use 0 (move_forward), 1 (turn_left) "
                "or 2 (turn_right)"
            )
        if self._noise_rng is None:
            self._collision, self._new_area = self.sim.step(int(action))
        else:
            self._noisy_step(int(action))
        self._steps += 1
        obs, info = self._observe()
        reward = float(self._new_area) if self.reward_type == "coverage" else 0.0
        return obs, reward, False, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self.sim is None:
            raise RuntimeError("call reset() before render()")
        frame = self._frame
        h = self.camera.height
        depth = (np.repeat(frame.depth, 3, axis=2) * 255.0).astype(np.uint8)
        semantic = _PALETTE[frame.category]
        return np.concatenate([frame.rgb, depth, semantic, self.topdown_image(h)], axis=1)

    def drop_cached_scenes(self) -> None:
        """Forget the simulators of every scene but the current one (each holds its renderer
        and maps); the next reset into another scene builds its simulator again."""
        self._sims = {k: v for k, v in self._sims.items() if v is self.sim}

    # -- helpers --------------------------------------------------------------------------
    def _noisy_step(self, action: int) -> None:
        """One step of the noisy setting (``ex2_gym.sim.noise``): the actuation error moves the
        body, and the odometry integrates the true displacement as measured with its error."""
        assert self.sim is not None and self._noise_rng is not None
        rng, forward = self._noise_rng, action == Action.MOVE_FORWARD
        turn = 0.0 if forward else (self.agent.turn_angle if action == Action.TURN_LEFT else -self.agent.turn_angle)
        error = self.noise.motion_error(rng, forward, self.agent.forward_step, turn)
        x0, y0, yaw0 = self.sim.pose
        self._collision, self._new_area = self.sim.step(action, error)
        x1, y1, yaw1 = self.sim.pose
        c, s = math.cos(yaw0), math.sin(yaw0)  # the true displacement in the frame the step began in
        along, across = (x1 - x0) * c + (y1 - y0) * s, -(x1 - x0) * s + (y1 - y0) * c
        e_along, e_across, e_yaw = self.noise.odometry_error(rng, forward)
        along, across, dyaw = along + e_along, across + e_across, math.remainder(yaw1 - yaw0, 2 * math.pi) + e_yaw
        ox, oy, oyaw = self._odometry
        c, s = math.cos(oyaw), math.sin(oyaw)
        self._odometry = (ox + along * c - across * s, oy + along * s + across * c,
                          math.remainder(oyaw + dyaw, 2 * math.pi))

    def _simulator(self, name: str) -> Simulator:
        if name not in self._sims:
            self._sims[name] = Simulator(load_scene(name, self.scene_format, self.scene_options),
                                         self.agent, self.camera)
        return self._sims[name]

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        assert self.sim is not None
        frame = self.sim.render()
        self._frame = frame
        depth = frame.depth if self._noise_rng is None or "depth" not in self.sensors else \
            self.noise.noisy_depth(self._noise_rng, frame.depth)
        views = {"rgb": frame.rgb, "depth": depth, "semantic": frame.category, "instance": frame.instance}
        obs = {key: views[key] for key in self.sensors}
        inst_cat = self.sim.instance_category
        counts = frame.instance_counts.copy()  # the renderer's histogram of frame.instance
        counts[0] = 0
        fractions = counts / frame.instance.size
        ids = np.flatnonzero(counts)
        ids = ids[np.argsort(-counts[ids], kind="stable")]
        k = self.max_visible
        vis_ids = np.zeros(k, dtype=np.int32)
        vis_cat = np.zeros(k, dtype=np.int32)
        vis_frac = np.zeros(k, dtype=np.float32)
        top = ids[:k]
        vis_ids[: len(top)] = top
        vis_cat[: len(top)] = inst_cat[top]
        vis_frac[: len(top)] = fractions[top]
        x, y, yaw = self.sim.pose
        info = {
            "scene": self.sim.scene.name,
            "step": self._steps,
            "pose": np.array(self._odometry if self._noise_rng is not None else (x, y, yaw), dtype=np.float32),
            "true_pose": np.array([x, y, yaw], dtype=np.float32),
            "noise": self.noise.name,
            "collision": bool(self._collision),
            "area_seen": self.sim.topdown.seen_area,
            "new_area": float(self._new_area),
            "mean_depth": float(frame.depth.mean()),
            "num_speaker_objects": int(np.count_nonzero(self._speaker[inst_cat[ids]])),
            "num_visible": len(ids),
            "visible_ids": vis_ids,
            "visible_categories": vis_cat,
            "visible_fractions": vis_frac,
            "category_fractions": np.bincount(inst_cat, weights=fractions,
                                              minlength=NUM_CATEGORIES).astype(np.float32),
        }
        return obs, info

    def topdown_image(self, size: int) -> np.ndarray:
        """The episode's top-down map as a ``(size, size, 3) uint8`` image: floor (light), seen
        floor (green), obstacles (dark), trajectory (red), the agent and its heading (blue)."""
        assert self.sim is not None
        td = self.sim.topdown
        rows, cols = td.floor.shape
        img = np.full((rows, cols, 3), 40, dtype=np.uint8)
        img[td.floor] = (200, 200, 200)
        img[td.floor & ~td.free] = (150, 150, 150)
        img[td.seen] = (120, 200, 120)
        for (x0, y0), (x1, y1) in zip(td.trajectory[:-1], td.trajectory[1:]):
            for t in np.linspace(0.0, 1.0, 4):
                r = int((y0 + t * (y1 - y0) - td.origin[1]) / td.cell)
                c = int((x0 + t * (x1 - x0) - td.origin[0]) / td.cell)
                img[max(r - 1, 0):r + 1, max(c - 1, 0):c + 1] = (220, 40, 40)
        x, y, yaw = self.sim.pose
        for t in np.linspace(0.0, 0.5, 8):
            r = int((y + t * math.sin(yaw) - td.origin[1]) / td.cell)
            c = int((x + t * math.cos(yaw) - td.origin[0]) / td.cell)
            img[max(r - 2, 0):r + 2, max(c - 2, 0):c + 2] = (40, 60, 230)
        img = img[::-1]  # north up
        scale = size / max(rows, cols)
        out = np.full((size, size, 3), 40, dtype=np.uint8)
        h, w = max(1, int(rows * scale)), max(1, int(cols * scale))
        ri = np.minimum((np.arange(h) / scale).astype(int), rows - 1)
        ci = np.minimum((np.arange(w) / scale).astype(int), cols - 1)
        top, left = (size - h) // 2, (size - w) // 2
        out[top:top + h, left:left + w] = img[ri][:, ci]
        return out


__all__ = ["MAX_DEPTH", "REWARDS", "SENSORS", "ExploreExplainEnv"]


def _scene_arg(scene: object, what: str = "scene", many: bool = True) -> list[str]:
    """``scene`` (a name or path, or with ``many`` a sequence of them) as a list of strings."""
    import os

    expected = ("expected a house name ('test/07'), a split ('train', 'val', 'test'), a scene file or folder"
                + (", or a sequence of these" if many else ""))
    items = [scene] if isinstance(scene, (str, os.PathLike)) or not many else scene
    try:
        names = list(items)  # type: ignore[call-overload]
    except TypeError:
        raise ValueError(f"{what}={scene!r}: {expected}") from None
    out = []
    for item in names:
        if not isinstance(item, (str, os.PathLike)):
            raise ValueError(f"{what}={scene!r}: {expected}")
        text = os.fspath(item)
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"{what}={scene!r}: an empty name; {expected}")
        out.append(text)
    if not out:
        raise ValueError(f"{what}: got an empty sequence; name at least one house, split or file")
    return out

