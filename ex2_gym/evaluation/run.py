"""Run an agent over an episode set, recording every episode (``ex2-bench``'s engine).

Episodes are independent: each resets the env to its stored scene and start pose and the
agent with its stored seed, so records do not depend on the number of workers. Workers are
separate processes (``spawn``) with one torch thread each, for the same reason. The reference
surprisal of every step is computed here, from the observations, whatever the agent.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final

import numpy as np

from ex2_gym.evaluation.episodes import Episode
from ex2_gym.evaluation.records import RECORD_FORMAT, RECORD_VERSION, record_path, write_record

MIN_OBJECT_FRACTION = 0.01
RESOLUTION = 84  # the navigation agents' camera (they see 84x84 after preprocessing)
#: The smallest share of a caption's view at which a speaker-category instance is recorded in its
#: decision's ``instances`` (Table III counts those above 1 %; smaller ones are kept for other thresholds).
MIN_RECORDED_FRACTION = 0.001


def house_of(scene: Any, start: Any, speaker: set[int]) -> dict[str, Any]:
    """What of the house an episode can reach from ``start`` (a record's ``house``): the floor it
    can see by exploring (m², :meth:`~ex2_gym.scenes.scene.Scene.explorable_floor` on the
    top-down map's cells: the coverage ratio's denominator), the rooms with a navigable cell in
    it (``[id, type]``), and the speaker-category instances in those rooms (``[id, mpcat40
    name]``; an instance whose room is not one of the scene's rooms, as in a scan without
    regions, counts as reachable)."""
    from ex2_gym.sim.topdown import SEEN_CELL
    from ex2_gym.taxonomy import MPCAT40

    x, y = float(start[0]), float(start[1])
    component = scene.reachable(x, y)  # labelled once, for the rooms and the floor
    rooms = scene.reachable_rooms(x, y, component)
    reachable, known = {r.id for r in rooms}, {r.id for r in scene.rooms}
    floor, cell = scene.explorable_floor(x, y, component), scene.navmap.cell
    k = max(1, int(round(SEEN_CELL / cell)))  # counted on the top-down map's cells, as area seen is
    rows, cols = floor.shape[0] // k, floor.shape[1] // k
    area = float(floor[: rows * k, : cols * k].reshape(rows, k, cols, k).any(axis=(1, 3)).sum()) * (cell * k) ** 2
    return {"reachable_area": round(area, 4), "rooms": [[r.id, r.type] for r in rooms],
            "instances": [[i.id, MPCAT40[i.category]] for i in scene.instances
                          if i.category in speaker and (i.room in reachable or i.room not in known)]}


@dataclass(frozen=True)
class RunSpec:
    agent: str
    agent_options: dict[str, Any] = field(default_factory=dict)
    episode_set: dict[str, str] = field(default_factory=dict)  # name, checksum
    steps: int = 1000
    resolution: int = RESOLUTION
    scene_format: str | None = None  # how a dataset episode set's scenes load
    scene_options: dict[str, Any] = field(default_factory=dict)
    captioner: str | None = None  # module spec; None: record the speaker's signals only
    captioner_options: dict[str, Any] = field(default_factory=dict)
    speaker_period: int = 20  # steps between the speaker's decisions (ex2_gym.speaker)
    scene_root: str | None = None  # the folder a set's relative scene names are joined to
    replay: Replay | None = None  # replay a submission instead of running the agent
    device: str = "cpu"  # where the networks run (ex2_gym.device); not recorded: records are the same
    step_timeout: float = 60.0  # seconds an agent's act (or a captioner's describe) call may take; 0: none
    noise: str = "none"  # the env's noise preset (ex2_gym.sim.noise); a record says which, when not "none"

    def scene_location(self, scene: str) -> str:
        """Where an episode's ``scene`` loads from (``scene_root`` joined, for relative names)."""
        from ex2_gym.evaluation.episodes import scene_location

        return scene_location(scene, self.scene_root)

    def load_scene(self, scene: str):  # type: ignore[no-untyped-def]
        """The episode's scene, loaded as the episode set says."""
        from ex2_gym.scenes import load_scene

        return load_scene(self.scene_location(scene), self.scene_format,
                          tuple(sorted(self.scene_options.items())))


@dataclass(frozen=True)
class Replay:
    """What a replay plays back (``ex2-bench score``): each episode's action string and, when
    the submission has a captioner, its caption texts in decision order and the captioner's
    record block (``spec``, ``options``, ``resolution``, ``privileged``). The agent and the
    captioner are never imported: they are names in the records."""

    actions: dict[str, str]
    captions: dict[str, list[str]] = field(default_factory=dict)
    captioner: dict[str, Any] | None = None


class _ReplayedCaptioner:
    """Stands in for the submitter's captioner: the caption view is rendered at its
    resolution (for the category fractions), the text comes from the submission."""

    privileged = False
    uses_depth = False

    def __init__(self, resolution: list[int]) -> None:
        self.resolution = (int(resolution[0]), int(resolution[1]))


_worker: dict[str, Any] = {}


class EpisodeFailedError(RuntimeError):
    """An episode of the run failed: names the episodes, the agent and the cause."""


class StepTimeoutError(RuntimeError):
    """An agent's or a captioner's call ran past ``RunSpec.step_timeout``."""


class StepAlarm:
    """The real-time limit on each agent or captioner call of a batch (``RunSpec.step_timeout``,
    ``SIGALRM``): the handlers are installed once for the batch and each call only arms and
    disarms the interval timer, so a step pays two system calls. Where no timer is available
    (off the main thread, or off POSIX) or ``seconds`` is 0, calls run without a limit.

    Time the process spends stopped (Ctrl-Z then ``fg``, ``kill -STOP`` then ``-CONT``) does not
    count: ``SIGCONT`` gives the call in progress its whole limit again. A timer that ran out
    while the process was stopped is delivered with that ``SIGCONT``, and Python runs the
    ``SIGALRM`` handler first, so an expiry waits :data:`GRACE_S` once before it raises, which
    lets a ``SIGCONT`` that came with it cancel it."""

    #: Seconds an expired timer waits for a ``SIGCONT`` delivered with it before it raises.
    GRACE_S: Final[float] = 0.05

    def __init__(self, seconds: float) -> None:
        import signal
        import threading

        self.seconds = seconds
        self.enabled = seconds > 0 and hasattr(signal, "setitimer") and \
            threading.current_thread() is threading.main_thread()
        self.what = ""
        self._armed = False
        self._expiring = False
        self._previous: Any = None
        self._previous_continue: Any = None

    def _expired(self, signum: int, frame: Any) -> None:
        import signal

        if not self._armed:
            return
        if not self._expiring:  # wait for a SIGCONT delivered with this alarm
            self._expiring = True
            signal.setitimer(signal.ITIMER_REAL, self.GRACE_S)
            return
        raise StepTimeoutError(f"{self.what} did not return within {self.seconds:g} s (--step-timeout)")

    def _continued(self, signum: int, frame: Any) -> None:
        import signal

        if self._armed:  # the process was stopped during the call: restart its limit
            self._expiring = False
            signal.setitimer(signal.ITIMER_REAL, self.seconds)

    def __enter__(self) -> StepAlarm:
        import signal

        if self.enabled:
            self._previous = signal.signal(signal.SIGALRM, self._expired)
            self._previous_continue = signal.signal(signal.SIGCONT, self._continued)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        if self.enabled:
            self._armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._previous)
            signal.signal(signal.SIGCONT, self._previous_continue)

    @contextmanager
    def limit(self, what: str) -> Iterator[None]:
        """Raise :class:`StepTimeoutError` naming ``what`` if the block runs past the limit."""
        if not self.enabled:
            yield
            return
        import signal

        self.what = what
        self._expiring = False
        self._armed = True
        signal.setitimer(signal.ITIMER_REAL, self.seconds)
        try:
            yield
        finally:
            self._armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)


