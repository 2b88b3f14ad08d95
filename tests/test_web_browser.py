"""place-web in a real browser: headless Chromium (Debian's ``chromium``, scripts/setup.sh installs it) driven by
Playwright for Python pointed at that executable (Playwright's own browser download is not used), against real
processes (router, gateway, encoder, learner, sim worker, place-web; test_web_api's fixtures).

Open the dashboard, submit the bundled demonstration through the form, watch the job page follow it live to
placed (its state, iterations, cost curve and the six trajectory plots drawn by the page's own JavaScript),
play the learned rollout's video, download the URScript, and open the workers page. Every page's screenshot
is kept in ``out/screenshots/`` (PLACE_SCREENSHOTS moves it)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
import test_web_api
from test_web_api import DEMO, Web

pytestmark = pytest.mark.zenoh

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
SHOTS = Path(os.environ.get("PLACE_SCREENSHOTS", Path(__file__).resolve().parents[1] / "out" / "screenshots"))
LIVE_TIMEOUT_MS = 120_000

stack = test_web_api.stack  # the module fixtures, used here by name
web = test_web_api.web


@pytest.fixture(scope="module")
def browser() -> Iterator:
    from playwright.sync_api import sync_playwright

    assert Path(CHROMIUM).exists(), f"no Chromium at {CHROMIUM}: scripts/setup.sh test installs Debian's chromium"
    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--autoplay-policy=no-user-gesture-required"]
        )
        try:
            yield b
        finally:
            b.close()


def test_submit_through_the_form_watch_it_live_play_the_video_and_download_the_program(
    browser, web: Web, tmp_path: Path
) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    context = browser.new_context(accept_downloads=True, viewport={"width": 1200, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(web.base + "/")
        page.wait_for_selector("#jobs")
        assert page.wait_for_selector("#who").text_content() == "as web"  # the visitor's gateway user
        page.screenshot(path=str(SHOTS / "jobs.png"), full_page=True)
        page.set_input_files("#demo", str(DEMO))
        page.fill("#iterations", "20")
        page.fill("#seed", "3")
        page.click("#go")
        page.wait_for_url("**/jobs/job-*", timeout=30_000)
        job_id = page.url.rsplit("/", 1)[1]
        assert page.inner_text("#title") == f"Job {job_id}"
        # live: the page's EventSource brings the events; the state ends placed
        page.wait_for_function("document.body.dataset.state === 'placed'", timeout=LIVE_TIMEOUT_MS)
        assert page.inner_text("#state") == "placed" and page.inner_text("#placed") == "yes"
        assert int(page.inner_text("#rollouts")) >= 1 and page.inner_text("#best-cost") != "–"
        assert page.locator("#cost svg path").count() >= 1, "the cost curve"
        page.wait_for_function("document.querySelectorAll('#trajectories svg').length === 6", timeout=30_000)
        assert page.locator("#trajectories svg path[data-series='learned']").count() == 6
        assert page.locator("#trajectories svg path[data-series='demo']").count() == 6
        # the video of the learned rollout plays
        page.wait_for_selector("#video")
        page.wait_for_function("document.getElementById('video').readyState >= 2", timeout=60_000)
        page.evaluate("document.getElementById('video').play()")
        page.wait_for_function("document.getElementById('video').currentTime > 0.2", timeout=30_000)
        assert page.evaluate("document.getElementById('video').duration") > 1.0
        page.screenshot(path=str(SHOTS / "job.png"), full_page=True)
        with page.expect_download() as download:
            page.click("#urscript")
        script = Path(download.value.path()).read_text()
        assert download.value.suggested_filename == f"{job_id}.script" and "servoj(" in script
        with page.expect_download() as download:
            page.click("#urscript-movel")
        movel = Path(download.value.path()).read_text()
        assert "movel(p[" in movel and "servoj(" not in movel
        page.goto(web.base + "/workers")
        page.wait_for_selector("#workers tbody tr", timeout=15_000)
        assert page.locator("#workers tbody tr").count() == 1
        page.screenshot(path=str(SHOTS / "workers.png"), full_page=True)
        assert not errors, errors
    finally:
        context.close()
