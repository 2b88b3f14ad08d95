#!/usr/bin/env python
"""place-web's page weight and the time from a submission to the first progress shown, in a real browser.

Starts ``placectl up`` (router, gateway, encoder, learner, --workers sim workers, place-web; free ports, its own
database and run directory under a temporary directory) and headless Chromium (Debian's, driven by Playwright).
For each of --repeats runs, side by side:

- browser: the jobs page's form submits the bundled noisy demonstration (--iterations, seed = the run); the time
  from the click to the job page showing its first iteration (``#iteration`` no longer "–");
- baseline: the same demonstration POSTed to ``/api/jobs`` by httpx and its events read as Server-Sent Events;
  the time from the POST to the first ``progress`` event.

The ratio browser / baseline is what the page adds (the navigation, its scripts, its own EventSource). Page
weight: the bytes every response of a page load brought (the HTML, its scripts and stylesheet, the API calls
it makes at once), per page, measured from Playwright's responses, beside the size of the JSON the page's
list call alone returns.

    python benchmarks/bench_web.py [--repeats 3] [--workers 1] [--iterations 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "placectl" / "examples" / "demo_noisy.csv"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_up(tmp: Path, workers: int) -> tuple[subprocess.Popen, str]:
    router, web = free_port(), free_port()
    argv = [sys.executable, "-m", "placectl", "up", "--workers", str(workers), "--listen", f"tcp/127.0.0.1:{router}"]
    argv += ["--db", str(tmp / "jobs.sqlite3"), "--run-dir", str(tmp / "run"), "--web-listen", f"127.0.0.1:{web}"]
    err = open(tmp / "up.stderr", "wb")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.monotonic() + 120
    while "ready in" not in (tmp / "up.stderr").read_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"placectl up did not come up:\n{(tmp / 'up.stderr').read_text()}")
        time.sleep(0.1)
    return proc, f"http://127.0.0.1:{web}"


def baseline_first_progress_s(base: str, options: dict) -> float:
    with httpx.Client(base_url=base, timeout=120) as http:
        t0 = time.perf_counter()
        files = {"demo": ("demo_noisy.csv", DEMO.read_bytes(), "text/csv")}
        job = http.post("/api/jobs", files=files, data={"options": json.dumps(options)}).json()["job_id"]
        with http.stream("GET", f"/api/jobs/{job}/events") as resp:
            for line in resp.iter_lines():
                if line == "event: progress":
                    return time.perf_counter() - t0
    raise SystemExit("the baseline job ended without a progress event")


def page_weight(browser, url: str) -> dict[str, int]:
    """Bytes of every response a load of ``url`` brought (until the network is idle): ``total``, and of
    that the ``video`` (a job page's MP4, which the browser fetches as media: its body is not kept, so its
    Content-Length counts)."""
    page = browser.new_page()
    sizes: dict[str, int] = {"total": 0, "video": 0}

    def count(r) -> None:
        kind = r.headers.get("content-type") or ""
        if r.status == 204 or "event-stream" in kind:
            return
        try:
            size = len(r.body())
        except Exception:  # noqa: BLE001 - Chromium no longer holds the body (media): its declared length
            size = int(r.headers.get("content-length") or 0)
        sizes["total"] += size
        if kind.startswith("video/"):
            sizes["video"] += size

    page.on("response", count)
    page.goto(url, wait_until="networkidle")
    page.close()
    return sizes


def browser_first_progress_s(browser, base: str, options: dict) -> float:
    page = browser.new_page()
    page.goto(base + "/")
    page.set_input_files("#demo", str(DEMO))
    page.fill("#iterations", str(options["iterations"]))
    page.fill("#seed", str(options["seed"]))
    t0 = time.perf_counter()
    page.click("#go")
    page.wait_for_function(
        "document.getElementById('iteration') && document.getElementById('iteration').textContent !== '–'",
        timeout=120_000,
    )
    elapsed = time.perf_counter() - t0
    page.close()
    return elapsed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    tmp = Path(tempfile.mkdtemp(prefix="bench-web-"))
    up, base = start_up(tmp, args.workers)
    out: dict = {}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            try:
                browser_s, baseline_s = [], []
                for run in range(args.repeats):
                    options = {"iterations": args.iterations, "seed": run}
                    baseline_s.append(baseline_first_progress_s(base, options))
                    browser_s.append(browser_first_progress_s(browser, base, options))
                with httpx.Client(base_url=base) as http:
                    job = http.get("/api/jobs").json()[0]["job_id"]
                    list_bytes = len(http.get("/api/jobs").content)
                weights = {
                    name: page_weight(browser, base + path)
                    for name, path in (("jobs", "/"), ("job", f"/jobs/{job}"), ("workers", "/workers"))
                }
            finally:
                browser.close()
    finally:
        os.kill(up.pid, signal.SIGTERM)
        up.wait(timeout=60)
    out = {
        "first_progress_s": {"browser": browser_s, "baseline_sse": baseline_s},
        "first_progress_ratio_median": statistics.median(browser_s) / statistics.median(baseline_s),
        "page_weight_bytes": weights,
        "jobs_list_json_bytes": list_bytes,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"submission -> first progress shown: browser median {statistics.median(browser_s):.2f} s, "
            f"raw SSE client {statistics.median(baseline_s):.2f} s: ratio {out['first_progress_ratio_median']:.2f} "
            f"({args.repeats} runs each, {args.workers} worker(s))"
        )
        for name, size in weights.items():
            video = f", of which the video {size['video'] / 1000:.1f} kB" if size["video"] else ""
            print(f"page weight {name}: {size['total'] / 1000:.1f} kB (every response of one load{video})")
        print(f"the jobs list JSON alone: {list_bytes / 1000:.1f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
