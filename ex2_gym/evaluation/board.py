"""The board: from the published results (``benchmark/results/*.json``) to ``leaderboard.md``
and the leaderboard page (``docs/board/index.html``), and the only ways a row gets there or
leaves (:func:`publish`, called by the checkout's ``benchmark/publish.py`` after it replayed the
submission itself, and :func:`withdraw`).

Per episode set and track, ``leaderboard.md`` ranks the navigation rows by area seen (Table I,
:func:`ex2_gym.evaluation.report.table`), with the Spearman correlation of each surprisal
column with area seen over all their episodes (:func:`pooled_spearman`) and each row against
random (:func:`against_random`); then Table II of the captioned rows, and the explore-and-explain
track ranked by Table III's house F1 (:func:`explain_ranked`). The page shows the same rows,
with a filter by track and episode set, each linking to the report of its replay
(``docs/board/reports/<row>.html``) and to its committed submission, which anyone replays with
one command. A run's own report (its ``table.md`` and ``report.html``) is
:mod:`ex2_gym.evaluation.report` and :mod:`ex2_gym.evaluation.html`; this module reads them one
way only.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final

from ex2_gym.evaluation.html import CSP_PLACEHOLDER, environment, scaled, script_json, with_csp
from ex2_gym.evaluation.report import (
    EXPLAIN_SPEAKER,
    SURPRISAL_COLUMNS,
    cell,
    has_table_three,
    markdown_text,
    one_line,
    provenance_lines,
    spearman,
    speech_table,
    table,
    verification,
)
from ex2_gym.schema import Document, NonEmptyStr, parse_json, validate

#: The file beside ``benchmark/results/`` that lists the withdrawn rows (:func:`withdraw`).
#: The board's record of its withdrawn rows, in ``benchmark/`` (:func:`withdraw`).
WITHDRAWN_FILE: Final[str] = "withdrawn.json"


def explain_ranked(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The explore-and-explain track: the captioned runs of the standard track (no privileged
    agent, no noise) whose results hold Table III under :data:`EXPLAIN_SPEAKER`, by episode set,
    then by house F1 (highest first)."""
    track = [r for r in results if has_table_three(r) and EXPLAIN_SPEAKER in r["speech"]["columns"]
             and r.get("track", "standard") == "standard"]
    return sorted(track, key=lambda r: (r["episode_set"]["name"],
                                        -(r["speech"]["columns"][EXPLAIN_SPEAKER]["house_f1"]["mean"] or 0.0)))


EXPLAIN_HEAD: Final[str] = ("| agent + captioner | told recall | told precision | house F1 ↑ | rooms told | "
                            "consistency | repetition ↓ | Cov>1% (Table II) | area seen (m²) | episodes | verified |\n"
                            "|---|---|---|---|---|---|---|---|---|---|---|")


def explain_table(results: list[dict[str, Any]]) -> str:
    """The explore-and-explain track of one episode set as Markdown (:func:`explain_ranked`):
    Table III under :data:`EXPLAIN_SPEAKER` in %, beside Table II's Cov>1 % and the area seen."""
    from ex2_gym.metrics.house import TABLE_THREE

    lines = [EXPLAIN_HEAD]
    for r in explain_ranked(results):
        m = r["speech"]["columns"][EXPLAIN_SPEAKER]
        lines.append(f"| {r['name'].replace('+', ' + ')} | " + " | ".join(cell(m[k], 100.0, 1) for k in TABLE_THREE)
                     + f" | {cell(m['cov>1%'], 100.0, 1)} | {cell(r['summary']['area'], digits=1)} | "
                     f"{r['episodes']} | {verification(r)} |")
    return "\n".join(lines)


RANDOM_SPEC: Final[str] = "baselines.random"


