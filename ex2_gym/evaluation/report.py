"""A run's results and its report in Markdown: the scores of a navigation run, the paper's
Table I layout, Tables II and III of a captioned run, and the trajectory and caption figures.
(The run's ``report.html`` is :mod:`ex2_gym.evaluation.html`; the board, which reads these
results, :mod:`ex2_gym.evaluation.board`.)

Per episode (from its record): the area seen after all steps (m², the ranking measure, as
Active Neural SLAM and exploring_exploration report exploration), the coverage ratio and the
area at 100, 250 and 500 steps, the fraction of the house's speaker-category objects seen at
≥ 1 % of the image at least once, exploration surprisal, novel-view surprisal and the paper's
reference surprisal score (``ex2_gym.metrics.surprisal``). Means with 95 % confidence
intervals over episodes, and the Spearman correlation of each surprisal column with area
seen over the run's episodes.

Results file ``results.json`` (``"format": "ex2-nav-results"``, ``"version": 4``): ``name``,
``agent``, ``track`` (``"standard"``, ``"privileged"`` for agents given the full info dict,
``"noisy"``), ``episode_set``, ``reference``, ``episodes`` (count), ``per_episode`` (episode,
surprisal, novel_surprisal, explore_surprisal, area, objects, coverage, area and coverage at
each budget), ``summary`` (mean, ci95, n for each measure), ``spearman`` (each surprisal column
against area), ``area_curve``, and for a captioned run ``speech`` (:func:`speech_summary`).
Older versions still read and are marked on the board (version 3: no coverage ratio, budgets or
Table III; version 2: novel-view surprisal, which circling in one spot games; version 1: no
track and neither column), their newer columns empty, so that they are never compared with
newer files on them.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

from ex2_gym.metrics.navigation import area_curve, episode_scores
from ex2_gym.metrics.stats import mean_ci95

RESULTS_FORMAT: Final[str] = "ex2-nav-results"
RESULTS_VERSION: Final[int] = 4
MEASURES: Final[tuple[str, ...]] = ("area", "coverage", "objects", "explore_surprisal", "novel_surprisal", "surprisal",
                                     "area_100", "area_250", "area_500", "coverage_100", "coverage_250", "coverage_500")
#: The surprisal columns each results file correlates with area seen.
SURPRISAL_COLUMNS: Final[tuple[str, ...]] = ("surprisal", "novel_surprisal", "explore_surprisal")
def spearman(xs: list[float | None], ys: list[float | None]) -> float | None:
    """Spearman's rank correlation of the pairs where both values are defined (None if < 3)."""
    pairs = [(x, y) for x, y in zip(xs, ys) if x is not None and y is not None and np.isfinite(x)]
    if len(pairs) < 3:
        return None
    from scipy.stats import spearmanr

    rho = spearmanr([p[0] for p in pairs], [p[1] for p in pairs]).statistic
    return None if not np.isfinite(rho) else float(rho)


def score_records(name: str, records: list[dict[str, Any]], track: str = "standard") -> dict[str, Any]:
    """The results of a run from its records. Exploration surprisal needs every record's
    per-step ``new_area`` (version 3): a run resumed over older records has none, rather than a
    mean over part of its episodes."""
    per = [episode_scores(r) for r in records]
    if any(p["explore_surprisal"] is None for p in per):
        for p in per:
            p["explore_surprisal"] = None
    for key in ("coverage", "coverage_100", "coverage_250", "coverage_500"):  # all episodes or none
        if any(p[key] is None for p in per):
            for p in per:
                p[key] = None
    summary = {k: mean_ci95(p[k] for p in per) for k in MEASURES}
    area = [p["area"] for p in per]
    first = records[0]
    return {"format": RESULTS_FORMAT, "version": RESULTS_VERSION, "name": name, "agent": first["agent"],
            "track": track, "episode_set": first["episode_set"], "reference": first["reference"],
            "steps": first["steps"], "episodes": len(records), "per_episode": per,
            "summary": {k: {"mean": v.mean, "ci95": v.ci95, "n": v.n} for k, v in summary.items()},
            "spearman": {k: spearman([p[k] for p in per], area) for k in SURPRISAL_COLUMNS},
            "area_curve": area_curve(records)} | ({"noise": first["noise"]} if first.get("noise") else {})