def _die_with_parent() -> None:
    """Exit this worker as soon as the process that started it is gone (no orphans)."""
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True, name="ex2-die-with-parent").start()


def _init_worker(spec: RunSpec, progress: Any = None) -> None:
    """Build what a worker keeps between batches; a failure is kept and raised by the first
    batch (:func:`run_batch`), so its cause reaches the user instead of a broken pool.
    ``progress``: a queue the worker tells which episodes it is at (:func:`_report`), so that
    the driver can say where a worker that died was."""
    _die_with_parent()
    _worker["progress"] = progress
    try:
        _start_worker(spec)
    except Exception as exc:
        import traceback

        frames = traceback.extract_tb(exc.__traceback__)
        where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
        _worker["start_error"] = f"a worker could not start: {type(exc).__name__}: {exc}{where}"


def _start_worker(spec: RunSpec, built: tuple[Any, Any] | None = None) -> None:
    """Build what a worker keeps: the reference model, and the agent and captioner (``built``:
    the ones the caller already made for this spec, in this process)."""
    import torch

    from ex2_gym.device import hold_freed_memory

    torch.set_num_threads(1)
    hold_freed_memory()
    from ex2_gym.agents import load_agent
    from ex2_gym.metrics.surprisal import ReferenceSurprisal

    _worker["spec"] = spec
    _worker["reference"] = ReferenceSurprisal(device=spec.device)
    _worker["envs"] = []
    _worker["captioner"] = None
    if spec.replay is not None:
        _worker["agents"] = []
        if spec.replay.captioner is not None:
            _worker["captioner"] = _ReplayedCaptioner(spec.replay.captioner["resolution"])
        return
    if built is not None:
        agent, captioner = built
    else:
        with StepAlarm(spec.step_timeout) as alarm:
            with alarm.limit(f"loading agent {spec.agent!r} (its import and make_agent)"):
                agent, captioner = load_agent(spec.agent, default_device=spec.device, **spec.agent_options), None
            if spec.captioner:
                from ex2_gym.captioning import load_captioner

                with alarm.limit(f"loading captioner {spec.captioner!r} (its import and make_captioner)"):
                    captioner = load_captioner(spec.captioner, default_device=spec.device, **spec.captioner_options)
    _worker["agents"] = [agent]  # more copies are made when a batch needs them (per-episode agents)
    _worker["captioner"] = captioner