def against_random(results: list[dict[str, Any]]) -> str | None:
    """Where each run's area seen lies against the random agent's (``baselines.random``, no
    options) on the same episodes: above or below when the 95 % intervals do not overlap,
    overlapping otherwise; None when the group has no random row."""
    base = [r for r in results if r["agent"]["spec"] == RANDOM_SPEC and not r["agent"].get("options")
            and not r.get("speech")]
    if not base:
        return None
    ref = base[0]["summary"]["area"]
    lo, hi = ref["mean"] - (ref["ci95"] or 0.0), ref["mean"] + (ref["ci95"] or 0.0)
    sides: dict[str, list[str]] = {"above": [], "overlapping": [], "below": []}
    for r in sorted(results, key=lambda r: -(r["summary"]["area"]["mean"] or 0.0)):
        a = r["summary"]["area"]
        if r is base[0] or a["mean"] is None:
            continue
        ci = a["ci95"] or 0.0
        side = "above" if a["mean"] - ci > hi else "below" if a["mean"] + ci < lo else "overlapping"
        sides[side].append(r["name"])
    shown = "; ".join(f"{k}: {', '.join(v) if v else '–'}" for k, v in sides.items())
    return (f"Area seen against the random agent's ({cell(ref, digits=1)} m², 95 % intervals; above or "
            f"below only where the intervals do not overlap): {shown}.")


def pooled_spearman(results: list[dict[str, Any]]) -> dict[str, tuple[float | None, int]]:
    """Spearman correlation of each surprisal column with area seen over the episodes of all
    runs that have that column, and how many episodes that is."""
    per = [p for r in results for p in r["per_episode"]]
    area = [p["area"] for p in per]
    out = {}
    for k in SURPRISAL_COLUMNS:
        values = [p.get(k) for p in per]
        out[k] = (spearman(values, area), sum(v is not None for v in values))
    return out


def _rho(v: float | None) -> str:
    return "–" if v is None else f"{v:+.2f}"


