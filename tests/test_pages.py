"""The browsable pages: a run's ``report.html`` and the leaderboard page, opened in headless
Chromium from ``file://`` (Debian's ``chromium`` and ``chromium-driver``, driven by Selenium;
nothing is downloaded). Without a browser these tests skip, unless ``EX2_GYM_BROWSER_TESTS=1``
(set by ``.ci/run``), which makes a missing browser a failure."""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
REQUIRED = os.environ.get("EX2_GYM_BROWSER_TESTS") == "1"


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium that keeps its console and network logs."""
    if not (CHROMIUM and DRIVER):
        if REQUIRED:
            pytest.fail("EX2_GYM_BROWSER_TESTS=1 but Debian's chromium and chromium-driver are not installed "
                        "(apt-get install chromium chromium-driver)")
        pytest.skip("no chromium/chromedriver (apt-get install chromium chromium-driver)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        if REQUIRED:
            pytest.fail("EX2_GYM_BROWSER_TESTS=1 but selenium is not installed (pip install -e '.[dev]')")
        pytest.skip("selenium is not installed")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", "--window-size=1300,1500"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()


def _open(driver, path: Path) -> None:
    driver.get_log("browser")
    driver.get_log("performance")  # forget what earlier pages logged
    driver.get(path.resolve().as_uri())


def _check_offline_and_quiet(driver) -> None:
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg["method"] == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    assert urls and all(u.startswith(("file://", "data:")) for u in urls), urls


def _not_blank(driver) -> None:
    from PIL import Image

    img = Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")
    assert len(img.getcolors(maxcolors=1 << 20) or range(1 << 20)) > 50


def _column(driver, table: str, key: str) -> list[float | None]:
    cells = driver.find_elements("css selector", f"#{table} tbody tr td[data-key='{key}']")
    return [float(c.get_attribute("data-v")) if c.get_attribute("data-v") else None for c in cells]


@pytest.fixture(scope="module")
def mini_run(oracle_mini_run):
    """The shipped mini set (4 episodes) with the oracle captioner (``conftest.oracle_mini_run``)."""
    return oracle_mini_run[0]


def test_a_run_report_shows_results_json_sorts_and_draws(browser, mini_run):
    from ex2_gym.evaluation.html import BUDGET_KEYS, PERCENT

    results = json.loads((mini_run / "results.json").read_text())
    _open(browser, mini_run / "report.html")
    _check_offline_and_quiet(browser)
    _not_blank(browser)
    for key, s in results["summary"].items():  # Table I: every cell is the results file's mean
        shown = _column(browser, "table-one", key)
        if key in BUDGET_KEYS:
            shown = _column(browser, "budgets", key)
        assert shown == [pytest.approx(s["mean"] * (100 if key in PERCENT else 1), abs=1e-9)], key
    curve = browser.find_elements("css selector", "#curve polyline.curve")  # the area curve, every 50 steps
    assert len(curve) == 1 and len(curve[0].get_attribute("points").split()) == len(results["area_curve"]["steps"])
    per = results["per_episode"]
    assert _column(browser, "episodes", "area") == pytest.approx([p["area"] for p in per])
    assert _column(browser, "episodes", "explore_surprisal") == pytest.approx([p["explore_surprisal"] for p in per])
    head = browser.find_elements("css selector", "#episodes thead th")
    area = next(h for h in head if h.text.startswith("area"))
    area.click()
    assert _column(browser, "episodes", "area") == sorted((p["area"] for p in per), reverse=True)
    area.click()
    assert _column(browser, "episodes", "area") == sorted(p["area"] for p in per)
    rows = browser.find_elements("css selector", "#episodes tbody tr")
    rows[-1].click()  # its trajectory is drawn on its house's map
    picked = browser.find_element("css selector", "#episodes tr.picked").get_attribute("data-episode")
    assert picked == rows[-1].get_attribute("data-episode")
    assert picked in browser.find_element("id", "map-title").text
    assert len(browser.find_elements("css selector", "#map polyline")) == 1
    assert len(browser.find_elements("css selector", "#map image")) == 1
    # Table II and the speaker's decisions of a captioned run
    assert len(browser.find_elements("css selector", "#table-two tbody tr")) == len(results["speech"]["columns"])
    figures = browser.find_elements("css selector", ".thumbs figure")
    assert figures and all(f.find_element("css selector", "img").get_attribute("naturalWidth") != "0"
                           for f in figures)
    assert browser.find_elements("css selector", ".thumbs .hit"), "the oracle names what is in view"
    # Table III, and the house's objects on the map: told about, seen only, never seen
    columns = results["speech"]["columns"]
    assert len(browser.find_elements("css selector", "#table-three tbody tr")) == len(columns)
    assert _column(browser, "table-three", "house_f1") == pytest.approx(
        [None if m["house_f1"]["mean"] is None else 100 * m["house_f1"]["mean"] for m in columns.values()])
    records = {json.loads(p.read_text())["episode"]: json.loads(p.read_text())
               for p in (mini_run / "records").rglob("*.json")}
    dots = browser.find_elements("css selector", "#map circle.instance")
    assert len(dots) == len(records[picked]["house"]["instances"])
    kinds = {d.get_attribute("class").split()[1] for d in dots}
    assert kinds <= {"told", "seen", "unseen"} and "told" in kinds
    assert len([d for d in dots if "unseen" not in d.get_attribute("class")]) == records[picked]["objects_seen"]
    assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]  # nor after the clicks


def test_the_board_page_shows_the_explore_and_explain_track_with_its_filter(browser, tmp_path, mini_run):
    """A captioned run scored from version-4 records is a row of the explain track, with its
    Table III cells under the object speaker; the track filter shows it alone."""
    from selenium.webdriver.support.ui import Select

    from ex2_gym.evaluation.board import write_board_page

    results_dir = tmp_path / "results"
    results_dir.mkdir()
    older = json.loads((Path(__file__).resolve().parents[1] / "benchmark" / "results" / "random-test-216.json")
                       .read_text())
    del older["area_curve"]  # a row scored before results version 4
    (results_dir / "random-test-216.json").write_text(json.dumps(older | {"version": 3}))
    run = json.loads((mini_run / "results.json").read_text())
    (results_dir / "bump+oracle-mini.json").write_text(json.dumps(run))
    page = write_board_page(results_dir, tmp_path / "board" / "index.html", tmp_path / "submissions")
    _open(browser, page)
    _check_offline_and_quiet(browser)
    rows = browser.find_elements("css selector", "#explain tbody tr")
    assert [r.get_attribute("data-name") for r in rows] == ["bump+oracle"]
    m = run["speech"]["columns"]["object>1"]
    for key in ("told_recall", "house_f1", "repetition"):
        assert _column(browser, "explain", key) == [pytest.approx(100 * m[key]["mean"])]
    curves = browser.find_elements("css selector", "#curves polyline.curve")  # only the version-4 row has one
    assert [c.get_attribute("data-name") for c in curves] == ["bump+oracle"]
    Select(browser.find_element("id", "filter-track")).select_by_visible_text("explain")
    assert [r.is_displayed() for r in rows] == [True]
    assert not [r for r in browser.find_elements("css selector", "#board tbody tr") if r.is_displayed()]


def test_the_leaderboard_page_lists_every_row_filters_and_sorts(browser, tmp_path):
    from selenium.webdriver.support.ui import Select

    from ex2_gym.evaluation.board import write_board_page

    results_dir = tmp_path / "results"  # the board's rows and one privileged row on another set
    shutil.copytree(Path(__file__).resolve().parents[1] / "benchmark" / "results", results_dir)
    extra = json.loads((results_dir / "random-test-216.json").read_text())
    extra.update(name="peeker", track="privileged", episode_set={**extra["episode_set"], "name": "val"})
    (results_dir / "peeker-val.json").write_text(json.dumps(extra))
    files = sorted(results_dir.glob("*.json"))
    page = write_board_page(results_dir, tmp_path / "board" / "index.html", tmp_path / "submissions")
    _open(browser, page)
    _check_offline_and_quiet(browser)
    _not_blank(browser)
    rows = browser.find_elements("css selector", "#board tbody tr")
    assert {r.get_attribute("data-name") + "-" + r.get_attribute("data-set") for r in rows} == {f.stem for f in files}
    for f in files:  # each row shows its results file's area
        r = json.loads(f.read_text())
        row = browser.find_element("css selector", f"#board tbody tr[data-name='{r['name']}']"
                                                   f"[data-set='{r['episode_set']['name']}']")
        cell = row.find_element("css selector", "td[data-key='area']")
        assert float(cell.get_attribute("data-v")) == pytest.approx(r["summary"]["area"]["mean"])
    Select(browser.find_element("id", "filter-track")).select_by_visible_text("privileged")
    assert [r.get_attribute("data-name") for r in rows if r.is_displayed()] == ["peeker"]
    Select(browser.find_element("id", "filter-track")).select_by_visible_text("all")
    Select(browser.find_element("id", "filter-set")).select_by_visible_text("test-216")
    assert len([r for r in rows if r.is_displayed()]) == len(files) - 1
    head = next(h for h in browser.find_elements("css selector", "#board thead th") if h.text.startswith("area"))
    head.click()
    areas = _column(browser, "board", "area")
    assert areas == sorted(areas, reverse=True)
    head.click()
    assert _column(browser, "board", "area") == sorted(areas)
    # the area curves of the rows shown, in one plot: rows scored before results version 4 have none
    with_curve = [f for f in files if "area_curve" in json.loads(f.read_text())]
    shown = [r.get_attribute("data-name") for r in rows if r.is_displayed()]
    drawn = browser.find_elements("css selector", "#curves polyline.curve")
    assert len(drawn) == len([f for f in with_curve if json.loads(f.read_text())["name"] in shown])


def test_the_committed_board_page_links_every_row_to_its_evidence():
    """``docs/board/index.html`` is the page of ``benchmark/results/`` as committed; every
    link on it resolves to a file of the checkout."""
    import re

    root = Path(__file__).resolve().parents[1]
    page = root / "docs" / "board" / "index.html"
    html = page.read_text()
    for f in sorted((root / "benchmark" / "results").glob("*.json")):
        assert f'data-name="{json.loads(f.read_text())["name"]}"' in html, f.name
    for href in re.findall(r'href="([^"#]+)"', html):
        assert (page.parent / href).resolve().is_file(), href


#: Submitted text that would run as script if a page took it as markup (issue 44).
HOSTILE = '"\'><img src=x onerror="window.__pwned=1"><script>window.__pwned=2</script><svg onload="window.__pwned=3">'


def _inert(driver) -> None:
    """No injected script ran, and the hostile text shows as text."""
    assert driver.execute_script("return window.__pwned === undefined")
    assert 'onerror="window.__pwned=1"' in driver.find_element("tag name", "body").text
    _check_offline_and_quiet(driver)  # nor did its <img src=x> load anything


def test_hostile_text_in_every_field_of_a_run_report_is_inert(browser, mini_run, tmp_path):
    """Every text of results.json and the records that reaches report.html (name, agent spec and
    options, track, reference, captioner spec, options and provenance, captions, house names)
    carries markup that would run script; the page shows it as text, and runs none of it."""
    from ex2_gym.evaluation.html import write_run_report
    from ex2_gym.evaluation.records import read_record
    from ex2_gym.scenes import load_scene

    results = json.loads((mini_run / "results.json").read_text())
    records = [read_record(p) for p in sorted((mini_run / "records").rglob("*.json"))]
    results.update(name="x" + HOSTILE, track="standard" + HOSTILE, reference="ref" + HOSTILE,
                   agent={"spec": "agents" + HOSTILE, "options": {"k" + HOSTILE: HOSTILE}})
    cap = results["speech"]["captioner"]
    cap.update(spec="cap" + HOSTILE, options={"o" + HOSTILE: HOSTILE}, provenance={"commands": [HOSTILE]})
    for r in records:
        r["scene"] += HOSTILE
        r["captioner"] = dict(cap)
        for d in r["decisions"]:
            if d.get("text"):
                d["text"] = "a chair " + HOSTILE
    for p in results["per_episode"]:
        p["episode"] += HOSTILE
    for r in records:
        r["episode"] += HOSTILE
    page = write_run_report(tmp_path, results, records, load=lambda s: load_scene(s.replace(HOSTILE, "")))
    _open(browser, page)
    _inert(browser)
    rows = browser.find_elements("css selector", "#episodes tbody tr")
    rows[-1].click()  # the map's title takes the hostile episode and house names as text
    assert HOSTILE.split(">")[0] in browser.find_element("id", "map-title").text
    assert browser.execute_script("return window.__pwned === undefined")


def test_hostile_text_on_the_board_page_is_inert(browser, tmp_path):
    """The board page's fields (name, agent spec and options, captioner, track, withdrawn rows)
    carry markup; it shows as text. And even markup that got past the escaping does not run:
    the page's Content-Security-Policy allows only its own scripts, by their hashes."""
    from ex2_gym.evaluation.board import write_board_page

    root = Path(__file__).resolve().parents[1]
    results_dir = tmp_path / "benchmark" / "results"
    results_dir.mkdir(parents=True)
    doc = json.loads((root / "benchmark" / "results" / "random-test-216.json").read_text())
    doc.update(name="x" + HOSTILE, track="t" + HOSTILE, agent={"spec": "a" + HOSTILE, "options": {"k": HOSTILE}},
               speech={"captioner": {"spec": "c" + HOSTILE}, "columns": {}})
    (results_dir / "hostile-test-216.json").write_text(json.dumps(doc))
    (results_dir.parent / "withdrawn.json").write_text(json.dumps([{"row": "r" + HOSTILE, "date": "d" + HOSTILE,
                                                                     "why": HOSTILE}]))
    page = write_board_page(results_dir, tmp_path / "board" / "index.html", tmp_path / "submissions")
    _open(browser, page)
    _inert(browser)
    html = page.read_text()
    head, body = html.split("</head>", 1)
    page.write_text(head + "</head>" + body.replace("<body>", "<body>" + HOSTILE, 1))  # as if escaping failed
    _open(browser, page)
    assert browser.execute_script("return window.__pwned === undefined")
    head = next(h for h in browser.find_elements("css selector", "#board thead th") if h.text.startswith("area"))
    head.click()  # the page's own script still runs: it sorts
    assert head.get_attribute("aria-sort") == "descending"