def _env():  # type: ignore[no-untyped-def]
    import gymnasium as gym

    import ex2_gym  # noqa: F401

    spec: RunSpec = _worker["spec"]
    return gym.make("ExploreExplain-v0", scene="test/00", width=spec.resolution, height=spec.resolution,
                    max_episode_steps=None, format=spec.scene_format, scene_options=spec.scene_options,
                    noise=None if spec.noise == "none" else spec.noise).unwrapped


def is_batched(agent: object) -> bool:
    """Whether ``agent`` steps several episodes at once (``reset_batch`` and ``act_batch``)."""
    return callable(getattr(agent, "reset_batch", None)) and callable(getattr(agent, "act_batch", None))


class _Episode:
    """What the runner accumulates for one episode of a batch."""

    def __init__(self, episode: Episode, env: Any, spec: RunSpec) -> None:
        from ex2_gym.taxonomy import speaker_category_indices
        from ex2_gym.wrappers import FrameStack

        resolution = spec.resolution
        self.episode, self.env = episode, env
        env.drop_cached_scenes()
        self.obs, self.info = env.reset(seed=episode.seed, options={"scene": spec.scene_location(episode.scene),
                                                                    "start_pose": episode.start})
        self.speaker = set(speaker_category_indices())
        self.house_objects = {i.id for i in env.sim.scene.instances if i.category in self.speaker}
        self.house = house_of(env.sim.scene, episode.start, self.speaker)
        self.seen: set[int] = set()
        self.look()
        self.stack = FrameStack(resolution, resolution)
        self.frames = [self.stack.reset(self.obs)]
        self.actions: list[int] = []
        self.poses: list[list[float]] = []
        self.surprisal: list[float] = []
        self.area: list[float] = []
        self.new_area: list[float] = []
        self.collisions = 0
        self.decisions: list[dict[str, Any]] = []
        self._caption_renderer: tuple[str, Any] | None = None

    def look(self) -> None:
        info = self.info
        big = info["visible_fractions"] >= MIN_OBJECT_FRACTION
        for iid, cat in zip(info["visible_ids"][big], info["visible_categories"][big]):
            if int(cat) in self.speaker:
                self.seen.add(int(iid))

    def step(self, a: int, t: int, spec: RunSpec, reference: Any) -> None:
        steps = spec.steps
        self.obs, _, _, _, self.info = self.env.step(a)
        self.look()
        self.actions.append(a)
        self.poses.append([round(float(v), 3) for v in self.info["true_pose"]])  # the agent's may drift
        self.collisions += bool(self.info["collision"])
        self.new_area.append(round(float(self.info["new_area"]), 4))
        self.frames.append(self.stack.step(self.obs))
        if (t + 1) % 50 == 0 or t + 1 == steps:
            self.area.append(round(self.info["area_seen"], 4))
        if (t + 1) % spec.speaker_period == 0:
            room = self.env.sim.scene.room_at(*self.info["true_pose"][:2])
            self.decisions.append({"step": t + 1, "objects": int(self.info["num_speaker_objects"]),
                                   "depth": round(float(self.info["mean_depth"]), 5),
                                   "room": None if room is None else room.id})
        if len(self.frames) == 201 or t + 1 == steps:  # score in chunks, keep memory small
            n = len(self.frames) - 1
            self.surprisal.extend(float(s) for s in reference.score(np.stack(self.frames),
                                                                       np.array(self.actions[-n:])))
            self.frames = self.frames[-1:]


    def caption_view(self, captioner: Any) -> tuple[Any, dict[str, float], list[list[Any]]]:
        """The view at the captioner's resolution from the agent's pose, its category
        fractions, and its speaker-category instances as ``[id, mpcat40 name, fraction]``
        (those covering at least :data:`MIN_RECORDED_FRACTION` of it)."""
        from ex2_gym.captioning import View
        from ex2_gym.sim import CameraConfig
        from ex2_gym.sim.renderer import Renderer
        from ex2_gym.taxonomy import MPCAT40

        sim = self.env.sim
        if self._caption_renderer is None or self._caption_renderer[0] != sim.scene.name:
            w, h = captioner.resolution
            self._caption_renderer = (sim.scene.name, Renderer(sim.scene, CameraConfig(w, h, sim.camera.hfov)))
        frame = sim.render_with(self._caption_renderer[1])
        frac = np.bincount(frame.category.ravel(), minlength=len(MPCAT40)) / frame.category.size
        fractions = {MPCAT40[i]: round(float(f), 5) for i, f in enumerate(frac) if f > 0}
        ids, counts = np.unique(frame.instance, return_counts=True)
        category = sim.scene.instance_category
        instances = [[int(i), MPCAT40[int(category[i])], round(float(c) / frame.instance.size, 5)]
                     for i, c in zip(ids, counts)
                     if i and int(category[i]) in self.speaker and c >= MIN_RECORDED_FRACTION * frame.instance.size]
        privileged = getattr(captioner, "privileged", False) is True
        view = View(frame.rgb, frame.depth if getattr(captioner, "uses_depth", False) else None,
                    frame.category if privileged else None, frame.instance if privileged else None)
        return view, fractions, instances