def write_leaderboard(results_dir: Path, path: Path) -> Path:
    """Regenerate ``leaderboard.md`` from every results file in ``benchmark/results/``: per
    episode set and track, runs ranked by area seen, then the Spearman correlations; each row
    says whether it was replayed (:func:`verification`), and the rows whose submission is not in
    ``benchmark/submissions/`` beside it are listed at the end."""
    files = sorted(results_dir.glob("*.json"))
    results = [json.loads(f.read_text()) for f in files]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["episode_set"]["name"], r.get("track", "standard")), []).append(r)
    lines = ["# ex2-gym leaderboard", "",
             "Generated by `benchmark/publish.py` (from `ex2-bench score` replays) from "
             "`benchmark/results/*.json`; never edited by hand. *verified*: `replayed` rows were scored by "
             "replaying a submission's actions in the environment (`ex2-bench score`); `self-reported` rows "
             "come from the runner's own records. Each replayed row's submission is "
             "`benchmark/submissions/<row>.ex2sub`; anyone re-verifies a row with "
             "`ex2-bench score benchmark/submissions/<row>.ex2sub --against "
             "benchmark/results/<row>.json`. The browsable page, with each row's replay report: "
             "`docs/board/index.html`.",
             "Ranked by area seen (m² of floor seen in the episode). Exploration surprisal counts each step's "
             "reference surprisal in proportion to the floor it shows for the first time in the episode (the "
             "newly seen area over the 1.14 m² one 15° turn reveals in open floor, capped at 1), so a step "
             "that shows nothing new earns nothing however new its pose; the paper's measure counts every "
             "step and is kept for comparison with the paper, although an agent that never moves wins it "
             "(docs/benchmark.md, \"What each column rewards\")." + (
                 " Rows marked *scored v3* were scored before results version 4 (the coverage ratio, area at "
                 "100, 250 and 500 steps, the area curve and, for captioned rows, Table III) and show – there "
                 "until their submission is replayed again (`REPLAY=ROW benchmark/make_board.sh`)."
                 if any(r.get("version", 1) == 3 for r in results) else "") + (
                 " Rows marked *scored v2* were scored before the exploration surprisal existed (results "
                 "version 2, whose novel-view surprisal an agent circling in one spot games) and show – there: "
                 "rerun them to compare." if any(r.get("version", 1) < 3 for r in results) else "") + " Surprisal "
             "is the reference model's (`" + (results[0]["reference"] if results else "") +
             "`), summed over windows of 20 steps and averaged; means ± 95 % confidence intervals over "
             "episodes. Control agents (spin, alternate, edge_jitter, bump, circle) stay on the board to show what "
             "each column rewards.", ""]
    for (name, track), rs in sorted(groups.items(), key=lambda g: (g[0][0], g[0][1] != "standard", g[0][1])):
        title = f"## Navigation, episode set `{name}` ({rs[0]['steps']} steps per episode)"
        if track != "standard":
            what = {"privileged": "agents given the full info dict",
                    "noisy": "the LoCoBot actuation, depth and pose noise of ex2_gym.sim.noise, never ranked "
                             "against noise-free rows",
                    "privileged-noisy": "the full info dict, under the LoCoBot noise"}.get(track, track)
            title += f", {track} track ({what})"
        nav_only = {(r["agent"]["spec"], json.dumps(r["agent"]["options"], sort_keys=True))
                    for r in rs if not r.get("speech")}
        nav = [r for r in rs if not r.get("speech") or (r["agent"]["spec"], json.dumps(
            r["agent"]["options"], sort_keys=True)) not in nav_only]  # a captioned run repeats its navigation
        rho = pooled_spearman(nav)
        lines += [title, "", table(nav), "",
                  f"Spearman correlation with area seen over the episodes above: paper's surprisal "
                  f"{_rho(rho['surprisal'][0])} ({rho['surprisal'][1]} episodes), exploration surprisal "
                  f"{_rho(rho['explore_surprisal'][0])} ({rho['explore_surprisal'][1]} episodes), novel-view "
                  f"surprisal (results v2, not on the board) {_rho(rho['novel_surprisal'][0])} "
                  f"({rho['novel_surprisal'][1]} episodes).", ""]
        versus = against_random(nav)
        if versus:
            lines += [versus, ""]
        spoken = [r for r in rs if r.get("speech")]
        if spoken:
            lines += [f"### Speech (Table II), episode set `{name}`", "",
                      "Coverage (Cov), precision (P, this benchmark's addition: the share of a caption's nouns "
                      "that match something in view), F1 and diversity in %; loquacity = captions per episode, "
                      "beside the paper's. Rows marked oracle read the true semantic view.", "",
                      speech_table(spoken), ""]
            trained = provenance_lines(spoken)
            if trained:
                lines += ["How each learned captioner was trained, as its run declares it (the records' "
                          "`captioner.provenance`, not checked by the replay):", "",
                          *trained, ""]
    for name in sorted({r["episode_set"]["name"] for r in explain_ranked(results)}):
        lines += [f"## Explore and explain (Table III), episode set `{name}`", "",
                  f"Agent + captioner pairs ranked by house F1 under the {EXPLAIN_SPEAKER} speaker: how much of the "
                  "house reachable from the start the speech told about (told recall: the speaker-category "
                  "instances seen above 1 % of a view whose caption named their category) and how much of what it "
                  "named was in view (told precision), over the whole episode; rooms told, consistency of names and "
                  "repetition beside them (`docs/house.md`). Table II's Cov>1% scores each caption alone, which an "
                  "agent that never moves can win. In %, means ± 95 % confidence intervals over episodes.", "",
                  explain_table([r for r in results if r["episode_set"]["name"] == name]), ""]
    submissions, _ = board_paths(path)
    unkept = [f.stem for f in files if not (submissions / f"{f.stem}.ex2sub").is_file()]
    if unkept:
        lines += ["Rows without their submission in `benchmark/submissions/` (published before the board kept "
                  "them, and their runs are gone), which no one can re-verify until they are run again: "
                  + ", ".join(f"`{stem}`" for stem in unkept) + ".", ""]
    gone = withdrawn(results_dir)
    if gone:
        lines += ["## Withdrawn rows", "",
                  "Taken off the board by `benchmark/publish.py --withdraw`, with the reason; each one's last results "
                  "file is in the repository's history (`git log -- benchmark/results/<row>.json`).", ""]
        lines += [f"- {one_line('`' + w['row'] + '`')} ({markdown_text(w['date'])}): {markdown_text(w['why'])}"
                  for w in gone]
        lines.append("")
    path.write_text("\n".join(lines))
    return path


