#!/usr/bin/env python
"""CLI benchmark: how long a user waits for ``placectl``, each figure a fresh process, as a user runs it.

Measured (wall time from spawn to exit, time.perf_counter around subprocess.run):

- ``placectl --help`` against ``python -c "import numpy"``, side by side: --repeats R pairs (default 7)
  alternating the two, so the shared machine's drifting speed hits both alike; medians and the ratio
  of the medians. Target: at most 3 (issue 11; it was 12, 1.4 s, when every command imported
  scipy.signal through the encoder);
- ``placectl list`` with no router (a free port where nothing listens): the error line and exit 4.
  Target: within the client's connect timeout (2 s, transport.config.DEFAULT_CONNECT_TIMEOUT_S;
  it was 3.5 s);
- against a running stack that this script starts itself (``placectl up --workers 1`` on a free port,
  its own temporary database and run directory, waited for until its ``ready in`` line): ``list``,
  ``status <job>`` and ``watch <job>`` of one finished job (submitted once, untimed, with
  ``--iterations 1 --budget 20 --wait``), R times each, medians and mins. ``watch`` of a finished job
  replays its events and exits.

``placectl`` here is ``sys.executable -m placectl`` (the console script does the same import). The
environment is the caller's without PLACE_* / ZENOH_* settings. The stack is stopped by its PID
(SIGTERM, then SIGKILL after 20 s; ``placectl up`` stops its services) in a finally block, on errors,
Ctrl-C and SIGTERM too.

Usage: python benchmarks/bench_cli.py [--repeats R] [--no-stack] [--json]
With --json, stdout carries one JSON object with every figure and the table goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_util import TerminatedError, on_sigterm

HELP_RATIO_TARGET = 3.0
CONNECT_TIMEOUT_S = 2.0  # the CLI's (transport.config.DEFAULT_CONNECT_TIMEOUT_S)
READY_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 20.0
REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "placectl" / "examples" / "demo_clean.csv"
PLACECTL = [sys.executable, "-m", "placectl"]


def clean_env() -> dict[str, str]:
    """This process's environment without PLACE_* / ZENOH_* settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PLACE_", "ZENOH_"))}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def timed(argv: list[str], timeout_s: float = 120.0) -> tuple[float, subprocess.CompletedProcess]:
    """Wall time [s] of one process from spawn to exit, and its result."""
    t0 = time.perf_counter()
    proc = subprocess.run(
        argv, capture_output=True, text=True, timeout=timeout_s, env=clean_env(), stdin=subprocess.DEVNULL
    )
    return time.perf_counter() - t0, proc


def summary(times_s: list[float]) -> dict[str, float]:
    return {"median_s": statistics.median(times_s), "min_s": min(times_s), "n": len(times_s)}


def bench_help(repeats: int) -> dict:
    """``placectl --help`` and ``python -c "import numpy"`` alternated, ``repeats`` pairs."""
    numpy_s, help_s = [], []
    for i in range(repeats + 1):  # the first pair warms the page cache and is not counted
        pair = [("numpy", [sys.executable, "-c", "import numpy"]), ("help", [*PLACECTL, "--help"])]
        for name, argv in pair if i % 2 == 0 else pair[::-1]:
            took_s, proc = timed(argv)
            if proc.returncode != 0:
                raise RuntimeError(f"{argv} exited {proc.returncode}: {proc.stderr.strip()}")
            if i > 0:
                (numpy_s if name == "numpy" else help_s).append(took_s)
    numpy_m, help_m = statistics.median(numpy_s), statistics.median(help_s)
    return {"numpy": summary(numpy_s), "help": summary(help_s), "ratio": help_m / numpy_m}


def bench_no_router(repeats: int) -> dict:
    """``placectl list`` against a port where nothing listens."""
    times_s, lines = [], set()
    for _ in range(repeats):
        took_s, proc = timed([*PLACECTL, "list", "--connect", f"tcp/127.0.0.1:{free_tcp_port()}"])
        if proc.returncode != 4:
            raise RuntimeError(f"list with no router exited {proc.returncode}, not 4: {proc.stderr.strip()}")
        times_s.append(took_s)
        lines.add(re.sub(r"127\.0\.0\.1:\d+", "127.0.0.1:<port>", proc.stderr.strip()))
    return {**summary(times_s), "message": sorted(lines)}


