"""``placectl learn`` as a user runs it: a placed result, its files, the thesis baseline, bad options."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from placectl.errors import ExitCode

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )


def test_learning_completes_the_partial_demonstration_and_writes_its_outputs(tmp_path):
    proc = run_cli("learn", str(EXAMPLES / "demo_partial.csv"), "--json", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["placed"] is True and out["first_placed_rollout"] >= 1
    assert {"best_cost", "iterations", "rollouts", "first_placed_rollout"} <= out.keys()
    for name in ("learned.json", "initial.json", "history.json", "result.json", "trajectories.png", "cost.png"):
        assert (tmp_path / name).stat().st_size > 100, name
    history = json.loads((tmp_path / "history.json").read_text())
    assert history[0]["iteration"] == 0 and "sigma_norms" in history[0]
    assert "iteration    0" in proc.stderr  # plain progress lines when not on a terminal


def test_the_thesis_baseline_does_not_place_the_partial_demonstration_and_exits_10():
    proc = run_cli(
        "learn",
        str(EXAMPLES / "demo_partial.csv"),
        "--optimizer",
        "thesis",
        "--no-known-target",
        "--no-jig-frame",
        "--smooth",
        "0",
        "--shaping",
        "0",
        "--budget",
        "21",
        "--json",
    )
    assert proc.returncode == ExitCode.NOT_PLACED, proc.stderr
    out = json.loads(proc.stdout)
    assert out["placed"] is False and out["rollouts"] == 21 and out["stopped_because"] == "rollout budget"


@pytest.mark.parametrize(
    "args, message",
    [
        (("--optimizer", "magic"), "--optimizer must be one of"),
        (("--iterations", "-1"), "--iterations must be"),
        (("--budget", "0"), "--budget must be"),
        (("--jig-offset", "nan,0,0"), "finite"),
        (("--subspace", "x"), "--subspace"),
    ],
)
def test_bad_learning_options_are_refused(args, message):
    proc = run_cli("learn", str(EXAMPLES / "demo_clean.csv"), *args)
    assert proc.returncode == ExitCode.BAD_INPUT and message in proc.stderr and "Traceback" not in proc.stderr


def test_the_result_does_not_depend_on_the_number_of_worker_processes():
    from placectl.search.job import JobSpec, run_job
    from placectl.search.loop import LearnConfig
    from placectl.search.problem import SWITCHES_OFF

    data = (EXAMPLES / "demo_partial.csv").read_bytes()
    runs = []
    for workers in (1, 2):
        spec = JobSpec(
            switches=SWITCHES_OFF,
            config=LearnConfig(optimizer="thesis", max_rollouts=9, stop_on_placed=False),
            subspace="all",
            seed=4,
            workers=workers,
        )
        runs.append(run_job(data, spec))
    a, b = (r.result for r in runs)
    assert a.best_cost == b.best_cost and a.rollouts == b.rollouts == 9
    assert [p.current_cost for p in a.history] == [p.current_cost for p in b.history]
    assert (a.best_theta == b.best_theta).all()
