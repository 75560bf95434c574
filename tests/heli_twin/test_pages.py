"""The pages of `all` and of a campaign, opened from the file system in Debian's headless Chromium:
videos load with their run's length and play, images have a size, the tables hold the numbers of
metrics.json and results.csv, the campaign table filters and sorts, a screenshot is saved."""

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import BrowserError
from heli_twin import browser, claims, page
from heli_twin.campaigns import engine, make

ROOT = Path(__file__).resolve().parents[2]
FPS = 10
DURATION_S = 3.0
SCENARIOS = ("regulation", "tracking")


@pytest.fixture(scope="module")
def chrome():
    try:
        with browser.chromium() as drv:
            yield drv
    except BrowserError as exc:  # never a skip: CI installs the browser (make setup)
        pytest.fail(str(exc))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("all")
    proc = subprocess.run(
        [sys.executable, "-m", "heli_twin.run", "all", "--scenarios", ",".join(SCENARIOS), "--duration",
         str(DURATION_S), "--size", "160x120", "--fps", str(FPS), "--out", str(out)],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    last = proc.stdout.strip().splitlines()[-1]
    assert last == f"page: {(out / 'index.html').resolve()}", last  # `all` ends with the page's path
    return out


def _open(drv, path: Path):
    drv.get(path.resolve().as_uri())
    drv.execute_async_script("""const done = arguments[arguments.length - 1];
        if (document.readyState === 'complete') done();
        else window.addEventListener('load', () => done());""")


def _wait(drv, script: str, timeout_s: float = 20.0):
    t0 = time.monotonic()
    while True:
        value = drv.execute_script(script)
        if value or time.monotonic() - t0 > timeout_s:
            return value
        time.sleep(0.05)


def test_every_video_loads_with_its_runs_length_and_plays(chrome, run_dir):
    _open(chrome, run_dir / "index.html")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    videos = chrome.execute_script(
        "return Array.from(document.querySelectorAll('video')).map(v => [v.dataset.scenario, "
        "v.dataset.controller, v.getAttribute('src'), v.getAttribute('poster')])")
    runs = sorted((m["scenario"], m["controller"]) for m in metrics)
    assert sorted((s, c) for s, c, _, _ in videos) == runs
    assert _wait(chrome, "return Array.from(document.querySelectorAll('video'))"
                         ".every(v => v.readyState >= 1)")
    for k, (scen, ctrl, src, poster) in enumerate(videos):
        assert (run_dir / src).is_file() and (run_dir / poster).is_file()
        run = next(m for m in metrics if (m["scenario"], m["controller"]) == (scen, ctrl))
        state = chrome.execute_script(f"const v = document.querySelectorAll('video')[{k}];"
                                      "return [v.duration, v.error ? v.error.code : null]")
        assert state[1] is None
        assert abs(state[0] - run["sim_time_s"]) <= 1.0 / FPS + 1e-6, (scen, ctrl, state[0])
        t = chrome.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            f"const v = document.querySelectorAll('video')[{k}];"
            "v.muted = true; v.currentTime = 0;"
            "v.play().then(() => setTimeout(() => { v.pause(); done(v.currentTime); }, 600))"
            ".catch(e => done('play failed: ' + e));")
        assert isinstance(t, (int, float)) and t > 0.1, (scen, ctrl, t)
    sizes = chrome.execute_script("return Array.from(document.images).map(i => "
                                  "[i.getAttribute('src'), i.complete, i.naturalWidth, i.naturalHeight])")
    # per scenario the plot and the EMPC law's partition slice
    assert len(sizes) == 2 * len(SCENARIOS)
    for src, complete, w, h in sizes:
        assert complete and w > 100 and h > 100, src


