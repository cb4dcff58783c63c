"""Navigation scores of one episode record (Table I), pure functions shared by ``ex2-bench``'s
report, the speakers and the submission scorer.

- :func:`area_seen`: floor area seen after the last step, m² (``ex2_gym.sim.topdown``);
- :func:`objects_seen`: the fraction of the house's speaker-category instances seen at ≥ 1 %
  of the image at least once (``None`` for a house without any);
- :func:`surprisal_score`: the paper's measure, reference surprisal summed over 20-step
  windows and averaged (:func:`ex2_gym.metrics.surprisal.navigation_score`);
- :func:`novel_view_surprisal`: the same counting only steps into unvisited poses
  (:func:`ex2_gym.metrics.surprisal.novel_view_score`; gameable by circling in one spot);
- :func:`exploration_surprisal`: the same weighting each step by the floor it shows for the
  first time (:func:`ex2_gym.metrics.surprisal.exploration_score`; ``None`` for records
  before version 3, which lack the per-step ``new_area``);
- :func:`motion`: how the agent moved (not a score): its share of forward steps, of turns
  that undo the turn just before, and its collisions.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from ex2_gym.metrics.surprisal import exploration_score, navigation_score, novel_view_score


def area_seen(record: dict[str, Any]) -> float:
    return float(record["area_seen"][-1])


def objects_seen(record: dict[str, Any]) -> float | None:
    total = record["objects_total"]
    return record["objects_seen"] / total if total else None


def surprisal_score(record: dict[str, Any]) -> float:
    return navigation_score(np.asarray(record["surprisal"]))


def novel_view_surprisal(record: dict[str, Any]) -> float:
    return novel_view_score(np.asarray(record["surprisal"]), record["start"], record["poses"])


def exploration_surprisal(record: dict[str, Any]) -> float | None:
    if "new_area" not in record:
        return None
    return exploration_score(np.asarray(record["surprisal"]), record["new_area"])


def episode_scores(record: dict[str, Any]) -> dict[str, Any]:
    """Every Table I measure of one record, keyed as in the results file."""
    return {"episode": record["episode"], "surprisal": surprisal_score(record),
            "novel_surprisal": novel_view_surprisal(record), "explore_surprisal": exploration_surprisal(record),
            "area": area_seen(record), "objects": objects_seen(record)}


def motion(record: dict[str, Any]) -> dict[str, float]:
    """How one episode moved, from its action string (0 forward, 1 left, 2 right): ``forward``
    (share of the steps), ``reversals`` (share of the steps that turn against the step just
    before, the left/right dithering of issue #9) and ``collisions`` (steps that collided)."""
    actions = record["actions"]
    n = len(actions)
    forward = actions.count("0")
    reversals = sum(1 for a, b in itertools.pairwise(actions) if {a, b} == {"1", "2"})
    return {"forward": forward / n if n else 0.0, "reversals": reversals / n if n else 0.0,
            "collisions": float(record["collisions"])}


__all__ = ["area_seen", "episode_scores", "exploration_surprisal", "motion", "novel_view_surprisal", "objects_seen",
           "surprisal_score"]
