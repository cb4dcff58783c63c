"""The result tables of the README and the docs are generated from ``benchmark/results/``
(``benchmark/docs_tables.py``, issue 43): a hand-edited figure in any of them fails here."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "benchmark" / "docs_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _checkout(tmp_path: Path) -> Path:
    """A copy of the README, the docs and the results, to edit."""
    copy = tmp_path / "checkout"
    shutil.copytree(ROOT / "benchmark" / "results", copy / "benchmark" / "results")
    (copy / "docs").mkdir()
    for doc in _tool().documents(ROOT):
        shutil.copy(doc, copy / doc.relative_to(ROOT))
    return copy


def test_every_result_table_in_the_readme_and_docs_is_what_the_results_give(capsys):
    tool = _tool()
    assert tool.main(["--check"]) == 0, capsys.readouterr().out
    marked = {doc.name: doc.read_text().count("<!-- results-table ") for doc in tool.documents(ROOT)}
    assert marked["README.md"] >= 2 and marked["results.md"] >= 2 and marked["house.md"] >= 1
    assert marked["speech.md"] >= 1 and marked["captioners.md"] >= 2


def test_a_hand_edited_figure_or_a_changed_result_fails_the_check(tmp_path, capsys):
    import json

    tool = _tool()
    copy = _checkout(tmp_path)
    readme = copy / "README.md"
    text = readme.read_text()
    assert "| frontier planner | 125.3 ± 5.3 |" in text
    readme.write_text(text.replace("| frontier planner | 125.3 ± 5.3 |", "| frontier planner | 125.4 ± 5.3 |"))
    assert tool.main(["--check", "--checkout", str(copy)]) == 1
    assert "differs from benchmark/results/: README.md" in capsys.readouterr().out
    assert tool.main(["--checkout", str(copy)]) == 0 and readme.read_text() == text  # regenerated as it was
    row = copy / "benchmark" / "results" / "ex2+oracle-test-216.json"
    results = json.loads(row.read_text())
    results["speech"]["columns"]["object>1"]["cov>3%"]["mean"] += 0.01  # a Table II cell: +1 point
    row.write_text(json.dumps(results))
    assert tool.main(["--check", "--checkout", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "README.md" in out and "speech.md" not in out  # speech.md shows Cov>1% and Cov>5% only


def test_a_marker_that_names_no_row_or_column_is_an_error_naming_the_file(tmp_path, capsys):
    tool = _tool()
    copy = _checkout(tmp_path)
    doc = copy / "docs" / "results.md"
    for args, said in (('rows="nobody=x" columns="area"', "no board row 'nobody'"),
                       ('rows="random=x" columns="areas"', "no measure 'areas'"),
                       ('rows="random=x" columns="area" colour="red"', "'colour=red' is not rows="),
                       ('rows="random=x" columns="area objects"', "header has 2 columns, its rows 3"),
                       ('rows="ex2+oracle@object>1=x" columns="cov>2%"', "no speech measure 'cov>2%' under 'object>1'"),
                       ("rows=\"random=eX²'s\" columns='area", "cannot read the marker's options")):
        doc.write_text(f"<!-- results-table {args} -->\n| agent | area |\n|---|---|\n<!-- /results-table -->\n")
        assert tool.main(["--check", "--checkout", str(copy)]) == 2
        err = capsys.readouterr().err
        assert "docs/results.md" in err and said in err, err


def test_the_probe_figures_quoted_in_the_results_page_are_its_committed_file():
    """docs/results.md quotes ``python -m baselines.probe -o``'s file for what the reward pays for
    (issue 43: a stated figure has its file)."""
    import json
    import re

    text = (ROOT / "docs" / "results.md").read_text()
    found = re.search(r"`(benchmark/probe/[\w.-]+\.json)`\), a\s+step of the alternate control earns (\S+), spin "
                      r"(\S+), the bump control (\S+) and random\s+(\S+), and a forward step that collides earns "
                      r"less than one that moves \((\S+) against\s+(\S+) for random\)", text)
    assert found, "the probe sentence of docs/results.md changed: update this test with it"
    probe = json.loads((ROOT / found.group(1)).read_text())["probe"]
    quoted = [float(x.rstrip(",")) for x in found.groups()[1:]]
    assert quoted == [round(probe[a]["all"], 4) for a in ("baselines.controls:alternate", "baselines.controls:spin",
                                                           "baselines.controls:bump", "baselines.random")] + [
        round(probe["baselines.random"]["forward_collided"], 4), round(probe["baselines.random"]["forward_moved"], 4)]


def test_the_command_reference_is_each_commands_help():
    """``docs/commands.md`` is every console script's ``--help`` and each subcommand's, as the
    code prints them now (``benchmark/docs_commands.py``): a changed option, help text or usage
    fails here until the page is regenerated."""
    spec = importlib.util.spec_from_file_location("docs_commands", ROOT / "benchmark" / "docs_commands.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    page = tool.render()
    committed = (ROOT / "docs" / "commands.md").read_text()
    if f"as Python {tool.PYTHON}'s argparse" not in committed:
        pytest.skip(f"docs/commands.md was generated by another Python than {tool.PYTHON} (argparse's layout differs)")
    assert page == (ROOT / "docs" / "commands.md").read_text(), "regenerate: python benchmark/docs_commands.py"
    for name in tool.scripts():
        assert f"\n## {name}\n" in page
    for sub in ("submit", "score", "compare"):
        assert f"\n### ex2-bench {sub}\n\n```text\nusage: ex2-bench {sub} [-h]" in page
    assert "  --against RESULTS.json" in page and "--eval-every EVAL_EVERY" in page