def _caption(eps: list[_Episode], spec: RunSpec, captioner: Any, alarm: StepAlarm) -> None:
    """Caption the current view of every episode of the batch, once, with one describe() call."""
    from ex2_gym.captioning import check_captions

    views = [e.caption_view(captioner) for e in eps]
    step = eps[0].decisions[-1]["step"]
    where = f"step {step} of {', '.join(e.episode.id for e in eps)}"
    if spec.replay is not None:
        texts = [spec.replay.captions[e.episode.id][len(e.decisions) - 1] for e in eps]
    else:
        try:
            with alarm.limit(f"captioner {spec.captioner!r}'s describe() at {where}"):
                texts = captioner.describe([v[0] for v in views])
        except StepTimeoutError:
            raise
        except Exception as exc:
            raise RuntimeError(f"captioner {spec.captioner!r} raised {type(exc).__name__} at {where}: {exc}") from exc
        texts = check_captions(str(spec.captioner), texts, len(eps), where)
    for e, text, (_, fractions, instances) in zip(eps, texts, views):
        e.decisions[-1].update(text=text, category_fractions=fractions, instances=instances)


def _check_action(a: object, spec: RunSpec, t: int, episode: Episode) -> int:
    if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not 0 <= int(a) <= 2:
        raise ValueError(f"agent {spec.agent!r} returned action {a!r} at step {t} of {episode.id}; "
                         "act() must return 0 (forward), 1 (left) or 2 (right)")
    return int(a)


