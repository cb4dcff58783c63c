"""Speaker policies: when the agent talks (eX², Section III-B, Table II).

The bench asks the speaker every :data:`SPEAK_PERIOD` steps (steps 20, 40, ..., 1,000: 50
decisions in a 1,000-step episode; the paper's loquacities, at most 43.3 per episode, and its
20-step surprisal window both point to this period). At each decision it records the three
signals of :class:`SpeakerSignals` and one caption of the view; a policy with its threshold
is then a filter over the decisions, so every column of Table II comes from one navigation
run and can be re-applied to a record (:func:`speaking_steps`).

- **object-driven**: O, the number of visible instances of the 15 speaker categories
  (``info["num_speaker_objects"]`` of the agent's view); speaks when O > threshold
  (1, 3, 5);
- **depth-driven**: D, the mean normalised depth of the agent's view
  (``info["mean_depth"]``, 1 = 10 m); speaks when D > threshold (0.25, 0.5, 0.75);
- **curiosity-driven**: S, the reference surprisal summed over the last 20 steps, on the
  paper's Table I scale (:func:`paper_scale`); speaks when S > threshold (0.7, 0.85, 1.0).

In every case the policy speaks when its signal exceeds the threshold: the paper's
loquacities fall as each threshold rises.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Final, Protocol

import numpy as np

SPEAK_PERIOD: Final[int] = 20
#: Policy name -> its thresholds in Table II.
THRESHOLDS: Final[dict[str, tuple[float, ...]]] = {
    "object": (1.0, 3.0, 5.0),
    "depth": (0.25, 0.5, 0.75),
    "curiosity": (0.7, 0.85, 1.0),
}
#: The random agent's mean S on the paper's scale (Table I: 0.333 per 20-step window).
PAPER_RANDOM_S: Final[float] = 0.333
SCALE_PATH: Final[Path] = Path(__file__).parent / "metrics" / "reference" / "speaker-scale-v1.json"
SCALE_VERSION: Final[str] = "speaker-scale-v1"


@dataclass(frozen=True)
class SpeakerSignals:
    """What the speaker policies read at one decision: the step, O, D and S."""

    step: int
    objects: int
    depth: float
    surprisal: float


class SpeakerPolicy(Protocol):
    """A policy: a name, a threshold and the decision it takes on one set of signals."""

    name: str
    threshold: float

    def __call__(self, signals: SpeakerSignals) -> bool: ...


@dataclass(frozen=True)
class ObjectDriven:
    """Speaks when more than ``threshold`` speaker-category objects are in view."""

    threshold: float
    name: str = "object"

    def __call__(self, signals: SpeakerSignals) -> bool:
        return signals.objects > self.threshold


@dataclass(frozen=True)
class DepthDriven:
    """Speaks when the mean normalised depth exceeds ``threshold``."""

    threshold: float
    name: str = "depth"

    def __call__(self, signals: SpeakerSignals) -> bool:
        return signals.depth > self.threshold


@dataclass(frozen=True)
class CuriosityDriven:
    """Speaks when the last 20 steps' reference surprisal, on the paper's scale, exceeds
    ``threshold``."""

    threshold: float
    name: str = "curiosity"

    def __call__(self, signals: SpeakerSignals) -> bool:
        return signals.surprisal > self.threshold


_KINDS = {"object": ObjectDriven, "depth": DepthDriven, "curiosity": CuriosityDriven}


def make_policy(name: str, threshold: float) -> SpeakerPolicy:
    """A policy by name (``object``, ``depth``, ``curiosity``) and threshold."""
    if name not in _KINDS:
        raise ValueError(f"speaker policy {name!r}: expected one of {', '.join(_KINDS)}")
    if not isinstance(threshold, (int, float)) or not np.isfinite(threshold):
        raise ValueError(f"speaker threshold {threshold!r} for {name!r}: expected a finite number")
    return _KINDS[name](float(threshold))  # type: ignore[return-value]


def table_policies() -> list[SpeakerPolicy]:
    """The nine policies of Table II, in the paper's column order."""
    return [make_policy(name, th) for name, ths in THRESHOLDS.items() for th in ths]


