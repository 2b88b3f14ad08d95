"""The children of ``placectl up`` without a router: their command line, the launcher, the plan."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from placectl.local_processes import LAUNCHER, child_command
from placectl.up_config import CHILD_ENV_DROP, UpConfig, child_env, plan_services

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")


@linux_only
def test_children_start_through_the_launcher_with_ups_pid() -> None:
    assert child_command("placectl.router", ["--listen", "x"]) == [
        sys.executable,
        "-m",
        LAUNCHER,
        str(os.getpid()),
        "placectl.router",
        "--listen",
        "x",
    ]


@linux_only
def test_the_launcher_runs_the_module_as_main_in_its_own_process(tmp_path: Path) -> None:
    (tmp_path / "probe_child.py").write_text("import os, sys\nprint(__name__, os.getpid(), sys.argv[1:])\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        child_command("probe_child", ["a", "b"]), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.split(maxsplit=2) == ["__main__", str(proc.pid), "['a', 'b']\n"]


@linux_only
def test_the_launcher_exits_when_its_parent_is_not_the_one_named() -> None:
    out = subprocess.run([sys.executable, "-m", LAUNCHER, "1", "timeit", "-h"], capture_output=True, timeout=60)
    assert out.returncode == 1 and out.stdout == b""


def test_the_plan_starts_router_gateway_encoder_workers_then_the_learner(tmp_path: Path) -> None:
    config = UpConfig(workers=2, listen="tcp/127.0.0.1:7999", db=tmp_path / "j.sqlite3", run_dir=tmp_path / "run")
    plan = plan_services(config, "tcp/127.0.0.1:7999", want_learner=True)
    assert [s.name for s in plan] == ["router", "gateway", "encoder", "worker-1", "worker-2", "learner"]
    assert [s.optional for s in plan] == [False] * 5 + [True]
    assert plan[1].args == ["--connect", "tcp/127.0.0.1:7999", "--db", str(tmp_path / "j.sqlite3")]
    assert [s.name for s in plan_services(config, "tcp/127.0.0.1:7999", want_learner=False)][-1] == "worker-2"


def test_the_childrens_environment_drops_the_users_zenoh_settings() -> None:
    env = child_env({name: "x" for name in CHILD_ENV_DROP} | {"HOME": "/h"}, "tcp/127.0.0.1:1")
    assert env == {"HOME": "/h", "PYTHONUNBUFFERED": "1", "PLACE_ZENOH_CONNECT": "tcp/127.0.0.1:1", "MPLBACKEND": "Agg"}
