"""End to end in a real headless browser: Chromium (Debian package) driven by Playwright.

Starts ``streamlit run app.py`` as a subprocess on a copy of the bundled
hidden_heat_loss campaign (nothing is written into test_data/), opens the page,
checks the campaign is open, walks the loop (diagnosis, add the top effect,
calibrate), reads from the page that the error fell (the diagnosis's "current
error" of the recalibrated baseline against the Model page's after the
calibration), and saves screenshots to test_artifacts/.  Also opens the HTML report from disk
with every network request blocked and checks that its figures draw.

Skipped only when Chromium or Playwright is absent (CI installs both).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test_artifacts"
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

try:
    import playwright.sync_api  # noqa: F401

    HAVE_PLAYWRIGHT = True
except ImportError:
    HAVE_PLAYWRIGHT = False

pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)"),
    pytest.mark.skipif(not HAVE_PLAYWRIGHT, reason="playwright for Python is not installed (pip install playwright)"),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dashboard(env_extra):
    port = _free_port()
    env = {**os.environ, **env_extra, "PYTHONUNBUFFERED": "1"}
    log = open(ARTIFACTS / "streamlit.log", "w")  # noqa: SIM115  held open for the server's lifetime
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "streamlit",
            "run",
            str(ROOT / "app.py"),
            "--server.headless",
            "true",
            "--server.port",
            str(port),
            "--server.address",
            "127.0.0.1",
            "--browser.gatherUsageStats",
            "false",
            "--server.fileWatcherType",
            "none",
        ],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise AssertionError("streamlit exited early: " + (ARTIFACTS / "streamlit.log").read_text())
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=0.5):
                break
            time.sleep(0.2)
        else:
            raise AssertionError("streamlit did not start listening within 60 s")
        yield f"http://127.0.0.1:{port}"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture
def browser():
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


def _bundled_env(tmp_path):
    """A copy of the bundled hidden_heat_loss campaign (nothing is written into test_data/)."""
    import shutil

    root = tmp_path / "test_data"
    shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", root / "hidden_heat_loss")
    return {
        "CORRELATE_TEST_DATA": str(root),
        "CORRELATE_CAMPAIGN": str(root / "hidden_heat_loss"),
        "CORRELATE_WORKSPACE": str(tmp_path / "ws"),
    }, "hidden_heat_loss"


def _wait_idle(page, timeout=60_000):
    """Wait until streamlit has finished running the script (no 'Running...' status widget)."""
    page.wait_for_function(
        "() => !document.querySelector('[data-testid=\"stStatusWidget\"]')"
        " || !document.querySelector('[data-testid=\"stStatusWidget\"]').innerText.includes('Running')",
        timeout=timeout,
    )


def test_dashboard_loop_in_browser(browser, tmp_path):
    env, campaign_title = _bundled_env(tmp_path)
    with dashboard(env) as url:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url, wait_until="domcontentloaded")
        page.get_by_role("heading", name="Campaign").first.wait_for(timeout=60_000)
        page.get_by_text(campaign_title, exact=False).first.wait_for(timeout=60_000)
        _wait_idle(page)
        # a plotly figure of the first channel is drawn, with its axis unit
        page.locator(".js-plotly-plot .main-svg").first.wait_for(timeout=60_000)
        assert page.get_by_text("time [ms]").count() >= 1
        assert page.locator("[data-testid='stException']").count() == 0
        page.screenshot(path=str(ARTIFACTS / "dashboard_campaign.png"), full_page=True)

        # Diagnose: the current (baseline) model, recalibrated, and its error
        page.get_by_role("link", name="Diagnose").click()
        page.get_by_role("button", name="Run the diagnosis").click()
        add = page.get_by_role("button", name=re.compile(r"Add the top effect \(heat_loss\)"))
        add.wait_for(timeout=90_000)
        _wait_idle(page, 90_000)
        before = _read_error(page)
        page.get_by_text("Verdict: missing effect: heat_loss").first.wait_for(timeout=30_000)
        page.screenshot(path=str(ARTIFACTS / "dashboard_diagnose.png"), full_page=True)
        add.click()
        page.get_by_text("calibrate it on the Model page").wait_for(timeout=90_000)
        _wait_idle(page, 90_000)
        page.get_by_role("link", name="Model").click()
        page.get_by_role("button", name="Calibrate").first.wait_for(timeout=60_000)
        _wait_idle(page, 60_000)
        page.get_by_role("button", name="Calibrate", exact=True).click()
        # the success line of the new step appears only after the page has rerun on the new ladder
        page.get_by_text(re.compile(r"calibration done: ladder step 2")).first.wait_for(timeout=90_000)
        _wait_idle(page, 90_000)
        after = _read_error(page)
        page.locator(".js-plotly-plot .main-svg").first.wait_for(timeout=60_000)  # the ladder chart
        page.screenshot(path=str(ARTIFACTS / "dashboard_model.png"), full_page=True)
        assert after < before, (before, after)
        assert page.locator("[data-testid='stException']").count() == 0
        assert not errors, errors


def _read_error(page) -> float:
    """The current model's error as the Model page shows it (element with data 'current error')."""
    text = page.get_by_text(re.compile(r"current error: [0-9.eE+-]+")).first.inner_text(timeout=60_000)
    return float(re.search(r"current error: ([0-9.eE+-]+)", text).group(1))