def cell(s: dict[str, Any] | None, scale: float = 1.0, digits: int = 2, signed: bool = False) -> str:
    """A summary ``{"mean", "ci95"}`` as ``mean ± ci95`` (times ``scale``, ``digits`` decimals;
    ``signed``: the mean with its sign, a minus as −); ``–`` without a mean."""
    if s is None or s.get("mean") is None:
        return "–"
    ci = f" ± {s['ci95'] * scale:.{digits}f}" if s.get("ci95") is not None else ""
    mean = f"{s['mean'] * scale:+.{digits}f}".replace("-", "−") if signed else f"{s['mean'] * scale:.{digits}f}"
    return f"{mean}{ci}"


TABLE_HEAD: Final[str] = ("| agent | area seen (m²) ↑ | coverage ratio (%) | area at 100 / 250 / 500 steps (m²) | "
                          "objects seen (%) ↑ | exploration surprisal ↑ | surprisal (paper's measure) | episodes | "
                          "verified |\n|---|---|---|---|---|---|---|---|---|")


def verification(results: dict[str, Any]) -> str:
    """How a result was obtained: ``replayed`` (``ex2-bench score``), ``replayed, re-scored``
    (its claims disagreed with the replay), either with ``, N episodes resumed`` (taken from
    records already in the replay folder, which nothing proves the replay wrote) or
    ``self-reported`` (the runner's own records)."""
    v = results.get("verification")
    if not v:
        return "self-reported"
    how = "replayed, re-scored" if v.get("rescored") else "replayed"
    return f"{how}, {v['resumed_episodes']} episodes resumed" if v.get("resumed_episodes") else how


def is_partial(results: dict[str, Any]) -> bool:
    """Whether a result covers only part of its episode set."""
    v = results.get("verification") or {}
    if "partial" in v:
        return bool(v["partial"])
    size = results.get("set_episodes")
    if size is None:  # results written before the field existed: the shipped set's size
        from ex2_gym.evaluation.episodes import shipped_set

        shipped = shipped_set(results["episode_set"]["name"])
        size = len(shipped["episodes"]) if shipped else results["episodes"]
    return size > results["episodes"]


def _older_set(results: dict[str, Any]) -> bool:
    """Whether a result names a shipped set by a checksum other than the shipped file's (a run
    recorded before the set file was re-checksummed, or on an edited copy)."""
    from ex2_gym.evaluation.episodes import shipped_set

    shipped = shipped_set(results["episode_set"]["name"])
    return shipped is not None and shipped["checksum"] != results["episode_set"].get("checksum")


def table_row(results: dict[str, Any]) -> str:
    s = results["summary"]
    partial = (", partial" if is_partial(results) else "") + (", older set file" if _older_set(results) else "")
    if results.get("version", 1) < RESULTS_VERSION:
        partial += f", scored v{results.get('version', 1)}"
    explore = s.get("explore_surprisal") if results.get("version", 1) >= 3 else None
    budgets = " / ".join(cell(s.get(f"area_{n}"), digits=1).split(" ± ")[0] for n in (100, 250, 500))
    return (f"| {results['name']} | {cell(s['area'], digits=1)} | {cell(s.get('coverage'), 100.0, 1)} | "
            f"{budgets} | {cell(s['objects'], 100.0, 1)} | {cell(explore)} | {cell(s['surprisal'])} | "
            f"{results['episodes']} ({results['episode_set']['name']}{partial}) | {verification(results)} |")


def table(results: list[dict[str, Any]]) -> str:
    """Table I: one row per run, ranked by area seen."""
    ranked = sorted(results, key=lambda r: -(r["summary"]["area"]["mean"] or 0.0))
    return "\n".join([TABLE_HEAD] + [table_row(r) for r in ranked])


def motion_line(records: list[dict[str, Any]]) -> str:
    """One line on how a run moved (:func:`ex2_gym.metrics.navigation.motion`), means over its
    episodes: what the area and surprisal columns do not show (an agent that dithers, or one
    that pushes into walls)."""
    from ex2_gym.metrics.navigation import motion

    per = [motion(r) for r in records]
    if not per:
        return "How it moved: no episodes."
    m = {k: float(np.mean([p[k] for p in per])) for k in ("forward", "reversals", "collisions")}
    forward = sum(r["actions"].count("0") for r in records)
    hit = f" ({100 * m['collisions'] * len(per) / forward:.0f} % of all its forward steps)" if forward else ""
    return (f"How it moved (means over {len(per)} episodes): {100 * m['forward']:.0f} % forward steps, "
            f"{100 * m['reversals']:.0f} % turns that undo the turn before, {m['collisions']:.0f} "
            f"collisions per episode{hit}.")