def _actions(t: int, eps: list[_Episode], agents: list[Any], spec: RunSpec, batched: bool,
             privileged: bool) -> list[Any]:
    """The actions of step ``t`` of every episode of a batch: replayed, from a batched agent
    (one call for all), or from each episode's own agent."""
    from ex2_gym.agents import agent_info

    if spec.replay is not None:
        return [int(spec.replay.actions[e.episode.id][t]) for e in eps]
    infos = [agent_info(e.info, privileged) for e in eps]
    if batched:
        acts = list(agents[0].act_batch([e.obs for e in eps], infos))
        if len(acts) != len(eps):
            raise ValueError(f"agent {spec.agent!r}: act_batch returned {len(acts)} actions for "
                             f"{len(eps)} episodes at step {t}")
        return acts
    return [agent.act(e.obs, info) for agent, e, info in zip(agents, eps, infos)]


def _record(e: _Episode, spec: RunSpec, reference: str) -> dict[str, Any]:
    """The episode record (``ex2_gym.evaluation.records``) of a finished episode."""
    ep, replay = e.episode, spec.replay
    doc: dict[str, Any] = {
        "format": RECORD_FORMAT, "version": RECORD_VERSION, "episode": ep.id, "scene": ep.scene,
        "start": list(ep.start), "seed": ep.seed,
        "agent": {"spec": spec.agent, "options": spec.agent_options}, "episode_set": spec.episode_set,
        "reference": reference, "steps": spec.steps, "actions": "".join(map(str, e.actions)),
        "poses": e.poses, "collisions": e.collisions, "area_seen": e.area, "new_area": e.new_area,
        "surprisal": [round(s, 5) for s in e.surprisal],
        "objects_seen": len(e.seen & e.house_objects), "objects_total": len(e.house_objects),
        "seen_instances": sorted(e.seen & e.house_objects),
        "speaker_period": spec.speaker_period, "decisions": e.decisions, "house": e.house,
    }
    if spec.noise != "none":
        doc["noise"] = spec.noise
    if replay is not None and replay.captioner is not None:
        doc["captioner"] = replay.captioner
    elif _worker["captioner"] is not None:
        cap = _worker["captioner"]
        doc["captioner"] = {"spec": spec.captioner, "options": spec.captioner_options,
                            "resolution": list(cap.resolution),
                            "privileged": getattr(cap, "privileged", False) is True}
        if getattr(cap, "provenance", None) is not None:
            doc["captioner"]["provenance"] = cap.provenance
    return doc


def run_batch(episodes: list[Episode], out: Path | None) -> list[dict[str, Any]]:
    """Run ``episodes`` in lockstep in this worker (one env each; a batched agent is called
    once per step for all of them, a per-episode agent has one copy per episode) and write
    their records into ``out``; return their summaries (with ``out=None``, each summary
    carries its record under ``"record"`` instead: the Ray backend's workers may not share
    the driver's disk). An episode's record does not depend on the batch it ran in."""
    from ex2_gym.agents import is_privileged, load_agent
    from ex2_gym.metrics.surprisal import navigation_score

    if "start_error" in _worker:
        raise RuntimeError(_worker["start_error"])
    spec: RunSpec = _worker["spec"]
    ref = _worker["reference"]
    agents: list[Any] = _worker["agents"]
    replay = spec.replay
    batched = replay is None and is_batched(agents[0])
    if replay is None and not batched:
        with StepAlarm(spec.step_timeout) as alarm:
            while len(agents) < len(episodes):
                with alarm.limit(f"agent {spec.agent!r}'s make_agent (a copy for each episode of the batch)"):
                    agents.append(load_agent(spec.agent, default_device=spec.device, **spec.agent_options))
    envs: list[Any] = _worker["envs"]
    while len(envs) < len(episodes):
        envs.append(_env())
    privileged = replay is None and is_privileged(agents[0])
    eps = [_Episode(e, env, spec) for e, env in zip(episodes, envs)]
    ids = ", ".join(e.id for e in episodes)
    captioner = _worker["captioner"]
    with StepAlarm(0 if replay is not None else spec.step_timeout) as alarm:  # a replay calls no agent
        if batched:
            with alarm.limit(f"agent {spec.agent!r}'s reset_batch() of {ids}"):
                agents[0].reset_batch([e.seed for e in episodes])
        elif replay is None:
            for agent, episode in zip(agents, episodes):
                with alarm.limit(f"agent {spec.agent!r}'s reset() of {episode.id}"):
                    agent.reset(episode.seed)
        for t in range(spec.steps):
            _report(ids, t)
            with alarm.limit(f"agent {spec.agent!r}'s act() at step {t} of {ids}"):
                acts = _actions(t, eps, agents, spec, batched, privileged)
            for e, a in zip(eps, acts):
                e.step(_check_action(a, spec, t, e.episode), t, spec, ref)
            if captioner is not None and (t + 1) % spec.speaker_period == 0:
                _caption(eps, spec, captioner, alarm)
    summaries = []
    for e in eps:
        ep = e.episode
        doc = _record(e, spec, ref.version)
        summary = {"episode": ep.id, "surprisal": navigation_score(np.asarray(e.surprisal)),
                   "area": e.area[-1] if e.area else math.nan}
        if out is None:
            summary["record"] = doc
        else:
            write_record(record_path(out, ep.id), doc)
        summaries.append(summary)
    return summaries


