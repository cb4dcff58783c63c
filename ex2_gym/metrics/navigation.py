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
- :func:`coverage_ratio`: area seen as a share of the floor explorable from the start (the
  visible floor of the regions the start's navigable component reaches, counted on the same
  5 cm cells; version-4 records), as exploration papers report it (Active Neural SLAM's
  "coverage ratio"); floor seen in a region the agent cannot enter counts in area seen, not in
  the denominator, so the ratio may pass 1 in a house with such views;
- :func:`area_at`: area seen after the first N steps, for N in :data:`BUDGETS` (the field's
  "coverage at several budgets"), from the record's area every 50 steps;
- :func:`motion`: how the agent moved (not a score): its share of forward steps, of turns
  that undo the turn just before, and its collisions.
"""

from __future__ import annotations

import itertools
from typing import Any, Final

import numpy as np

from ex2_gym.metrics.surprisal import exploration_score, navigation_score, novel_view_score

#: The step budgets at which area seen and the coverage ratio are reported; the last is the
#: shipped sets' episode length, where they are ``area`` and ``coverage`` themselves.
BUDGETS: Final[tuple[int, ...]] = (100, 250, 500, 1000)
#: Steps between the record's ``area_seen`` entries (and the last step).
AREA_EVERY: Final[int] = 50


def area_seen(record: dict[str, Any]) -> float:
    return float(record["area_seen"][-1])


def area_at(record: dict[str, Any], steps: int) -> float | None:
    """Area seen (m²) after the first ``steps`` steps (a multiple of 50, or the episode's
    length); ``None`` for an episode shorter than that."""
    if steps == record["steps"]:
        return area_seen(record)
    if steps > record["steps"] or steps % AREA_EVERY:
        return None
    return float(record["area_seen"][steps // AREA_EVERY - 1])


def reachable_area(record: dict[str, Any]) -> float | None:
    """The floor explorable from the start, m² (version-4 records; ``None`` before)."""
    value = (record.get("house") or {}).get("reachable_area")
    return None if value is None else float(value)


def coverage_ratio(record: dict[str, Any], steps: int | None = None) -> float | None:
    """Area seen (after ``steps``, default the whole episode) over the explorable floor."""
    total, seen = reachable_area(record), area_seen(record) if steps is None else area_at(record, steps)
    return None if not total or seen is None else seen / total


def area_curve(records: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """Area seen every 50 steps, mean and 95 % half-width over the episodes (for the curves)."""
    from ex2_gym.metrics.stats import mean_ci95

    steps = sorted({AREA_EVERY * (k + 1) for r in records for k in range(r["steps"] // AREA_EVERY)})
    cells = [mean_ci95(area_at(r, s) for r in records) for s in steps]
    return {"steps": steps, "mean": [c.mean for c in cells], "ci95": [c.ci95 for c in cells]}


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
    budgets = {f"area_{n}": area_at(record, n) for n in BUDGETS[:-1]}  # the last is the episode's end
    ratios = {f"coverage_{n}": coverage_ratio(record, n) for n in BUDGETS[:-1]}
    return {"episode": record["episode"], "surprisal": surprisal_score(record),
            "novel_surprisal": novel_view_surprisal(record), "explore_surprisal": exploration_surprisal(record),
            "area": area_seen(record), "objects": objects_seen(record), "coverage": coverage_ratio(record),
            **budgets, **ratios}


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


__all__ = ["AREA_EVERY", "BUDGETS", "area_at", "area_curve", "area_seen", "coverage_ratio", "episode_scores",
           "exploration_surprisal", "motion", "novel_view_surprisal", "objects_seen", "reachable_area",
           "surprisal_score"]