def run_markdown(results: dict[str, Any], records: list[dict[str, Any]]) -> str:
    """What ``ex2-bench`` and ``ex2-bench score`` print and write to ``table.md``: the run's
    Table I row, how it moved, and its Table II and Table III rows when it was captioned."""
    md = table([results]) + "\n\n" + motion_line(records)
    if results.get("speech"):
        md += "\n\n" + speech_table([results])
        if has_table_three(results):
            md += ("\n\nTable III, the house told about (%; over the episode, against the instances and rooms "
                   "reachable from the start):\n\n" + house_table([results]))
    return md


def speech_summary(records: list[dict[str, Any]], out: Path | None = None) -> dict[str, Any]:
    """Tables II and III of a captioned run: per speaker column, every caption and house measure
    (mean, ci95, n: ``columns``) and its value in each episode (``per_episode``: the episodes'
    ids, in the order of the results' ``per_episode``, and per column and measure the values to
    :data:`SPEECH_DIGITS` decimals, ``None`` where undefined), of which each cell is the
    summary; with ``out``, each column's speech records go to
    ``out/speech/<policy>-<threshold>.json`` (``ex2-score-captions`` reproduces each cell from them)."""
    from dataclasses import asdict

    from ex2_gym.metrics.speech import table_two
    from ex2_gym.metrics.speech_records import dump_speech_records, write_json
    from ex2_gym.speaker import SCALE_VERSION

    columns, values = {}, {}
    for key, column in table_two(records).items():
        columns[key] = {k: asdict(v) for k, v in column.summary.items()}
        values[key] = {k: [None if v is None else round(v, SPEECH_DIGITS) for v in vs]
                       for k, vs in column.values.items()}
        if out is not None:
            write_json(dump_speech_records(column.speech), out / "speech" / (key.replace(">", "-") + ".json"))
    cap = records[0]["captioner"]
    return {"captioner": cap, "oracle": bool(cap.get("privileged")), "speaker_period": records[0]["speaker_period"],
            "speaker_scale": SCALE_VERSION, "columns": columns,
            "per_episode": {"episodes": [r["episode"] for r in records], "columns": values}}


#: The decimals a results file keeps of each episode's speech scores (a fraction to 10⁻⁶: the
#: cells, means over episodes, agree with them to 10⁻⁶).
SPEECH_DIGITS: Final[int] = 6


#: The paper's loquacities (Table II, 6-layer captioner) per speaker column, for comparison.
PAPER_LOQUACITY: Final[dict[str, float]] = {
    "object>1": 43.3, "object>3": 27.4, "object>5": 15.8, "depth>0.25": 38.5, "depth>0.5": 31.1,
    "depth>0.75": 14.8, "curiosity>0.7": 27.2, "curiosity>0.85": 18.2, "curiosity>1": 6.4,
}
SPEECH_HEAD: Final[str] = ("| captioner | speaker | Cov>1% | Cov>3% | Cov>5% | Cov>10% | P>1% | F1>1% | Div | "
                           "Loq | paper's Loq | episodes |\n|---|---|---|---|---|---|---|---|---|---|---|---|")


def speech_rows(results: dict[str, Any]) -> list[str]:
    """Table II rows of one run (coverage, precision, F1 and diversity in %)."""
    speech = results["speech"]
    label = results["name"] + (" (oracle)" if speech["oracle"] and "oracle" not in results["name"] else "")
    label = label.replace("+", " + ")
    rows = []
    for key, m in speech["columns"].items():
        cells = [cell(m[k], 100.0, 1) for k in ("cov>1%", "cov>3%", "cov>5%", "cov>10%", "p>1%", "f1>1%", "div")]
        rows.append(f"| {label} | {key} | " + " | ".join(cells) + f" | {cell(m['loquacity'], digits=1)} | "
                    f"{PAPER_LOQUACITY.get(key, '–')} | {results['episodes']} ({results['episode_set']['name']}) |")
    return rows