def _report(ids: str, step: int) -> None:
    """Tell the driver (when it listens) that this worker is at ``step`` of episodes ``ids``."""
    queue = _worker.get("progress")
    if queue is not None:
        queue.put((os.getpid(), ids, step))


def run_episode(episode: Episode, out: Path) -> dict[str, Any]:
    """Run one episode in this worker and write its record; return a summary."""
    return run_batch([episode], out)[0]


def batches(episodes: list[Episode], size: int) -> list[list[Episode]]:
    """Episodes in batches of at most ``size``: grouped by scene (scenes in their order of
    first appearance), then cut in order, so that an env mostly stays in its house (each env
    keeps the simulator of its current scene only)."""
    by_scene: dict[str, list[Episode]] = {}
    for e in episodes:
        by_scene.setdefault(e.scene, []).append(e)
    ordered = [e for eps in by_scene.values() for e in eps]
    return [ordered[i:i + size] for i in range(0, len(ordered), size)]


def run_episodes(spec: RunSpec, episodes: list[Episode], out: Path, workers: int = 1,
                 batch: int = 8, backend: str = "process", ray_address: str | None = None,
                 built: tuple[Any, Any] | None = None) -> Iterator[dict[str, Any]]:
    """Run ``episodes`` with ``workers`` processes (``backend="process"``) or Ray actors
    (``"ray"``, :func:`run_episodes_ray`), ``batch`` episodes in lockstep each; yield each
    summary as its record lands. ``built``: the agent and captioner (or None) the caller made
    for ``spec``, which one worker in this process uses instead of building them again."""
    if backend == "ray":
        yield from run_episodes_ray(spec, episodes, out, workers, batch, ray_address)
        return
    if backend != "process":
        raise ValueError(f"backend={backend!r}: expected 'process' or 'ray'")
    if workers == 1:
        yield from run_episodes_here(spec, episodes, out, batch, built)
        return
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    os.environ["OMP_NUM_THREADS"] = "1"  # inherited by the spawned workers
    context = get_context("spawn")
    progress = _Progress(context)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                               initargs=(spec, progress.queue))
    finished = False
    try:
        jobs = {pool.submit(run_batch, b, out): b for b in batches(episodes, batch)}
        done = 0
        for fut in as_completed(jobs):
            try:
                summaries = fut.result()
            except BrokenProcessPool:
                raise EpisodeFailedError(_died(spec, pool, done, out, progress)) from None
            except Exception as exc:  # the first failing batch stops the run; finished records stay
                raise _failed(spec, jobs[fut], out, exc) from None
            done += len(summaries)
            yield from summaries
        finished = True
    finally:
        progress.close()
        if finished:
            pool.shutdown(wait=True)
        else:  # a failure or an interrupt: drop the queued batches and stop the running ones
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()