class WithdrawnRow(Document):
    """One entry of ``benchmark/withdrawn.json`` (:func:`withdraw`)."""

    row: NonEmptyStr
    date: NonEmptyStr
    why: NonEmptyStr


def withdrawn(results_dir: Path) -> list[dict[str, str]]:
    """The board's withdrawn rows (``benchmark/withdrawn.json`` beside ``results_dir``): each
    ``row`` (``<name>-<set>``), ``date`` and ``why``, oldest first; a bad file raises
    :class:`PublishRefusedError` naming it."""
    path = results_dir.parent / WITHDRAWN_FILE
    if not path.is_file():
        return []
    fix = "; restore it from the repository (git checkout -- benchmark/withdrawn.json)"
    doc = parse_json(path.read_bytes(), str(path), PublishRefusedError, fix)
    if not isinstance(doc, list):
        raise PublishRefusedError(f"{path}: expected a list of withdrawn rows, got {type(doc).__name__}{fix}")
    return [validate(WithdrawnRow, w, f"{path}[{i}]", PublishRefusedError, fix, "a withdrawn row").model_dump()
            for i, w in enumerate(doc)]


def _write_withdrawn(results_dir: Path, rows: list[dict[str, str]]) -> None:
    from ex2_gym.paths import write_atomic

    write_atomic(results_dir.parent / WITHDRAWN_FILE, json.dumps(rows, indent=1, ensure_ascii=False) + "\n")


def withdraw(checkout: Path, row: str, why: str, date: str) -> Path:
    """Take the row ``row`` (``<name>-<set>``, its results file's stem) off the board of the
    ex2-gym checkout ``checkout``: remove its results file, its submission and its replay's
    report, record ``row``, ``date`` and ``why`` in ``benchmark/withdrawn.json``, and regenerate
    ``leaderboard.md`` (which lists the withdrawn rows) and the leaderboard page. For a row that
    can no longer be verified, or that a maintainer withdraws; the history keeps its files.
    Raises :class:`PublishRefusedError` for an unknown row or an empty reason."""

    results_dir, board = checkout / "benchmark" / "results", checkout / "leaderboard.md"
    if not board.is_file() or not results_dir.is_dir():
        raise PublishRefusedError(f"{checkout} is not an ex2-gym checkout (no leaderboard.md and benchmark/results/)")
    rows = sorted(f.stem for f in results_dir.glob("*.json") if f.is_file() and not f.is_symlink())
    if row not in rows:  # a name, never a path: nothing outside the board's own files is touched
        raise PublishRefusedError(f"--withdraw {row!r}: no such row (a row is a results file's stem in "
                                  f"{results_dir}, never a path); the board's rows are {', '.join(rows)}")
    target = results_dir / f"{row}.json"
    if not why.strip():
        raise PublishRefusedError(f"--withdraw {row!r}: give the reason with --why \"...\" (it goes on the board)")
    submissions, page = board_paths(board)
    reason = " ".join(why.split())  # one line on the board
    gone = [w for w in withdrawn(results_dir) if w["row"] != row] + [{"row": row, "date": date, "why": reason}]
    _write_withdrawn(results_dir, gone)
    for f in (target, submissions / f"{row}.ex2sub", page.parent / "reports" / f"{row}.html"):
        f.unlink(missing_ok=True)
    write_board_page(results_dir, page, submissions)
    return write_leaderboard(results_dir, board)


class PublishRefusedError(ValueError):
    """A result that may not go on the leaderboard, and why."""