def start_stack(tmp: Path) -> tuple[subprocess.Popen, str, float]:
    """``placectl up --workers 1`` on a free port; returns the process, its endpoint and the time to ready."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    argv = [*PLACECTL, "up", "--workers", "1", "--listen", endpoint, "--db", str(tmp / "jobs.sqlite3")]
    argv += ["--run-dir", str(tmp / "run")]
    err = tmp / "up.stderr"
    t0 = time.perf_counter()
    with open(tmp / "up.stdout", "wb") as so, open(err, "wb") as se:
        up = subprocess.Popen(argv, stdout=so, stderr=se, env=clean_env(), stdin=subprocess.DEVNULL)
    while "ready in" not in err.read_text():
        if up.poll() is not None:
            raise RuntimeError(f"placectl up exited {up.returncode}:\n{err.read_text()}")
        if time.perf_counter() - t0 > READY_TIMEOUT_S:
            raise RuntimeError(f"placectl up not ready within {READY_TIMEOUT_S:g} s:\n{err.read_text()}")
        time.sleep(0.05)
    return up, endpoint, time.perf_counter() - t0


def stop_stack(up: subprocess.Popen) -> None:
    """SIGTERM to ``placectl up`` by its PID (it stops its services), SIGKILL if it has not exited in time."""
    if up.poll() is None:
        up.send_signal(signal.SIGTERM)
        try:
            up.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            up.kill()
            up.wait()


def bench_stack(repeats: int, tmp: Path) -> dict:
    """``list``, ``status`` and ``watch`` against a running stack, ``repeats`` rounds of the three."""
    up, endpoint, ready_s = start_stack(tmp)
    try:
        connect = ["--connect", endpoint]
        submit_s, proc = timed([*PLACECTL, "submit", str(DEMO), "--iterations", "1", "--budget", "20", *connect])
        if proc.returncode != 0:
            raise RuntimeError(f"submit exited {proc.returncode}: {proc.stderr.strip()}")
        job = proc.stdout.split()[0]
        _, proc = timed([*PLACECTL, "watch", job, *connect], timeout_s=300.0)  # untimed: until the job ends
        commands = {"list": ["list"], "status": ["status", job], "watch": ["watch", job]}
        times_s: dict[str, list[float]] = {name: [] for name in commands}
        for i in range(repeats):
            names = list(commands)[i % 3 :] + list(commands)[: i % 3]  # rotated: drift hits all alike
            for name in names:
                took_s, proc = timed([*PLACECTL, *commands[name], *connect])
                if proc.returncode not in (0, 10, 11, 12):  # watch exits with the job's outcome
                    raise RuntimeError(f"{name} exited {proc.returncode}: {proc.stderr.strip()}")
                times_s[name].append(took_s)
        return {"ready_s": ready_s, "job": job, **{name: summary(t) for name, t in times_s.items()}}
    finally:
        stop_stack(up)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed runs of each command (default 7)")
    ap.add_argument("--no-stack", action="store_true", help="leave out the commands against a running stack")
    ap.add_argument("--json", action="store_true", help="JSON with every figure on stdout, the table on stderr")
    args = ap.parse_args(argv)
    out = sys.stderr if args.json else sys.stdout
    previous_sigterm = signal.signal(signal.SIGTERM, on_sigterm)
    report: dict = {"python": platform.python_version(), "cores": os.cpu_count(), "load_1m": os.getloadavg()[0]}
    try:
        report["help"] = bench_help(args.repeats)
        report["no_router"] = bench_no_router(args.repeats)
        if not args.no_stack:
            with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
                report["stack"] = bench_stack(args.repeats, Path(tmp))
    except (TerminatedError, KeyboardInterrupt) as exc:
        print(f"bench_cli: stopped ({exc})", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
    report["load_1m_end"] = os.getloadavg()[0]
    h, n = report["help"], report["no_router"]
    print(f"python {report['python']}, {report['cores']} cores, load {report['load_1m']:.2f} at the start", file=out)
    print(f"{'command':<40} {'median':>8} {'min':>8}", file=out)
    rows = [('python -c "import numpy"', h["numpy"]), ("placectl --help", h["help"]), ("placectl list, no router", n)]
    for name, key in (("list", "list"), ("status <job>", "status"), ("watch <finished job>", "watch")):
        if "stack" in report:
            rows.append((f"placectl {name}, stack up", report["stack"][key]))
    for name, s in rows:
        print(f"{name:<40} {s['median_s']:>7.3f}s {s['min_s']:>7.3f}s", file=out)
    ok = "PASS" if h["ratio"] <= HELP_RATIO_TARGET else "MISS"
    print(f"--help / import numpy: {h['ratio']:.2f} (target <= {HELP_RATIO_TARGET:g}: {ok})", file=out)
    ok = "PASS" if n["median_s"] <= CONNECT_TIMEOUT_S else "MISS"
    print(f"list, no router: {n['median_s']:.2f} s (target <= {CONNECT_TIMEOUT_S:g} s: {ok}): {n['message']}", file=out)
    if "stack" in report:
        print(f"stack ready after {report['stack']['ready_s']:.1f} s; job {report['stack']['job']}", file=out)
    print(f"load {report['load_1m_end']:.2f} at the end", file=out)
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