class _Progress:
    """Where each worker is: workers put ``(pid, episode ids, step)`` on :attr:`queue` at every
    step (a ``SimpleQueue``: ``put`` writes at once, with no feeder thread that a dying worker
    would take its last messages with), and a thread of the driver keeps the latest per worker,
    so that the pipe never fills."""

    def __init__(self, context: Any) -> None:
        import threading

        self.queue = context.SimpleQueue()
        self.at: dict[int, tuple[str, int]] = {}
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while True:
            try:
                message = self.queue.get()
            except Exception:  # a message cut short by a death, or the pipe closed: stop listening
                return
            if message is None:
                return
            pid, ids, step = message
            self.at[pid] = (ids, step)

    def close(self) -> None:
        self.queue.put(None)
        self._thread.join(timeout=1.0)

    def settled(self) -> dict[int, tuple[str, int]]:
        """The latest position of each worker, after what is in the pipe has been read."""
        import time

        time.sleep(0.2)
        return dict(self.at)


def _died(spec: RunSpec, pool: ProcessPoolExecutor, done: int, out: Path, progress: _Progress) -> str:
    """What to say when a worker process died (a crash in native code, ``os._exit``, a kill,
    running out of memory): how it ended, where it was (its episodes and step, from the workers'
    ``progress``), and whether any episode had finished before."""
    import signal

    at = progress.settled()
    deaths = []
    listed = dict(getattr(pool, "_processes", None) or {})
    for pid, proc in listed.items():
        proc.join(timeout=0.2)  # the dead one is reaped (its exit code set); the others are not waited for
        if proc.exitcode not in (None, 0):
            deaths.append((proc.exitcode == -signal.SIGTERM, proc.exitcode, pid))
    how = where = ""
    gone = [pid for pid in at if pid not in listed]  # the pool may already have dropped the dead one
    if not deaths and len(gone) == 1:
        where = f" at step {at[gone[0]][1]} of episode(s) {at[gone[0]][0]}"
    if deaths:  # the pool terminates the other workers (SIGTERM) once one has died: name the first death
        _, code, pid = sorted(deaths)[0]
        how = f" (killed by {signal.Signals(-code).name})" if code < 0 and -code in signal.valid_signals() else \
            f" (exit code {code})"
        if pid in at:
            where = f" at step {at[pid][1]} of episode(s) {at[pid][0]}"
        elif at or done:
            where = " before its first episode"
    if done == 0 and not where:
        return (f"a worker process of agent {spec.agent!r} died{how} before any episode finished: at start-up "
                "(importing or building the agent or the captioner) or in its first episodes; run one episode "
                "with --workers 1 to see the cause")
    kept = f"{done} episodes had finished; their records in {out} are kept" if done else "no episode had finished"
    return (f"a worker process of agent {spec.agent!r} died{how}{where} ({kept}): a crash in native code, "
            "os._exit, a kill or running out of memory; rerun that episode with --workers 1 to see the cause, "
            "or the same command to resume")


def _cause(exc: BaseException) -> str:
    from ex2_gym.plugins import exit_cause

    if isinstance(exc, SystemExit):
        return f"it {exit_cause(exc)}"
    return f"{type(exc).__name__}: {exc}"


def _failed(spec: RunSpec, batch: list[Episode], out: Path, exc: BaseException) -> EpisodeFailedError:
    ids = ", ".join(e.id for e in batch)
    with_captioner = f" and captioner {spec.captioner!r}" if spec.captioner else ""
    return EpisodeFailedError(
        f"episode(s) {ids} failed with agent {spec.agent!r}{with_captioner}: {_cause(exc)}. "
        f"The records already written in {out} are kept; fix the cause and rerun the same command to resume")


def run_episodes_here(spec: RunSpec, episodes: list[Episode], out: Path, batch: int = 8,
                      built: tuple[Any, Any] | None = None) -> Iterator[dict[str, Any]]:
    """Run ``episodes`` in this process, ``batch`` in lockstep (one worker without a process,
    as stable-baselines3's ``DummyVecEnv`` steps its envs in the caller): the same records as a
    worker process writes, without its start-up (imports, agent and reference model built
    again). Torch runs on one thread meanwhile, as in a worker; the caller's setting and
    worker state are restored afterwards."""
    import torch

    threads, kept = torch.get_num_threads(), dict(_worker)
    _worker.clear()
    try:
        try:
            _start_worker(spec, built)
        except (Exception, SystemExit) as exc:  # an agent's sys.exit is its failure, not the bench's exit
            raise EpisodeFailedError(f"agent {spec.agent!r} could not start: {_cause(exc)}. Nothing "
                                     f"was run; fix the cause and rerun the same command") from None
        for b in batches(episodes, batch):
            try:
                summaries = run_batch(b, out)
            except (Exception, SystemExit) as exc:  # the first failing batch stops the run; finished records stay
                raise _failed(spec, b, out, exc) from None
            yield from summaries
    finally:
        _worker.clear()
        _worker.update(kept)
        torch.set_num_threads(threads)