def speech_table(results: list[dict[str, Any]]) -> str:
    """Table II: rows = captioner × speaker column."""
    return "\n".join([SPEECH_HEAD] + [row for r in results if r.get("speech") for row in speech_rows(r)])


HOUSE_HEAD: Final[str] = ("| agent + captioner | speaker | told recall | told precision | house F1 ↑ | rooms told | "
                          "consistency | repetition ↓ | episodes |\n|---|---|---|---|---|---|---|---|---|")


def has_table_three(results: dict[str, Any]) -> bool:
    """Whether a captioned run's results hold Table III (scored from version-4 records)."""
    columns = (results.get("speech") or {}).get("columns") or {}
    return bool(columns) and all("house_f1" in m for m in columns.values())


#: The speaker column the explore-and-explain track ranks by (Table III's house F1 under it).
EXPLAIN_SPEAKER: Final[str] = "object>1"


def house_table(results: list[dict[str, Any]]) -> str:
    """Table III: how much of the house each run's speech told about (:mod:`ex2_gym.metrics.house`),
    in %, one row per run × speaker column, ranked by house F1 within each speaker column."""
    from ex2_gym.metrics.house import TABLE_THREE

    rows = []
    for r in results:
        if not has_table_three(r):
            continue
        label = r["name"].replace("+", " + ")
        for key, m in r["speech"]["columns"].items():
            rows.append((key, -((m["house_f1"] or {}).get("mean") or 0.0),
                         f"| {label} | {key} | " + " | ".join(cell(m[k], 100.0, 1) for k in TABLE_THREE)
                         + f" | {r['episodes']} ({r['episode_set']['name']}) |"))
    rows.sort(key=lambda x: (x[0], x[1]))
    return "\n".join([HOUSE_HEAD] + [row for *_, row in rows])


def provenance_lines(results: list[dict[str, Any]]) -> list[str]:
    """A line per Table II run whose captioner declared its ``provenance`` (what trained it:
    steps, wall time, command, weights checksum), as the records carry it."""
    lines = []
    for r in results:
        p = (r.get("speech") or {}).get("captioner", {}).get("provenance")
        if not isinstance(p, dict):
            continue
        parts = []
        if p.get("layers") is not None:
            parts.append(f"{p['layers']} layer{'s' if p['layers'] != 1 else ''}")
        steps = [f"{p[k]:,} {what} steps" for k, what in (("xe_steps", "cross-entropy"), ("scst_steps", "SCST"))
                 if isinstance(p.get(k), int)]
        if steps:
            parts.append(" + ".join(steps) + (f" ({p['epochs']} epochs)" if p.get("epochs") else ""))
        if isinstance(p.get("wall_s"), (int, float)):
            wall = f"{p['wall_s'] / 60:.1f} min"
            if isinstance(p.get("backbone_wall_s"), (int, float)):
                wall += f" (+ its backbone {p['backbone_wall_s'] / 60:.1f} min)"
            parts.append(wall)
        if isinstance(p.get("val_cider_d"), (int, float)):
            parts.append(f"val CIDEr-D {p['val_cider_d'] * 100:.1f}")
        if p.get("weights_sha256"):
            parts.append(f"weights SHA-256 {str(p['weights_sha256'])[:12]}…")
        train = [c for c in p.get("commands", []) if isinstance(c, str) and " train " in f" {c} "]
        if train:
            parts.append(f"`{train[-1]}`")
        others = {k: v for k, v in p.items() if k not in _PROVENANCE_SHOWN}
        if others:
            parts.append(json.dumps(others, sort_keys=True)[:300])
        lines.append(f"- {r['name'].replace('+', ' + ')}: " + ", ".join(one_line(x) for x in parts))
    return lines


def one_line(text: str) -> str:
    """A declared text as it may appear inside one Markdown list item: no line breaks, no
    backticks but the ones that open and close it."""
    inner = text[1:-1] if len(text) > 1 and text[0] == text[-1] == "`" else None
    clean = " ".join((inner if inner is not None else text).replace("`", "'").split())
    return f"`{clean}`" if inner is not None else markdown_text(clean)


def markdown_text(text: str) -> str:
    """A declared text as plain Markdown text on one line: its HTML escaped (the docs site
    renders ``leaderboard.md``, where raw HTML would be markup), its table bars escaped."""
    import html

    return html.escape(" ".join(text.split()), quote=False).replace("|", "\\|")


