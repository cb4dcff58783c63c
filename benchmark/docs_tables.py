"""The result tables of the README and the docs, generated from the board's results files
(``benchmark/results/*.json``), so that no figure in them is typed by hand (issue 43).

A table is marked in the Markdown; its header (two lines) is written by hand and kept, its rows
are generated::

    <!-- results-table rows="frontier=frontier planner; coverage=coverage-trained PPO"
         columns="area objects explore_surprisal surprisal" best="area" -->
    | agent | area seen (m²) ↑ | objects seen (%) ↑ | exploration surprisal ↑ | surprisal (paper's) |
    |---|---|---|---|---|
    | frontier planner | 125.3 ± 5.3 | 81.0 ± 2.4 | 6.39 ± 0.31 | 56.85 ± 1.34 |
    ...
    <!-- /results-table -->

- ``rows``: ``ROW=label`` pairs separated by ``;`` (a label may hold one too); ``ROW`` is a
  board row's name (its results file is ``benchmark/results/ROW-SET.json``). For a paired
  table (``paired="yes"``) ``ROW`` is ``A>B``: row A against row B, episode by episode
  (``ex2_gym.evaluation.compare``), and the label gives the first cells (``frontier | random``).
- ``columns``: navigation measures (the summary's keys: ``area``, ``coverage``, ``objects``,
  ``explore_surprisal``, ``novel_surprisal``, ``surprisal``, ``area_100`` ...), Table II and
  III cells as ``SPEAKER/MEASURE`` (``object>1/cov>1%``, ``object>1/house_f1``), ``scored``
  (the results version, ``v3``) and ``episodes``. A row ``ROW@SPEAKER`` reads its speech
  columns, given as bare measures (``cov>1%``), under that speaker, and ``paper_loq`` is the
  paper's loquacity for it (Table II, 6 layers).
- ``best``: columns whose highest mean is set in bold. ``set``: the episode set (test-216).

Areas have one decimal (m²), fractions are shown in % with one decimal, surprisals with two.

    python benchmark/docs_tables.py           # rewrite the marked tables in README.md and docs/*.md
    python benchmark/docs_tables.py --check   # exit 1, naming each table whose rows differ
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from pathlib import Path
from typing import Any

from ex2_gym.evaluation.report import cell

CHECKOUT = Path(__file__).resolve().parents[1]
MARK = re.compile(r"<!-- results-table (?P<args>.*?)-->\n(?P<head>\|[^\n]*\n\|[^\n]*\n)(?P<body>.*?)"
                  r"<!-- /results-table -->", re.S)
#: Columns that are never a speaker's measure, in a row that names its speaker (``ROW@SPEAKER``).
NOT_SPEECH = frozenset({"scored", "episodes", "paper_loq", "area", "coverage", "objects", "explore_surprisal",
                        "novel_surprisal", "surprisal", "area_100", "area_250", "area_500", "coverage_100",
                        "coverage_250", "coverage_500"})
#: Navigation measures shown as % (the rest: areas with one decimal, surprisals with two).
PERCENT = frozenset({"objects", "coverage", "coverage_100", "coverage_250", "coverage_500"})


class TableError(ValueError):
    """A marked table that names a row, column or option that does not exist."""


def documents(checkout: Path) -> list[Path]:
    """The Markdown files whose tables are generated: the README and the docs."""
    return [checkout / "README.md", *sorted((checkout / "docs").glob("*.md"))]


def _digits(measure: str) -> tuple[float, int]:
    """Scale and decimals of a column."""
    if "/" in measure:
        return (1.0, 1) if measure.endswith("/loquacity") else (100.0, 1)
    if measure in PERCENT:
        return 100.0, 1
    return (1.0, 2) if "surprisal" in measure else (1.0, 1)


def _cell(summary: dict[str, Any] | None, measure: str, signed: bool = False) -> str:
    return cell(summary, *_digits(measure), signed=signed)


def _summary(results: dict[str, Any], measure: str, where: str) -> dict[str, Any] | None:
    if "/" in measure:
        speaker, key = measure.split("/", 1)
        columns = (results.get("speech") or {}).get("columns") or {}
        if speaker not in columns:
            raise TableError(f"{where}: row {results['name']!r} has no speech column {speaker!r}")
        if key not in columns[speaker]:
            raise TableError(f"{where}: row {results['name']!r} has no speech measure {key!r} under {speaker!r} "
                             f"(it has {', '.join(columns[speaker])})")
        return columns[speaker][key]
    if measure not in results["summary"]:
        raise TableError(f"{where}: row {results['name']!r} has no measure {measure!r} "
                         f"(it has {', '.join(results['summary'])})")
    return results["summary"][measure]


def _options(args: str, where: str) -> dict[str, str]:
    options = {}
    try:
        words = shlex.split(args)
    except ValueError as exc:  # an unclosed quote: a label's apostrophe outside its quotes
        raise TableError(f"{where}: cannot read the marker's options ({exc}); quote each value with \"...\"") from None
    for word in words:
        key, eq, value = word.partition("=")
        if not eq or key not in {"rows", "columns", "best", "set", "paired"}:
            raise TableError(f"{where}: {word!r} is not rows=, columns=, best=, set= or paired=")
        options[key] = value
    if "rows" not in options or "columns" not in options:
        raise TableError(f"{where}: a results table names its rows= and columns=")
    return options


Cell = dict[str, Any] | str | None


def _row_cells(row: str, columns: list[str], paired: bool, results_of: Any, where: str) -> tuple[str, list[Cell]]:
    """One row's speaker (``ROW@SPEAKER``, or "") and its cells: summaries, paired differences or texts."""
    from ex2_gym.evaluation.compare import paired_difference
    from ex2_gym.evaluation.report import PAPER_LOQUACITY

    row, _, speaker = row.partition("@")
    cells: list[Cell] = []
    for measure in columns:
        if speaker and measure not in NOT_SPEECH:
            measure = f"{speaker}/{measure}"
        if measure == "paper_loq":
            cells.append(str(PAPER_LOQUACITY.get(speaker, "–")))
        elif paired:
            run, _, base = row.partition(">")
            cells.append(paired_difference(results_of(run), results_of(base), measure))
        elif measure == "scored":
            cells.append(f"v{results_of(row)['version']}")
        elif measure == "episodes":
            cells.append(str(results_of(row)["episodes"]))
        else:
            cells.append(_summary(results_of(row), measure, where))
    return speaker, cells


