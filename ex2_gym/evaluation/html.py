"""Browsable pages of the benchmark: ``report.html`` in every run folder, and what every page
is rendered with (the Jinja2 environment of ``ex2_gym/evaluation/templates/`` with
autoescaping, the Content-Security-Policy, the cells), which the leaderboard page
(:func:`ex2_gym.evaluation.board.write_board_page`) uses too.

Every page is a single file that works offline from ``file://``: no script, style sheet, font or
image is fetched from anywhere (images are inlined as ``data:`` URIs, the page's script is
inlined and allowed by its hash).

``report.html`` (:func:`write_run_report`, written by ``ex2-bench`` and ``ex2-bench score``)
holds the run's Table I row (``results.json``), how it moved
(:func:`ex2_gym.metrics.navigation.motion`), its Table II and III rows when it was captioned, a
sortable per-episode table, each episode's trajectory drawn on its house's top-down map, and,
for a captioned run, the speaker's decisions of a few episodes as thumbnails with each caption's
nouns that name an object in view highlighted, a map of the objects told about, and the
captioner's provenance.
"""

from __future__ import annotations

import base64
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

#: Episodes whose speaker decisions a captioned run's report shows as thumbnails.
THUMBNAIL_EPISODES: Final[int] = 3
#: Width of a decision's thumbnail in pixels (its height follows the captioner's aspect).
THUMBNAIL_WIDTH: Final[int] = 112
#: Most trajectory points kept per episode (every k-th pose, the last one always).
TRAJECTORY_POINTS: Final[int] = 250
#: Cell of the houses' top-down maps in the report, metres.
MAP_CELL: Final[float] = 0.08
#: Table I's columns: key in ``results["summary"]``, heading.
HEADINGS: Final[dict[str, str]] = {
    "area": "area seen (m²)", "coverage": "coverage ratio (%)", "objects": "objects seen (%)",
    "explore_surprisal": "exploration surprisal", "novel_surprisal": "novel-view surprisal",
    "surprisal": "paper's surprisal", "area_100": "area at 100 steps", "area_250": "area at 250 steps",
    "area_500": "area at 500 steps", "coverage_100": "coverage at 100 steps (%)",
    "coverage_250": "coverage at 250 steps (%)", "coverage_500": "coverage at 500 steps (%)"}
#: The measures given in % (shares of the house).
PERCENT: Final[frozenset[str]] = frozenset({"objects", "coverage", "coverage_100", "coverage_250", "coverage_500"})
#: Columns of the per-episode table: key in ``results["per_episode"]`` (or the motion), heading.
EPISODE_COLUMNS: Final[tuple[tuple[str, str], ...]] = (
    ("area", "area m²"), ("coverage", "coverage %"), ("objects", "objects %"), ("explore_surprisal", "exploration"),
    ("novel_surprisal", "novel-view"), ("surprisal", "paper's"), ("collisions", "collisions"),
    ("forward", "forward %"))