def publish(checkout: Path, results_path: Path, results: dict[str, Any], doc: dict[str, Any], set_size: int,
            submission: dict[str, Any] | None = None, report: Path | None = None) -> Path:
    """Copy a results file into ``<checkout>/benchmark/results/`` and regenerate
    ``leaderboard.md`` and the leaderboard page (``docs/board/index.html``) of the ex2-gym
    checkout ``checkout`` (the repository's ``benchmark/publish.py`` is the caller; the installed
    package never writes there by itself): only complete runs of a shipped set (all its episodes,
    its own steps and checksum), never over a published result with more episodes; raises
    :class:`PublishRefusedError` otherwise. With the replayed ``submission``, its actions and
    captions go to ``benchmark/submissions/<row>.ex2sub`` (the row's evidence, which anyone
    replays); the run's ``report`` (``report.html``) goes to ``docs/board/reports/<row>.html``. A
    withdrawn row (:func:`withdraw`) published again leaves ``benchmark/withdrawn.json``."""
    import shutil

    from ex2_gym.evaluation.episodes import SHIPPED_SETS, shipped_set
    from ex2_gym.evaluation.submission import without_claims, write_submission

    results_dir, board = check_board(checkout)
    shipped = shipped_set(doc["name"])
    if shipped is None or shipped["checksum"] != doc.get("checksum"):
        raise PublishRefusedError(f"only runs of the shipped sets ({', '.join(SHIPPED_SETS)}) are published, not set "
                             f"{doc['name']!r} with checksum {str(doc.get('checksum'))[:12]}")
    if results["steps"] != shipped["steps"]:
        raise PublishRefusedError(f"the run has {results['steps']} steps per episode, the shipped set "
                                  f"{shipped['steps']}")
    if results["episodes"] != set_size:
        raise PublishRefusedError(f"the run covers {results['episodes']} of the {set_size} episodes of "
                                  f"{doc['name']!r}; only complete runs are published (run the whole set, or the "
                                  "smaller shipped set test-216)")
    stem = f"{results['name']}-{doc['name']}"
    target = results_dir / f"{stem}.json"
    if target.exists():
        old = json.loads(target.read_text())
        if old.get("episodes", 0) > results["episodes"]:
            raise PublishRefusedError(f"{target} holds {old['episodes']} episodes and this run "
                                      f"{results['episodes']}; rerun with at least as many episodes to replace it")
    gone = withdrawn(results_dir)  # a bad record refuses before anything is written
    results_dir.mkdir(parents=True, exist_ok=True)
    shutil.copy(results_path, target)
    if any(w["row"] == stem for w in gone):  # published again: no longer withdrawn
        _write_withdrawn(results_dir, [w for w in gone if w["row"] != stem])
    submissions, page = board_paths(board)
    if submission is not None:
        submissions.mkdir(parents=True, exist_ok=True)
        write_submission(without_claims(submission), submissions / f"{stem}.ex2sub")
    if report is not None and report.is_file():
        (page.parent / "reports").mkdir(parents=True, exist_ok=True)
        shutil.copy(report, page.parent / "reports" / f"{stem}.html")
    write_board_page(results_dir, page, submissions)
    return write_leaderboard(results_dir, board)


def check_board(checkout: Path) -> tuple[Path, Path]:
    """The board of the ex2-gym checkout ``checkout`` (its ``benchmark/results/`` and
    ``leaderboard.md``), checked before anything is replayed or written: it is a checkout, and its
    withdrawn record reads (:class:`PublishRefusedError` otherwise)."""
    results_dir, board = checkout / "benchmark" / "results", checkout / "leaderboard.md"
    if not board.is_file() or not results_dir.is_dir():
        raise PublishRefusedError(f"{checkout} is not an ex2-gym checkout (no leaderboard.md and benchmark/results/)")
    withdrawn(results_dir)
    return results_dir, board


def board_paths(board: Path) -> tuple[Path, Path]:
    """Beside ``leaderboard.md`` (the checkout's top folder): the board's submissions
    (``benchmark/submissions/``) and its page (``docs/board/index.html``)."""
    return board.parent / "benchmark" / "submissions", board.parent / "docs" / "board" / "index.html"