#: Seconds to wait for a Ray cluster's head to accept a connection before giving up.
RAY_CONNECT_TIMEOUT: float = 15.0


def check_ray_address(address: str | None, timeout: float = RAY_CONNECT_TIMEOUT) -> None:
    """Fail fast, naming the address, when a Ray head given as ``HOST:PORT`` (or
    ``ray://HOST:PORT``) accepts no connection within ``timeout`` s: Ray itself retries for
    as long as the cluster takes to come up. ``None``, ``auto`` and ``local`` are Ray's to resolve."""
    import socket

    if not address or address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise EpisodeFailedError(f"--ray-address {address!r}: expected HOST:PORT (e.g. 10.0.0.5:6379), "
                                 "ray://HOST:PORT, auto or local")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise EpisodeFailedError(f"--ray-address {address!r}: no Ray head answers there within {timeout:g} s "
                                 f"({exc.strerror or exc}); start it with 'ray start --head', or pass the "
                                 "address it printed") from None


def run_episodes_ray(spec: RunSpec, episodes: list[Episode], out: Path, workers: int = 1, batch: int = 8,
                     address: str | None = None) -> Iterator[dict[str, Any]]:
    """The Ray backend: ``workers`` actors (one CPU each) anywhere in the cluster at
    ``address`` (``None``: a local Ray instance started here, or the one ``RAY_ADDRESS``
    names), each holding what a local worker holds (agent, reference model, envs) and
    running batches; records come back to this process and are written here, so nodes need
    ex2-gym installed (and a dataset set's scenes under the same scene root), not a shared
    disk. The first failing batch stops the run, as locally."""
    try:
        import ray
    except ImportError:
        raise EpisodeFailedError("--backend ray needs Ray: pip install 'ex2-gym[ray]'") from None
    from ray.exceptions import RayActorError, RayTaskError

    from ex2_gym.plugins import plugin_search_path

    started = not ray.is_initialized()
    if started:
        check_ray_address(address or os.environ.get("RAY_ADDRESS"))
        env_vars = {"OMP_NUM_THREADS": "1"}
        added = plugin_search_path()  # an agent found in the current folder or given as a file
        if added:
            env_vars["PYTHONPATH"] = os.pathsep.join(
                [*filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep)), *added])
        ray.init(address=address, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env_vars})

    @ray.remote(num_cpus=1)
    class _Worker:
        def __init__(self, spec: RunSpec) -> None:
            _init_worker(spec)

        def run(self, batch: list[Episode]) -> list[dict[str, Any]]:
            return run_batch(batch, None)

    actors = [_Worker.remote(spec) for _ in range(workers)]  # type: ignore[attr-defined]  # a Ray actor class
    todo = batches(episodes, batch)
    running: dict[Any, tuple[Any, list[Episode]]] = {}
    try:
        free = list(actors)
        while todo or running:
            while free and todo:
                actor, b = free.pop(), todo.pop(0)
                running[actor.run.remote(b)] = (actor, b)
            ready, _ = ray.wait(list(running), num_returns=1)
            actor, b = running.pop(ready[0])
            try:
                summaries = ray.get(ready[0])
            except (RayTaskError, RayActorError) as exc:
                cause = getattr(exc, "cause", None) or exc
                ids = ", ".join(e.id for e in b)
                raise EpisodeFailedError(
                    f"episode(s) {ids} failed with agent {spec.agent!r} on Ray: {type(cause).__name__}: "
                    f"{str(cause).strip().splitlines()[-1] if str(cause).strip() else ''}. The records already "
                    f"written in {out} are kept; fix the cause and rerun the same command to resume") from None
            free.append(actor)
            for summary in summaries:
                write_record(record_path(out, summary["episode"]), summary.pop("record"))
                yield summary
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()


__all__ = ["EpisodeFailedError", "Replay", "RunSpec", "batches", "is_batched", "run_batch", "run_episode",
           "run_episodes", "run_episodes_ray"]