def test_report_opens_offline_in_browser(browser, tmp_path):
    sys.path.insert(0, str(ROOT / "tests" / "report"))
    from report_fixtures import write_campaign

    from correlate.report import build_report

    folder = write_campaign(tmp_path / "c")
    out = tmp_path / "report.html"
    build_report(folder, out)
    context = browser.new_context(offline=True)
    requests = []

    def block(route):
        requests.append(route.request.url)
        route.abort()

    context.route(re.compile(r"^(?!file:).*"), block)
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(out.as_uri(), wait_until="load")
    # plotly.js is decompressed in the page (DecompressionStream), then every figure div is drawn
    page.wait_for_function("() => document.documentElement.dataset.figures === 'drawn'", timeout=30_000)
    n_divs = page.locator("div.figure-plot").count()
    assert n_divs >= 1
    assert page.locator("div.figure-plot .main-svg").count() >= n_divs
    from correlate.report import sections as report_sections

    assert page.locator("section[data-section]").count() == len(report_sections.SECTIONS)
    # it prints: the test matrix and the sign-off start new pages of an A4 PDF
    pdf = page.pdf(format="A4", print_background=True)
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page") >= 3
    page.screenshot(path=str(ARTIFACTS / "report.png"), full_page=False)
    assert requests == [], requests
    assert not errors, errors
    context.close()


# --- issue 13: the whole path from raw lab files, and bad uploads ------------------------------------
RAW_FILES = ("drop01.csv", "drop02.csv", "drop04.csv", "plate_drop.toml")
#: speed [m/s] and absolute bag pressure [Pa] of each run, as the campaign's test log gives them
CONDITIONS = {"drop01": (4.0, 110000.0), "drop02": (6.0, 110000.0), "drop04": (6.0, 120000.0)}


def _goto(page, name):
    page.get_by_role("link", name=name, exact=True).first.click()
    page.get_by_role("heading", name=re.compile(name if name != "Build" else "Build a campaign")).first.wait_for(
        timeout=60_000
    )
    _wait_idle(page, 90_000)


def _verdict(page) -> str:
    """The one verdict sentence as the page shows it (the alert that starts with 'Verdict: The model')."""
    loc = page.get_by_text(re.compile(r"^Verdict: The model")).first
    loc.wait_for(timeout=90_000)
    return loc.inner_text().removeprefix("Verdict: ").strip()


def _fill_number(page, label, index, value):
    box = page.get_by_label(label, exact=True).nth(index)
    box.fill(str(value))
    box.press("Enter")
    _wait_idle(page)