def board_rows(results: list[dict[str, Any]], reports: Path, submissions: Path) -> list[dict[str, Any]]:
    """One row per results file, ranked by area seen within each set and track, with the
    relative links of its replay's report and its submission where those files exist."""

    rows = []
    for r in results:
        stem = f"{r['name']}-{r['episode_set']['name']}"
        s = r["summary"]
        explore = s.get("explore_surprisal")
        rows.append({
            "name": r["name"], "stem": stem, "set": r["episode_set"]["name"], "track": r.get("track", "standard"),
            "agent": r["agent"]["spec"], "options": json.dumps(r["agent"].get("options") or {}, sort_keys=True),
            "episodes": r["episodes"], "verified": verification(r), "version": r.get("version", 1),
            "area": s["area"], "coverage": {k: scaled((s.get("coverage") or {}).get(k)) for k in ("mean", "ci95")},
            "budgets": [(s.get(f"area_{n}") or {}).get("mean") for n in (100, 250, 500)],
            "curve": r.get("area_curve"),
            "objects": {"mean": scaled(s["objects"]["mean"]), "ci95": scaled(s["objects"]["ci95"])},
            "explore": explore, "surprisal": s["surprisal"],
            "captioner": ((r.get("speech") or {}).get("captioner") or {}).get("spec"),
            "sha": ((r.get("verification") or {}).get("submission_sha256") or "")[:12],
            "report": f"reports/{stem}.html" if (reports / f"{stem}.html").is_file() else None,
            "submission": f"{stem}.ex2sub" if (submissions / f"{stem}.ex2sub").is_file() else None})
    rows.sort(key=lambda x: (x["set"], x["track"] != "standard", x["track"], -x["area"]["mean"]))
    return rows


def explain_rows(rows: list[dict[str, Any]], results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The explore-and-explain track (:func:`explain_ranked`): each
    run's Table III cells under its speaker column (in %) and Table II's Cov>1 %, with the links
    of its board row (``rows``: :func:`board_rows` of ``results``)."""
    from ex2_gym.metrics.house import TABLE_THREE

    by_stem = {r["stem"]: r for r in rows}
    out = []
    for r in explain_ranked(results):
        m = r["speech"]["columns"][EXPLAIN_SPEAKER]
        row = dict(by_stem[f"{r['name']}-{r['episode_set']['name']}"])
        row["cells"] = [{"key": k, "mean": scaled(m[k]["mean"]), "ci95": scaled(m[k]["ci95"])}
                        for k in (*TABLE_THREE, "cov>1%")]
        out.append(row)
    return out


def write_board_page(results_dir: Path, page: Path, submissions: Path) -> Path:
    """Write the leaderboard page ``page`` (``docs/board/index.html``) from every results file
    in ``results_dir``; its rows link to ``reports/<name>-<set>.html`` beside the page and to
    the submissions in ``submissions`` (module docstring). The withdrawn rows
    (:func:`withdraw`) are listed below the table, with the reason."""
    import os


    results = [json.loads(f.read_text()) for f in sorted(results_dir.glob("*.json"))]
    page.parent.mkdir(parents=True, exist_ok=True)
    rows = board_rows(results, page.parent / "reports", submissions)
    to_subs = Path(os.path.relpath(submissions, page.parent)).as_posix()
    explain = explain_rows(rows, results)
    curves = {f"{r['name']}|{r['set']}|{r['track']}": r["curve"] for r in rows if r["curve"]}
    html = environment().get_template("board.html.j2").render(
        rows=rows, explain=explain, curves=script_json(curves), speaker=EXPLAIN_SPEAKER,
        sets=sorted({r["set"] for r in rows}),
        tracks=sorted({r["track"] for r in rows} | ({"explain"} if explain else set())),
        submissions=to_subs, withdrawn=withdrawn(results_dir), csp=CSP_PLACEHOLDER)
    html = with_csp(html)
    from ex2_gym.paths import write_atomic

    return write_atomic(page, html)




__all__ = ["PublishRefusedError", "against_random", "board_paths", "board_rows", "check_board", "explain_ranked",
           "explain_rows", "explain_table", "pooled_spearman", "publish", "withdraw", "withdrawn",
           "write_board_page", "write_leaderboard"]