def test_the_metrics_and_claims_tables_hold_the_numbers_of_metrics_json(chrome, run_dir):
    _open(chrome, run_dir / "index.html")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    tables = chrome.execute_script(
        "return Array.from(document.querySelectorAll('table.metrics')).map(t => [t.dataset.scenario, "
        "Array.from(t.tBodies[0].rows).map(r => [r.dataset.controller, "
        "Array.from(r.cells).slice(1).map(c => [c.dataset.value, c.textContent])])])")
    assert [t[0] for t in tables] == list(SCENARIOS)
    checked = 0
    for scen, rows in tables:
        for ctrl, cells in rows:
            run = next(m for m in metrics if (m["scenario"], m["controller"]) == (scen, ctrl))
            assert len(cells) == len(page.METRIC_COLUMNS)
            for (value, text), (_, path) in zip(cells, page.METRIC_COLUMNS):
                want = page.metric(run, path)
                if want is None:
                    assert (value, text) == ("", "never")
                    continue
                assert float(value) == want, (scen, ctrl, path)  # the exact number, not a rounding
                assert text == (f"{want:d}" if isinstance(want, int) else f"{want:.2f}")
                checked += 1
    assert checked >= 40
    # the claims rows of every experiment, with their targets and the same pass/fail marks
    verdicts = sorted(claims.verdicts(metrics, "paper"), key=lambda v: SCENARIOS.index(v["scenario"]))
    rows = chrome.execute_script(
        "return Array.from(document.querySelectorAll('section table.claims tbody tr')).map(r => "
        "Array.from(r.cells).map(c => c.textContent))")
    assert len(rows) == len(verdicts) >= 3
    for row, v in zip(rows, verdicts):
        assert row[0] == v["measure"] and row[1] == f"≤ {v['target']:g}"
        for cell, c in zip(row[2:], ("empc", "pid")):
            value, ok = v["values"][c]
            assert cell.endswith("pass" if ok else "fail")
            assert value is None or cell.startswith(f"{value:.2f}")
    laws = json.loads((run_dir / "run.json").read_text())["laws"]
    shown = chrome.execute_script("return Array.from(document.querySelectorAll('b.regions'))"
                                  ".map(b => Number(b.dataset.value))")
    assert shown == [laws[s]["regions"] for s in SCENARIOS] and min(shown) > 10
    prov = chrome.execute_script("return document.getElementById('provenance').textContent")
    assert "mujoco" in prov and "paper" in prov and "UTC" in prov


def test_a_screenshot_of_the_page_at_1280x800(run_dir, tmp_path):
    import imageio.v2 as imageio

    png = browser.screenshot(run_dir / "index.html", tmp_path / "page.png")
    img = imageio.imread(png)
    assert img.shape[:2] == (800, 1280)
    assert float(np.std(img[..., :3])) > 20  # text, a table and video posters, not a blank page


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    camp = make("robustness", cases=2, duration_s=2.0, scenarios=["regulation", "interference"],
                controllers=["pid", "empc"])
    summary = engine.execute(camp, out, workers=1, progress=False)
    assert Path(summary["page"]) == out / "index.html"
    return out


def test_the_campaign_table_has_every_row_and_filters_by_controller(chrome, campaign_dir):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    with open(campaign_dir / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    _open(chrome, campaign_dir / "index.html")
    visible = ("return Array.from(document.querySelectorAll('#results tbody tr'))"
               ".filter(r => r.style.display !== 'none')")
    col = chrome.execute_script("return Array.from(document.querySelectorAll('#results thead th'))"
                                ".map(t => t.dataset.col)")
    assert col == list(rows[0])
    assert len(chrome.execute_script(visible)) == len(rows) == 8
    ci = col.index("controller")
    Select(chrome.find_element(By.CSS_SELECTOR, "select.filter[data-col=controller]")).select_by_value("pid")
    shown = chrome.execute_script(visible + f".map(r => r.cells[{ci}].textContent)")
    assert shown == ["pid"] * sum(r["controller"] == "pid" for r in rows) and shown
    assert chrome.find_element(By.ID, "shown").text == str(len(shown))
    scenario = Select(chrome.find_element(By.CSS_SELECTOR, "select.filter[data-col=scenario]"))
    scenario.select_by_value("interference")
    both = chrome.execute_script(visible + ".map(r => r.cells.length)")
    assert len(both) == sum(r["controller"] == "pid" and r["scenario"] == "interference" for r in rows)
    Select(chrome.find_element(By.CSS_SELECTOR, "select.filter[data-col=controller]")).select_by_value("")
    scenario.select_by_value("")
    assert len(chrome.execute_script(visible)) == len(rows)
    # a click on a header sorts by it (numbers as numbers), a second click reverses
    header = chrome.find_elements(By.CSS_SELECTOR, "#results thead th")[col.index("case")]
    header.click()
    header.click()
    cases = chrome.execute_script(visible + f".map(r => Number(r.cells[{col.index('case')}].textContent))")
    assert cases == sorted((int(r["case"]) for r in rows), reverse=True)
    figs = chrome.execute_script("return Array.from(document.images).map(i => [i.complete, i.naturalWidth])")
    assert figs and all(ok and w > 100 for ok, w in figs)
    assert "passed" in chrome.find_element(By.ID, "summary").text


def test_a_missing_browser_fails_with_the_line_that_installs_it(monkeypatch):
    monkeypatch.setattr(browser.shutil, "which", lambda name: None)
    with pytest.raises(BrowserError, match="apt-get install -y chromium chromium-driver"):
        browser.binaries()
    assert browser.main([str(ROOT / "no-such-page.html"), "x.png"]) == 2
