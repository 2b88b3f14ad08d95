"""``placectl demo generate`` and ``placectl simulate`` as a user runs them."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from placectl.errors import ExitCode


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args],
        capture_output=True,
        text=True,
        timeout=180,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )


@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> dict:
    out = {}
    root = tmp_path_factory.mktemp("demos")
    for variant, fmt in (("clean", "ur"), ("shifted", "rtde")):
        path = root / f"{variant}.csv"
        proc = run_cli("demo", "generate", "--variant", variant, "--seed", "3", "--format", fmt, "-o", str(path))
        assert proc.returncode == 0, proc.stderr
        assert f"wrote {path}" in proc.stderr
        out[variant] = path
    return out


def test_simulate_a_clean_demo_places_and_renders(demos, tmp_path):
    png = tmp_path / "final.png"
    proc = run_cli("simulate", str(demos["clean"]), "--json", "--render", str(png))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["placed"] is True and out["executed"] is True and out["ik_fraction"] == 1.0
    assert set(out["pose_error"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert out["peak_force_n"] < 100 and out["cost"] < 1.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_the_shifted_demo_at_the_moved_jig_is_not_placed(demos):
    proc = run_cli("simulate", str(demos["shifted"]), "--jig-offset", "0.02,0,0")
    assert proc.returncode == ExitCode.NOT_PLACED
    assert "placed: no" in proc.stdout and "why not placed:" in proc.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ("demo", "generate", "--variant", "wobbly", "-o", "x.csv"),
            "--variant must be one of clean, noisy, partial, shifted",
        ),
        (("simulate", "nope.csv"), "no such file"),
        (("simulate", "{clean}", "--jig-offset", "1,0,0"), "within +-0.2 m"),
        (("simulate", "{clean}", "--jig-offset", "0.01,nan,0"), "finite"),
    ],
)
def test_bad_options_are_refused_in_one_line(demos, tmp_path, args, message):
    args = [a.format(clean=demos["clean"]) for a in args]
    proc = run_cli(*args)
    assert proc.returncode == ExitCode.BAD_INPUT, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