_PROVENANCE_SHOWN: Final[frozenset[str]] = frozenset(
    {"layers", "xe_steps", "scst_steps", "epochs", "wall_s", "backbone_wall_s", "val_cider_d", "weights_sha256",
     "commands"})
def trajectory_figure(records: list[dict[str, Any]], out: Path, n: int = 4,
                      load: Callable[[str], Any] | None = None) -> Path:
    """Top-down maps of the first ``n`` episodes in distinct houses with their trajectories
    (the paper's Fig. 3); ``load`` loads a record's scene (default ``load_scene``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ex2_gym.preview import topdown_semantic
    from ex2_gym.scenes import load_scene

    load = load or load_scene
    chosen, houses = [], set()
    for r in records:
        if r["scene"] not in houses:
            chosen.append(r)
            houses.add(r["scene"])
        if len(chosen) == n:
            break
    fig, axes = plt.subplots(1, len(chosen), figsize=(5 * len(chosen), 5), squeeze=False)
    for ax, r in zip(axes[0], chosen):
        img, extent = topdown_semantic(load(r["scene"]))
        ax.imshow(img, extent=extent)
        p = np.asarray([r["start"][:2]] + [q[:2] for q in r["poses"]])
        ax.plot(p[:, 0], p[:, 1], "-", color="red", lw=1.3)
        ax.plot(p[0, 0], p[0, 1], "o", color="blue")
        ax.set_title(f"{r['episode']}: {r['area_seen'][-1]:.0f} m² seen")
        ax.axis("off")
    fig.suptitle(f"{chosen[0]['agent']['spec']}: trajectories of {r['steps']} steps (start in blue)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def captioned_views_figure(records: list[dict[str, Any]], out: Path, n: int = 6,
                           load: Callable[[str], Any] | None = None) -> Path | None:
    """The paper's Fig. 4: sample captioned views (one decision from each of ``n`` episodes, in
    distinct houses where possible), re-rendered at the captioner's resolution from the
    recorded pose, with boxes around the objects the caption mentions and those nouns
    underlined. A caption noun mentions a visible speaker-category object when their GloVe
    similarity is at least 0.7 (``ex2_gym.metrics.language``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from ex2_gym.metrics.language import WordVectors, extract_nouns
    from ex2_gym.scenes import load_scene
    from ex2_gym.sim import CameraConfig, Simulator
    from ex2_gym.sim.renderer import Renderer
    load = load or load_scene
    picks: list[tuple[dict[str, Any], dict[str, Any]]] = []
    by_house: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_house.setdefault(r["scene"], []).append(r)
    for k in range(max(len(v) for v in by_house.values()) if by_house else 0):
        for rs in by_house.values():
            if k < len(rs) and len(picks) < n:
                spoken = [d for d in rs[k].get("decisions", []) if d.get("text", "").strip()]
                if spoken:  # the decision with the most objects in view (the earliest of those)
                    picks.append((rs[k], max(spoken, key=lambda d: (d["objects"], -d["step"]))))
    if not picks:
        return None
    vectors = WordVectors.glove()
    nouns_of = extract_nouns([d["text"] for _, d in picks])
    panels = []  # per pick: the view, the boxes to draw, the caption's lines
    for (r, d), nouns in zip(picks, nouns_of):
        w, h = r["captioner"]["resolution"]
        sim = Simulator(load(r["scene"]))
        x, y, yaw = r["poses"][d["step"] - 1]
        frame = Renderer(sim.scene, CameraConfig(w, h, sim.camera.hfov)).render(
            x, y, sim.navmap.floor_z + sim.agent.camera_height, yaw)
        mentioned, boxes = mentioned_in_view(frame, sim.scene, set(nouns), vectors)
        panels.append((r, d, frame.rgb, boxes, _caption_lines(d["text"], mentioned)))
    cols = min(3, len(panels))
    rows_n = (len(panels) + cols - 1) // cols
    # each row of views gets a text row tall enough for its longest caption, so no caption
    # runs into the titles of the row below, whatever its length
    text_rows = [max(len(p[4]) for p in panels[i * cols:(i + 1) * cols]) for i in range(rows_n)]
    heights = [h for n in text_rows for h in (4.0, 0.3 + 0.2 * n)]
    fig = plt.figure(figsize=(4.2 * cols, sum(heights) + 0.6))
    grid = fig.add_gridspec(2 * rows_n, cols, height_ratios=heights)
    for k, (r, d, rgb, boxes, lines) in enumerate(panels):
        ax = fig.add_subplot(grid[2 * (k // cols), k % cols])
        ax.imshow(rgb)
        for c0, r0, c1, r1, cat in boxes:
            ax.add_patch(Rectangle((c0 - 0.5, r0 - 0.5), c1 - c0 + 1, r1 - r0 + 1, fill=False, lw=2, color="yellow"))
            ax.text(c0, r0 - 1, cat.replace("_", " "), color="yellow", fontsize=8, va="bottom")
        ax.set_title(f"{r['episode']} step {d['step']}", fontsize=9)
        ax.axis("off")
        text_ax = fig.add_subplot(grid[2 * (k // cols) + 1, k % cols])
        text_ax.axis("off")
        text_ax.text(0.0, 1.0, "\n".join(lines), transform=text_ax.transAxes, va="top", fontsize=10)
    fig.suptitle(f"{picks[0][0]['captioner']['spec']}: captions at the speaker's decisions "
                 "(boxes: objects the caption names)")
    fig.tight_layout()
    fig.savefig(out, dpi=150)  # at 100 dpi matplotlib can drop an underline thinner than a pixel
    plt.close(fig)
    return out


#: A box around an object in a view: first column, first row, last column, last row, category.
Box = tuple[int, int, int, int, str]


def mentioned_in_view(frame: Any, scene: Any, nouns: set[str], vectors: Any) -> tuple[set[str], list[Box]]:
    """The caption nouns that name a speaker-category object covering at least 1 % of ``frame``
    (GloVe similarity ≥ 0.7, as Table II matches nouns, ``ex2_gym.metrics.captions``), and a box
    ``(c0, r0, c1, r1, category)`` around each such object."""
    from ex2_gym.taxonomy import MPCAT40, SPEAKER_CATEGORIES

    mentioned: set[str] = set()
    boxes: list[Box] = []
    if not nouns:
        return mentioned, boxes
    ordered = sorted(nouns)
    ids, counts = np.unique(frame.instance, return_counts=True)
    for iid, count in zip(ids, counts):
        cat = MPCAT40[int(scene.instance_category[iid])] if iid else "void"
        if cat not in SPEAKER_CATEGORIES or count < 0.01 * frame.instance.size:
            continue
        sims = vectors.similarity(ordered, [cat])[:, 0]
        if sims.max() < 0.7:
            continue
        mentioned.update(n for n, s in zip(ordered, sims) if s >= 0.7)
        rr, cc = np.nonzero(frame.instance == iid)
        boxes.append((int(cc.min()), int(rr.min()), int(cc.max()), int(rr.max()), cat))
    return mentioned, boxes


def is_mentioned(word: str, mentioned: set[str]) -> bool:
    """Whether a caption's ``word`` (punctuation and a plural ``s`` aside) is one of the nouns
    :func:`mentioned_in_view` found naming an object in view."""
    core = word.strip(",.").lower()
    return core in mentioned or core.rstrip("s") in mentioned


#: Characters per line of a caption under its view in the captions figure.
CAPTION_LINE: Final[int] = 38


def _caption_lines(text: str, mentioned: set[str]) -> list[str]:
    """A caption wrapped to :data:`CAPTION_LINE` characters (a longer word is cut), its words that
    name an object in view underlined (matplotlib mathtext)."""
    words = []
    for word in text.split():
        chunks = [word[i:i + CAPTION_LINE] for i in range(0, len(word), CAPTION_LINE)]
        for chunk in chunks:
            hit = is_mentioned(chunk, mentioned)
            plain = chunk.replace("$", "")
            words.append((r"$\underline{\mathrm{" + plain + "}}$" if hit else plain, len(plain)))
    lines, line, width = [], "", 0
    for word, n in words:
        if line and width + 1 + n > CAPTION_LINE:
            lines.append(line)
            line, width = word, n
        else:
            line, width = (f"{line} {word}" if line else word), (width + 1 + n if line else n)
    lines.append(line)
    return lines