def decision_steps(steps: int, period: int = SPEAK_PERIOD) -> list[int]:
    """The steps at which the speaker is asked: ``period``, ``2 period``, ... up to ``steps``."""
    if period < 1:
        raise ValueError(f"speaker period {period!r}: expected a positive number of steps")
    return list(range(period, steps + 1, period))


def window_surprisal(per_step: Sequence[float], step: int, window: int = SPEAK_PERIOD) -> float:
    """The reference surprisal summed over the ``window`` steps ending at ``step`` (1-based:
    step t is the transition into the t-th observation, ``per_step[t - 1]``)."""
    s = np.asarray(per_step, dtype=np.float64)
    return float(s[max(0, step - window):step].sum())


class SpeakerScaleError(RuntimeError):
    """The shipped speaker scale file is missing or was changed."""


@cache
def _scale_document(path: Path = SCALE_PATH) -> dict[str, object]:
    if not path.is_file():
        raise SpeakerScaleError(f"speaker scale {path} not found; reinstall ex2-gym")
    doc = json.loads(path.read_text())
    body = {k: v for k, v in doc.items() if k != "sha256"}
    digest = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
    if doc.get("version") != SCALE_VERSION or doc.get("sha256") != digest:
        raise SpeakerScaleError(f"{path}: not an unmodified {SCALE_VERSION} file (version or SHA-256 "
                                  "mismatch); reinstall ex2-gym, the curiosity thresholds depend on it")
    return doc


def paper_scale() -> float:
    """The frozen factor that maps the reference model's 20-step surprisal onto the paper's
    Table I scale (``speaker-scale-v1.json`` beside the reference model: the random agent on
    the ``val`` set has mean S = 0.333 there)."""
    return float(_scale_document()["factor"])  # type: ignore[arg-type]


def signals_of(step: int, objects: int, depth: float, per_step_surprisal: Sequence[float],
               scale: float | None = None) -> SpeakerSignals:
    """The signals at a decision from a record's values (S from the per-step surprisal)."""
    factor = paper_scale() if scale is None else scale
    return SpeakerSignals(step, int(objects), float(depth), factor * window_surprisal(per_step_surprisal, step))


def speaking_steps(policy: SpeakerPolicy, signals: Sequence[SpeakerSignals]) -> list[int]:
    """The decisions at which ``policy`` speaks (indices into ``signals``)."""
    return [i for i, s in enumerate(signals) if policy(s)]


def calibrate(records: Sequence[dict[str, object]], target: float = PAPER_RANDOM_S) -> dict[str, object]:
    """The scale factor from navigation records of the random agent: ``target`` over the mean
    20-step reference surprisal at the decisions. The records must be of one run (one
    reference model, episode set and agent). Returns the file's content (without the
    checksum)."""
    first = records[0]
    for r in records:
        differs = next((k for k in ("reference", "episode_set", "agent") if r.get(k) != first.get(k)), None)
        if differs is not None:
            raise ValueError(f"episode {r.get('episode')!r}: its {differs} {r.get(differs)!r} is not the first "
                             f"record's {first.get(differs)!r}; calibrate from the records of one run")
    sums = [window_surprisal(r["surprisal"], t)  # type: ignore[arg-type]
            for r in records for t in decision_steps(int(r["steps"]))]  # type: ignore[call-overload]
    mean = float(np.mean(sums))
    return {"version": SCALE_VERSION, "factor": target / mean, "target": target, "mean_reference_s": mean,
            "decisions": len(sums), "episodes": len(records), "reference": first["reference"],
            "episode_set": first["episode_set"], "agent": first["agent"],
            "recipe": "random agent (baselines.random) on the val set, S = reference surprisal summed over the "
                      f"{SPEAK_PERIOD} steps before each decision; factor = {target} / mean S",
            "command": "ex2-bench --agent baselines.random --split val --out bench-runs/random-val && "
                       "python benchmark/speaker_scale.py bench-runs/random-val"}


def write_scale(doc: dict[str, object], path: Path) -> Path:
    """Write the scale document ``doc`` to ``path`` with its checksum (the checkout's
    ``benchmark/speaker_scale.py`` writes the shipped one)."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    body["sha256"] = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
    path.write_text(json.dumps(body, indent=1, sort_keys=True) + "\n")
    _scale_document.cache_clear()
    return path
