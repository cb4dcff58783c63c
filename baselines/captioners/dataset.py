"""The house-captions dataset: views from agents' trajectories in the procedural houses, each
with its reference captions (:mod:`baselines.captioners.house_captions`).

File (gzip-compressed JSON, ``"format": "ex2-house-captions"``, ``"version": 1``)::

    {"format": "ex2-house-captions", "version": 1, "generator": 1, "recipe": {...},
     "resolution": [128, 128], "checksum": "<sha256>",
     "splits": {"train": [{"house": "train/03", "pose": [x, y, yaw], "agent": "random",
                           "room": "bedroom", "kinds": ["bed", "picture"],
                           "references": ["a bedroom with a bed and a picture", ...]}, ...],
                "val": [...], "test": [...]}}

A view is stored by its pose, not its pixels: :func:`render_view` renders it again (the
renderer is deterministic), so the file stays small. Views come from episodes of
:data:`STEPS` steps, one every :data:`PERIOD` steps, of the random agent, the bump control
(forward until a collision) and the shipped eX² agent (one observation per network call), in
the train houses (train), val houses
(val) and test houses (test); test references are drawn with another seed than train and val.
The checksum is the SHA-256 of the canonical JSON of the document without it; a file from
another generator version is refused with the command that rebuilds it.
"""

from __future__ import annotations

import functools
import gzip
import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Final

import numpy as np
from pydantic import AfterValidator, Field

from baselines.captioners.house_captions import GENERATOR_VERSION, references, view_facts
from ex2_gym.schema import Document, Finite, NonEmptyStr, parse_json, validate

DATASET_FORMAT: Final[str] = "ex2-house-captions"
DATASET_VERSION: Final[int] = 1
RESOLUTION: Final[tuple[int, int]] = (128, 128)
STEPS, PERIOD = 400, 10
#: split -> (episodes per house of each agent (random, bump, ex2), seed of the starts and
#: agents, seed of the references).
RECIPE: Final[dict[str, tuple[tuple[int, int, int], int, int]]] = {
    "train": ((2, 2, 1), 100, 1000), "val": ((1, 1, 1), 200, 2000), "test": ((1, 1, 1), 300, 7777),
}
AGENTS: Final[tuple[str, ...]] = ("baselines.random", "baselines.controls:bump", "baselines.ex2")
DEFAULT_PATH: Final[Path] = Path("runs") / "captions" / f"house-captions-v{GENERATOR_VERSION}.json.gz"


class DatasetError(ValueError):
    """A dataset file that cannot be used: names the file and the fix."""