def table_rows(args: str, results_dir: Path, where: str) -> str:
    """The rows of one marked table (module docstring), from the results in ``results_dir``."""
    options = _options(args, where)
    columns = options["columns"].split()
    paired = options.get("paired") == "yes"
    loaded: dict[str, dict[str, Any]] = {}

    def results_of(row: str) -> dict[str, Any]:
        if row not in loaded:
            path = results_dir / f"{row}-{options.get('set', 'test-216')}.json"
            if not path.is_file():
                raise TableError(f"{where}: no board row {row!r} ({path.name} is not in {results_dir})")
            loaded[row] = json.loads(path.read_text())
        return loaded[row]

    rows = []
    for item in re.split(r";\s*(?=[\w+.>@-]+=)", options["rows"]):  # a label may hold ";" itself
        row, eq, label = item.strip().partition("=")
        if not eq or not label.strip():
            raise TableError(f"{where}: rows item {item.strip()!r} is not ROW=label")
        rows.append((label.strip(), *_row_cells(row, columns, paired, results_of, where)))
    best = {k for k, m in enumerate(columns) if m in set(options.get("best", "").split())}
    top = {k: max((c["mean"] for _, _, cs in rows if isinstance(c := cs[k], dict) and c.get("mean") is not None),
                  default=None) for k in best}
    lines = []
    for label, speaker, cells in rows:
        texts = []
        for k, (measure, c) in enumerate(zip(columns, cells)):
            measure = f"{speaker}/{measure}" if speaker and measure not in NOT_SPEECH else measure
            if isinstance(c, str):
                texts.append(c)
            elif paired:
                texts.append("–" if c is None else f"{_cell(c, measure, signed=True)} ({c['wins']})")
            else:
                bold = k in top and c is not None and c.get("mean") == top[k]
                texts.append(f"**{_cell(c, measure)}**" if bold else _cell(c, measure))
        lines.append(f"| {label} | " + " | ".join(texts) + " |")
    return "\n".join(lines) + "\n"


def regenerate(text: str, results_dir: Path, where: str) -> str:
    """``text`` with every marked table's rows generated again."""
    def one(m: re.Match[str]) -> str:
        head = m["head"]
        body = table_rows(m["args"], results_dir, where)
        want, got = head.splitlines()[1].count("|"), body.splitlines()[0].count("|")
        if want != got:
            raise TableError(f"{where}: the table's header has {want - 1} columns, its rows {got - 1}")
        return f"<!-- results-table {m['args']}-->\n{head}{body}<!-- /results-table -->"

    return MARK.sub(one, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="benchmark/docs_tables.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a table differs")
    parser.add_argument("--checkout", type=Path, default=CHECKOUT, help="the ex2-gym checkout (default: this one)")
    args = parser.parse_args(argv)
    results_dir = args.checkout / "benchmark" / "results"
    stale = []
    try:
        for doc in documents(args.checkout):
            text = doc.read_text()
            new = regenerate(text, results_dir, str(doc.relative_to(args.checkout)))
            if new != text:
                stale.append(doc)
                if not args.check:
                    doc.write_text(new)
    except TableError as exc:
        print(f"benchmark/docs_tables.py: error: {exc}", file=sys.stderr)
        return 2
    for doc in stale:
        print(f"{'differs from' if args.check else 'regenerated from'} benchmark/results/: "
              f"{doc.relative_to(args.checkout)}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
