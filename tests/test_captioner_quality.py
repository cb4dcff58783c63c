"""The held-out captioner evaluation's committed outputs (``ex2-captions evaluate -o``, in
``benchmark/captioners/``) and the table of ``docs/captioners.md`` that quotes them (issue 43:
a stated figure has its file, and a test checks the figure against it).

Each file's CIDEr-D and BLEU-4 are recomputed here from its own captions and the committed
dataset's references, so a file whose scores do not follow from its captions fails; its
speech columns need the views rendered again (``ex2-captions evaluate``, minutes) and are
checked against the table only."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from baselines.captioners.dataset import load
from baselines.captioners.quality import normalise
from ex2_gym.metrics.ngrams import CiderD, bleu

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "benchmark" / "captioners").glob("quality-*.json"))
# the dataset the captioners were trained and evaluated on, carried with the captioners' runs
DATASET = ROOT / "baselines" / "checkpoints" / "in-training" / "captions" / "house-captions-v1.json.gz"
SPEECH = ("cov>1%", "p>1%", "f1>1%", "cov>5%", "p>5%", "f1>5%")  # the table's columns after BLEU-4


@pytest.fixture(scope="module")
def test_views() -> tuple[str, list[dict]]:
    doc = load(DATASET)
    return doc["checksum"], doc["splits"]["test"]


def test_the_evaluation_files_are_there():
    assert {f.name for f in FILES} >= {"quality-oracle-test.json", "quality-transformer-1-test.json",
                                       "quality-transformer-2-test.json"}


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_each_file_scores_what_its_captions_give_on_the_committed_dataset(path: Path, test_views) -> None:
    checksum, views = test_views
    result = json.loads(path.read_text())
    assert result["dataset"] == checksum and result["split"] == "test" and result["views"] == len(views)
    captions = result["captions"]
    assert [(c["house"], c["pose"]) for c in captions] == [(v["house"], v["pose"]) for v in views]
    refs = [v["references"] for v in views]
    candidates = [normalise(c["text"]) for c in captions]
    cider, _ = CiderD(refs).corpus(candidates, refs)
    assert cider == pytest.approx(result["cider_d"], abs=1e-9)
    assert bleu(candidates, refs)[3] == pytest.approx(result["bleu4"], abs=1e-9)


def _table_rows() -> list[list[str]]:
    text = (ROOT / "docs" / "captioners.md").read_text()
    start = text.index("| captioner | CIDEr-D | BLEU-4 |")
    lines = text[start:text.index("\n\n", start)].splitlines()
    return [[c.strip().strip("*") for c in line.strip("|").split("|")] for line in lines[2:]]


def _shown(value: float) -> str:
    return f"{100 * value:.1f}"


def test_every_row_of_the_docs_table_is_its_file_or_says_it_has_none():
    rows = _table_rows()
    assert len(rows) >= len(FILES)
    cited = set()
    for row in rows:
        name, cells, source = row[0], row[1:-2], row[-1]
        found = re.fullmatch(r"`benchmark/captioners/(quality-[\w.+-]+\.json)`", source)
        if not found:
            assert "not checkable from the committed files" in source, name
            continue
        cited.add(found.group(1))
        result = json.loads((ROOT / "benchmark" / "captioners" / found.group(1)).read_text())
        want = [_shown(result["cider_d"]), _shown(result["bleu4"])] + [
            f"{_shown(result['speech'][k]['mean'])} ± {_shown(result['speech'][k]['ci95'])}" for k in SPEECH]
        assert cells == want, name
        assert row[-2] == f"{result['views']} (test)", name
    assert cited == {f.name for f in FILES}  # every file is quoted