def checksum(doc: dict[str, Any]) -> str:
    body = {k: v for k, v in doc.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


class ViewRenderer:
    """Renders stored views (pose -> frame) at ``resolution``, keeping one renderer per house."""

    def __init__(self, resolution: tuple[int, int] = RESOLUTION) -> None:
        self.resolution = resolution
        self._house: tuple[str, Any, float] | None = None

    def __call__(self, scene: Any, pose: list[float]):  # type: ignore[no-untyped-def]
        from ex2_gym.sim import AgentConfig, CameraConfig
        from ex2_gym.sim.renderer import Renderer

        if self._house is None or self._house[0] != scene.name:
            cam = CameraConfig(self.resolution[0], self.resolution[1], CameraConfig().hfov)
            self._house = (scene.name, Renderer(scene, cam), scene.navmap.floor_z + AgentConfig().camera_height)
        x, y, yaw = pose
        return self._house[1].render(x, y, self._house[2], yaw)


def render_view(scene: Any, pose: list[float], resolution: tuple[int, int] = RESOLUTION):  # type: ignore[no-untyped-def]
    """The frame of a stored view: ``scene`` seen from ``pose`` at ``resolution`` (the agent's
    camera height and field of view)."""
    return ViewRenderer(resolution)(scene, pose)


def _episode_views(env: Any, agent: Any, house: str, seed: int, ref_seed: int, agent_name: str,
                   first_index: int) -> list[dict[str, Any]]:
    from ex2_gym.agents import agent_info

    obs, info = env.reset(seed=seed, options={"scene": house})
    agent.reset(seed)
    out = []
    for t in range(1, STEPS + 1):
        obs, _, _, _, info = env.step(int(agent.act(obs, agent_info(info, False))))
        if t % PERIOD:
            continue
        facts = view_facts(obs["rgb"], obs["depth"], obs["semantic"], obs["instance"], env.unwrapped.sim.scene)
        refs = references(facts, seed=ref_seed * 1_000_003 + first_index + len(out))
        out.append({"house": house, "pose": [round(float(v), 4) for v in info["pose"]], "agent": agent_name,
                    "room": facts.room, "kinds": [th.kind for th in facts.things], "references": refs})
    return out


def build(splits: tuple[str, ...] = ("train", "val", "test"), houses: int | None = None,
          progress: bool = True, agents: tuple[str, ...] = AGENTS) -> dict[str, Any]:
    """The dataset document (``houses`` limits the houses per split and ``agents`` the agents,
    for tests)."""
    import gymnasium as gym
    from tqdm import tqdm

    import ex2_gym  # noqa: F401
    from ex2_gym.agents import load_agent
    from ex2_gym.scenes import house_names

    env = gym.make("ExploreExplain-v0", scene="test/00", width=RESOLUTION[0], height=RESOLUTION[1],
                   sensors=("rgb", "depth", "semantic", "instance"), max_episode_steps=None)
    specs = agents
    loaded = [load_agent(spec, **({"chunk": 1} if spec == "baselines.ex2" else {})) for spec in specs]
    doc: dict[str, Any] = {"format": DATASET_FORMAT, "version": DATASET_VERSION, "generator": GENERATOR_VERSION,
                           "recipe": {"steps": STEPS, "period": PERIOD, "agents": list(specs),
                                      "ex2_checkpoint_sha256": _ex2_checkpoint_sha() if "baselines.ex2" in specs
                                      else None,
                                      "splits": {k: list(v) for k, v in RECIPE.items() if k in splits}},
                           "resolution": list(RESOLUTION), "splits": {}}
    for split in splits:
        per_agent = tuple(n for spec, n in zip(AGENTS, RECIPE[split][0]) if spec in specs)
        _, seed, ref_seed = RECIPE[split]
        names = house_names(split)[:houses]
        rng = np.random.default_rng(seed)
        views: list[dict[str, Any]] = []
        total = len(names) * sum(per_agent)
        with tqdm(total=total, desc=f"house captions {split}", unit="ep", disable=not progress) as bar:
            for house in names:
                env.unwrapped.drop_cached_scenes()
                for spec, agent, n in zip(specs, loaded, per_agent):
                    for _ in range(n):
                        views += _episode_views(env, agent, house, int(rng.integers(2**31 - 1)), ref_seed,
                                                spec.rpartition(".")[2].replace("controls:", ""), len(views))
                        bar.update(1)
        doc["splits"][split] = views
    doc["checksum"] = checksum(doc)
    return doc


def _ex2_checkpoint_sha() -> str:
    from baselines.policy import CHECKPOINTS

    return hashlib.sha256((CHECKPOINTS / "ex2.pt").read_bytes()).hexdigest()


def write(doc: dict[str, Any], path: Path) -> None:
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with gzip.open(tmp, "wt", encoding="utf-8") as f:
        f.write(json.dumps(doc, separators=(",", ":")))
    os.replace(tmp, path)


@functools.cache
def _houses() -> frozenset[str]:
    from ex2_gym.scenes import SPLITS, house_names

    return frozenset(h for split in SPLITS for h in house_names(split))


def _procedural_house(name: str) -> str:
    """``name`` if it names a procedural house (``test/07``), which :func:`render_view` renders."""
    if name not in _houses():
        raise ValueError("expected a procedural house such as 'train/03'")
    return name


class View(Document):
    """One view of the dataset: where it was seen from and its reference captions."""

    house: Annotated[str, AfterValidator(_procedural_house)]
    pose: Annotated[list[Finite], Field(min_length=3, max_length=3)]
    agent: NonEmptyStr
    room: str
    kinds: list[str]
    references: Annotated[list[NonEmptyStr], Field(min_length=1)]


class DatasetDocument(Document):
    """A house-captions file (see the module docstring)."""

    splits: dict[str, list[View]]
    checksum: str


def load(path: Path = DEFAULT_PATH) -> dict[str, Any]:
    """Read and check a dataset file: its format, generator version, checksum and every view's
    fields (:class:`View`)."""
    import zlib

    rebuild = f"rebuild it with: ex2-captions build -o {path}"
    if not path.is_file():
        raise DatasetError(f"{path}: no such dataset file; {rebuild}")
    try:
        text = gzip.decompress(path.read_bytes())
    except (OSError, EOFError, zlib.error) as exc:
        raise DatasetError(f"{path}: not a readable gzip file ({exc}); {rebuild}") from None
    doc = parse_json(text, str(path), DatasetError, f"; {rebuild}")
    if not isinstance(doc, dict) or doc.get("format") != DATASET_FORMAT or doc.get("version") != DATASET_VERSION:
        raise DatasetError(f"{path}: not an {DATASET_FORMAT} version {DATASET_VERSION} file; {rebuild}")
    if doc.get("generator") != GENERATOR_VERSION:
        raise DatasetError(f"{path}: written by caption generator version {doc.get('generator')}, this ex2-gym has "
                           f"version {GENERATOR_VERSION}; {rebuild}")
    if checksum(doc) != doc.get("checksum"):
        raise DatasetError(f"{path}: checksum mismatch (the file was edited or is incomplete); {rebuild}")
    validate(DatasetDocument, doc, str(path), DatasetError, f"; {rebuild}")
    try:  # valid Unicode throughout (a JSON \\ud800 escape makes a lone surrogate): one pass, not per string
        json.dumps(doc, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        bad = next(f"splits.{k}[{i}]" for k, views in doc["splits"].items() for i, v in enumerate(views)
                   if _has_surrogate(v))
        raise DatasetError(f"{path}: field {bad!r} holds a lone surrogate, which is not valid Unicode; "
                           f"{rebuild}") from None
    return doc


def _has_surrogate(view: dict[str, Any]) -> bool:
    try:
        json.dumps(view, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


__all__ = ["DATASET_FORMAT", "DEFAULT_PATH", "DatasetError", "build", "load", "render_view", "write"]