def environment():  # type: ignore[no-untyped-def]
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    # every template is HTML or is included into one (``*.html.j2``, ``_*.j2``): escape them all,
    # so that no submitted text (names, specs, options, captions) is markup on a page
    env = Environment(loader=PackageLoader("ex2_gym", "evaluation/templates"),
                      autoescape=select_autoescape(default=True, default_for_string=True),
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = _num
    return env


#: Where the pages' Content-Security-Policy goes (the first ``<meta>`` of each template's head).
CSP_PLACEHOLDER: Final[str] = "__EX2_GYM_CSP__"


def with_csp(html: str) -> str:
    """``html`` with its Content-Security-Policy filled in: nothing loads from anywhere
    (``default-src 'none'``), images only from the page's own ``data:`` URIs, and the only
    scripts that run are the page's own ``<script>`` elements, each allowed by its SHA-256, so
    an inline event handler (``onerror=…``) or a script that a text smuggled in never runs."""
    import hashlib
    import re

    hashes = sorted({"'sha256-" + base64.b64encode(hashlib.sha256(body.encode("utf-8")).digest()).decode("ascii") + "'"
                     for body in re.findall(r"<script>(.*?)</script>", html, flags=re.S)})
    policy = ("default-src 'none'; img-src data:; style-src 'unsafe-inline'; base-uri 'none'; form-action 'none'; "
              f"script-src {' '.join(hashes) or chr(39) + 'none' + chr(39)}")
    return html.replace(CSP_PLACEHOLDER, policy, 1)


def _num(v: float | None, digits: int = 2) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"


def _data_uri(img: np.ndarray, photo: bool = False) -> str:
    """A ``data:`` URI of an ``uint8 (H, W, 3)`` image: PNG for a map, JPEG for a rendered view."""
    from PIL import Image

    buf = io.BytesIO()
    if photo:
        Image.fromarray(img).save(buf, format="JPEG", quality=85)
    else:
        Image.fromarray(img).save(buf, format="PNG", optimize=True)
    kind = "jpeg" if photo else "png"
    return f"data:image/{kind};base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _house_maps(records: list[dict[str, Any]], load: Callable[[str], Any]) -> dict[str, dict[str, Any]]:
    """Each house's top-down map (``ex2_gym.preview.topdown_semantic``) as a data URI and its extent."""
    from ex2_gym.preview import topdown_semantic

    maps = {}
    for scene in dict.fromkeys(r["scene"] for r in records):
        img, (x0, x1, y0, y1) = topdown_semantic(load(scene), cell=MAP_CELL)
        maps[scene] = {"src": _data_uri(img), "extent": [round(float(v), 3) for v in (x0, x1, y0, y1)]}
    return maps


def _house_instances(records: list[dict[str, Any]], load: Callable[[str], Any]) -> dict[str, dict[str, Any]]:
    """Per house, where each reachable speaker-category instance of the version-4 records lies
    (``{id: [x cm, y cm, category]}``, the centre of its faces)."""
    out: dict[str, dict[str, Any]] = {}
    for scene in dict.fromkeys(r["scene"] for r in records if r.get("house")):
        wanted = {int(i): c for r in records if r["scene"] == scene for i, c in r["house"]["instances"]}
        sc = load(scene)
        for iid, cat in wanted.items():
            faces = sc.faces[sc.face_instance == iid]
            if len(faces):
                x, y = sc.vertices[faces.ravel(), :2].mean(axis=0)
                out.setdefault(scene, {})[str(iid)] = [round(100 * float(x)), round(100 * float(y)), cat]
    return out


def _told(records: list[dict[str, Any]]) -> dict[str, list[int]]:
    """Per captioned version-4 episode, the instances its speech told about under the
    explore-and-explain speaker (:mod:`ex2_gym.metrics.house`)."""
    from ex2_gym.evaluation.report import EXPLAIN_SPEAKER
    from ex2_gym.metrics.house import told_about
    from ex2_gym.metrics.speech import policy_key, speech_of
    from ex2_gym.speaker import paper_scale, table_policies

    spoken = [r for r in records if r.get("house") and r.get("captioner")]
    if not spoken:
        return {}
    policy = next(p for p in table_policies() if policy_key(p) == EXPLAIN_SPEAKER)
    scale = paper_scale()
    return {r["episode"]: sorted(told_about(speech_of(r, policy, scale))) for r in spoken}


def _trajectory(record: dict[str, Any]) -> list[list[float]]:
    """The start and the poses of an episode, thinned to at most :data:`TRAJECTORY_POINTS`, in cm."""
    pts = [record["start"][:2]] + [p[:2] for p in record["poses"]]
    k = max(1, -(-len(pts) // TRAJECTORY_POINTS))
    kept = pts[::k] + ([pts[-1]] if (len(pts) - 1) % k else [])
    return [[round(100 * x), round(100 * y)] for x, y in kept]


def _caption_words(text: str, mentioned: set[str]) -> list[dict[str, Any]]:
    from ex2_gym.evaluation.report import is_mentioned

    return [{"text": w, "hit": is_mentioned(w, mentioned)} for w in text.split()]


def _decisions(records: list[dict[str, Any]], load: Callable[[str], Any]) -> list[dict[str, Any]]:
    """The speaker's decisions of the first :data:`THUMBNAIL_EPISODES` captioned episodes (in
    distinct houses where possible): each view re-rendered from the recorded pose, its caption
    and the nouns that name something in it."""
    from PIL import Image

    from ex2_gym.evaluation.report import mentioned_in_view
    from ex2_gym.metrics.language import WordVectors, extract_nouns
    from ex2_gym.sim import CameraConfig, Simulator
    from ex2_gym.sim.renderer import Renderer

    captioned = [r for r in records if r.get("captioner") and any(d.get("text") for d in r.get("decisions", []))]
    chosen: list[dict[str, Any]] = []
    for r in captioned:  # distinct houses first
        if len(chosen) < THUMBNAIL_EPISODES and r["scene"] not in {c["scene"] for c in chosen}:
            chosen.append(r)
    chosen += [r for r in captioned if r not in chosen][:THUMBNAIL_EPISODES - len(chosen)]
    if not chosen:
        return []
    vectors = WordVectors.glove()
    out = []
    for r in chosen:
        w, h = r["captioner"]["resolution"]
        sim = Simulator(load(r["scene"]))
        renderer = Renderer(sim.scene, CameraConfig(w, h, sim.camera.hfov))
        spoken = [d for d in r["decisions"] if d.get("text", "").strip()]
        nouns_of = extract_nouns([d["text"] for d in spoken])
        items = []
        for d, nouns in zip(spoken, nouns_of):
            x, y, yaw = r["poses"][d["step"] - 1]
            frame = renderer.render(x, y, sim.navmap.floor_z + sim.agent.camera_height, yaw)
            mentioned, boxes = mentioned_in_view(frame, sim.scene, set(nouns), vectors)
            thumb = Image.fromarray(frame.rgb).resize((THUMBNAIL_WIDTH, max(1, round(THUMBNAIL_WIDTH * h / w))),
                                                      Image.Resampling.BILINEAR)
            items.append({"step": d["step"], "src": _data_uri(np.asarray(thumb), photo=True),
                          "words": _caption_words(d["text"], mentioned),
                          "named": sorted({b[4].replace("_", " ") for b in boxes}), "objects": d.get("objects"),
                          "depth": d.get("depth")})
        out.append({"episode": r["episode"], "decisions": items})
    return out


def script_json(data: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</script>`` can close it early)."""
    return json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")


def _episode_rows(results: dict[str, Any], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    from ex2_gym.metrics.navigation import motion

    by_id = {r["episode"]: r for r in records}
    rows = []
    for p in results["per_episode"]:
        r = by_id.get(p["episode"])
        m = motion(r) if r is not None else {"forward": None, "collisions": None}
        objects = p.get("objects")
        rows.append({"episode": p["episode"], "scene": r["scene"] if r else "",
                     "values": {"area": p.get("area"), "coverage": scaled(p.get("coverage")),
                                "objects": None if objects is None else 100 * objects,
                                "explore_surprisal": p.get("explore_surprisal"),
                                "novel_surprisal": p.get("novel_surprisal"), "surprisal": p.get("surprisal"),
                                "collisions": m["collisions"],
                                "forward": None if m["forward"] is None else 100 * m["forward"]}})
    return rows


#: Table I's columns in the report; the budgets go to a table of their own, beside the curve.
BUDGET_KEYS: Final[tuple[str, ...]] = ("area_100", "area_250", "area_500", "coverage_100", "coverage_250",
                                       "coverage_500")


def _summary_cells(results: dict[str, Any], keys: tuple[str, ...] | None = None) -> list[dict[str, Any]]:
    from ex2_gym.evaluation.report import MEASURES

    cells = []
    for key in keys or tuple(k for k in MEASURES if k not in BUDGET_KEYS):
        s = results["summary"].get(key)
        scale = 100.0 if key in PERCENT else 1.0
        s = s or {}
        cells.append({"key": key, "heading": HEADINGS[key], "mean": scaled(s.get("mean"), scale),
                      "ci95": scaled(s.get("ci95"), scale), "n": s.get("n")})
    return cells


def scaled(v: float | None, by: float = 100.0) -> float | None:
    return None if v is None else by * v


def _speech_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    from ex2_gym.evaluation.report import PAPER_LOQUACITY

    speech = results.get("speech")
    if not speech:
        return []
    rows = []
    for key, m in speech["columns"].items():
        cells = [{"mean": scaled((m.get(k) or {}).get("mean")), "ci95": scaled((m.get(k) or {}).get("ci95"))}
                 for k in ("cov>1%", "cov>3%", "cov>5%", "cov>10%", "p>1%", "f1>1%", "div")]
        rows.append({"speaker": key, "cells": cells, "loquacity": m["loquacity"],
                     "paper_loquacity": PAPER_LOQUACITY.get(key)})
    return rows


def _house_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Table III's rows of a captioned run scored from version-4 records (in %), or none."""
    from ex2_gym.evaluation.report import has_table_three
    from ex2_gym.metrics.house import TABLE_THREE

    if not has_table_three(results):
        return []
    return [{"speaker": key, "cells": [{"key": k, "mean": scaled(m[k]["mean"]), "ci95": scaled(m[k]["ci95"])}
                                       for k in TABLE_THREE]}
            for key, m in results["speech"]["columns"].items()]


def write_run_report(out: Path, results: dict[str, Any], records: list[dict[str, Any]],
                     load: Callable[[str], Any] | None = None) -> Path:
    """Write ``out/report.html``: the run of ``results.json`` and its ``records``, browsable
    offline (module docstring); ``load`` loads a record's scene (default ``load_scene``)."""
    from ex2_gym.evaluation.report import motion_line, provenance_lines, verification
    from ex2_gym.scenes import load_scene

    load = load or load_scene
    episodes = _episode_rows(results, records)
    told = _told(records)
    data = {"maps": _house_maps(records, load), "instances": _house_instances(records, load),
            "curve": results.get("area_curve"),
            "trajectories": {r["episode"]: {"scene": r["scene"], "points": _trajectory(r),
                                            "house": [int(i) for i, _ in (r.get("house") or {}).get("instances", [])],
                                            "seen": r.get("seen_instances"), "told": told.get(r["episode"])}
                             for r in records}}
    html = environment().get_template("report.html.j2").render(
        results=results, verified=verification(results),
        sha=(results.get("verification") or {}).get("submission_sha256"), summary=_summary_cells(results),
        budgets=_summary_cells(results, BUDGET_KEYS), curve=results.get("area_curve"),
        motion=motion_line(records), speech=_speech_rows(results), house=_house_rows(results),
        provenance=provenance_lines([results]),
        captioner=(results.get("speech") or {}).get("captioner"), columns=EPISODE_COLUMNS, episodes=episodes,
        decisions=_decisions(records, load), data=script_json(data), csp=CSP_PLACEHOLDER)
    html = with_csp(html)
    from ex2_gym.paths import write_atomic

    return write_atomic(out / "report.html", html)


__all__ = ["CSP_PLACEHOLDER", "environment", "scaled", "script_json", "with_csp", "write_run_report"]