def test_raw_files_to_report_in_browser(browser, tmp_path):
    """From three raw lab files with no manifest: build the campaign, diagnose, add the effect,
    recalibrate, overlay baseline and rung, export the CSV and the report, reload; the verdict is
    the same sentence on every page and in the report."""
    raw = tmp_path / "raw"
    raw.mkdir()
    for name in RAW_FILES:
        shutil.copy(ROOT / "test_data" / "hidden_heat_loss" / name, raw / name)
    env = {"CORRELATE_TEST_DATA": str(tmp_path / "none"), "CORRELATE_WORKSPACE": str(tmp_path / "ws")}
    with dashboard(env) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1100}, accept_downloads=True)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url, wait_until="domcontentloaded")
        page.get_by_text("No campaign is open").first.wait_for(timeout=60_000)
        # Build: upload, conditions per run, save
        _goto(page, "Build")
        page.locator("[data-testid='stFileUploaderDropzoneInput']").first.set_input_files(
            [str(raw / n) for n in RAW_FILES]
        )
        _wait_idle(page)
        page.get_by_role("button", name="Use these files").click()
        page.get_by_text("3 lab file(s)").wait_for(timeout=60_000)
        _wait_idle(page)
        for i, (speed, pressure) in enumerate(CONDITIONS.values()):
            _fill_number(page, "speed [m/s]", i, speed)
            _fill_number(page, "pressure [Pa]", i, pressure)
        page.get_by_role("button", name="Save and open").click()
        page.get_by_text(re.compile(r"Saved campaign.toml and opened")).wait_for(timeout=90_000)
        _wait_idle(page)
        page.screenshot(path=str(ARTIFACTS / "e2e_build.png"), full_page=True)
        # Diagnose, add the top effect
        _goto(page, "Diagnose")
        page.get_by_role("button", name="Run the diagnosis").click()
        add = page.get_by_role("button", name=re.compile(r"Add the top effect \(heat_loss\)"))
        add.wait_for(timeout=120_000)
        _wait_idle(page, 90_000)
        assert "heat_loss missing" in _verdict(page)
        add.click()
        page.get_by_text("calibrate it on the Model page").wait_for(timeout=120_000)
        _wait_idle(page, 90_000)
        # Model: recalibrate
        _goto(page, "Model")
        page.get_by_role("button", name="Calibrate", exact=True).click()
        page.get_by_text(re.compile(r"calibration done: ladder step 2")).first.wait_for(timeout=120_000)
        _wait_idle(page, 90_000)
        # Report: built (diagnosing the current model once), downloaded
        _goto(page, "Report")
        page.get_by_role("button", name="Build the report").click()
        page.get_by_role("button", name="Download the report").wait_for(timeout=180_000)
        _wait_idle(page, 90_000)
        with page.expect_download() as dl:
            page.get_by_role("button", name="Download the report").click()
        report = tmp_path / "report.html"
        dl.value.save_as(report)
        # Compare: the same verdict, baseline and rungs on one plot, the CSV export
        _goto(page, "Compare")
        verdict = _verdict(page)
        page.get_by_role("tab", name="Runs and rungs").click()
        page.get_by_text("ladder steps of one run").click()
        _wait_idle(page, 90_000)
        page.get_by_text("step 1: + heat_loss").first.wait_for(timeout=90_000)
        page.screenshot(path=str(ARTIFACTS / "e2e_rungs.png"), full_page=True)
        page.get_by_role("tab", name="Export").click()
        with page.expect_download() as dl:
            page.get_by_role("button", name="Time histories (CSV)").click()
        csv = tmp_path / "th.csv"
        dl.value.save_as(csv)
        assert csv.read_text().splitlines()[0] == "run,channel,unit,time [s],test,model,residual"
        for name in ("Diagnose", "Model"):
            _goto(page, name)
            assert _verdict(page) == verdict, name
        # the report says the same
        rep = browser.new_page()
        rep.goto(report.as_uri(), wait_until="load")
        assert rep.locator("p.verdict").first.inner_text().strip() == verdict
        rep.close()
        # a reload keeps the campaign and the diagnosis
        page.reload(wait_until="domcontentloaded")
        _wait_idle(page, 90_000)
        page.get_by_role("heading", name="Model").first.wait_for(timeout=60_000)
        assert _verdict(page) == verdict
        assert page.locator("[data-testid='stException']").count() == 0
        assert not errors, errors


def test_bad_uploads_keep_the_good_campaign_in_browser(browser, tmp_path):
    import io
    import zipfile

    env, campaign_title = _bundled_env(tmp_path)
    junk = tmp_path / "junk.csv"
    junk.write_bytes(bytes(range(256)) * 16)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("ok.csv", "1")
        zf.writestr("../escape.csv", "2")
    slip = tmp_path / "slip.zip"
    slip.write_bytes(buf.getvalue())
    with dashboard(env) as url:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(url, wait_until="domcontentloaded")
        page.get_by_text(f"Campaign: {campaign_title}").first.wait_for(timeout=60_000)
        _wait_idle(page)
        for bad in (junk, slip):
            page.get_by_role("tab", name="Upload files").click()
            page.locator("[data-testid='stFileUploaderDropzoneInput']").first.set_input_files(str(bad))
            _wait_idle(page)
            page.get_by_role("button", name="Open uploaded files").click()
            page.locator("[data-testid='stAlertContentError']").first.wait_for(timeout=60_000)
            _wait_idle(page)
            body = page.locator("body").inner_text()
            assert bad.name in body
            assert str(tmp_path) not in body and "/ws/" not in body and "upload-" not in body
            assert f"Campaign: {campaign_title}" in body and "manifest not found" not in body
            assert page.locator("[data-testid='stAlertContentError']").count() == 1
        assert not (tmp_path / "escape.csv").exists()
        _goto(page, "Compare")
        page.get_by_role("tab", name="Overlays", exact=True).click()
        page.locator(".js-plotly-plot .main-svg").first.wait_for(timeout=60_000)
        assert page.locator("[data-testid='stAlertContentError']").count() == 0
        assert f"Campaign: {campaign_title}" in page.locator("body").inner_text()
