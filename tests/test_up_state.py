"""placectl up's state file (placectl.up_state) without a stack: written whole, found only for its own
endpoint and a live ``up``, and the lines ``workers`` / ``status`` add for what is down."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from placectl.up_state import RUN_DIR_ENV, STATE_FILE, clear_state, down_lines, local_stack_state, write_state

ENDPOINT = "tcp/127.0.0.1:7447"


def service(name: str, state: str, **more) -> dict:
    return {"name": name, "pid": 100, "log": f"run/{name}.log", "state": state, "restarts": 0, **more}


def test_the_state_file_is_replaced_whole_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    write_state(tmp_path, {"endpoint": ENDPOINT, "services": [service("router", "running")]})
    write_state(tmp_path, {"endpoint": ENDPOINT, "services": []})
    assert [p.name for p in tmp_path.iterdir()] == [STATE_FILE]
    doc = json.loads((tmp_path / STATE_FILE).read_text())
    assert doc["services"] == [] and doc["up_pid"] == os.getpid()
    clear_state(tmp_path)
    clear_state(tmp_path)  # twice: nothing to remove is no error
    assert list(tmp_path.iterdir()) == []


def test_a_command_finds_the_state_only_for_the_endpoint_it_connects_to(tmp_path: Path) -> None:
    write_state(tmp_path, {"endpoint": ENDPOINT, "services": []})
    env = {RUN_DIR_ENV: str(tmp_path)}
    assert local_stack_state(None, env) is not None  # the default endpoint
    assert local_stack_state(f"tcp/10.0.0.1:7447,{ENDPOINT}", env) is not None
    assert local_stack_state("tcp/127.0.0.1:7448", env) is None
    assert local_stack_state(None, {RUN_DIR_ENV: str(tmp_path / "elsewhere")}) is None


def test_the_state_of_an_up_that_is_gone_is_ignored(tmp_path: Path) -> None:
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    doc = {"endpoint": ENDPOINT, "services": [], "up_pid": int(gone.stdout)}
    (tmp_path / STATE_FILE).write_text(json.dumps(doc))
    assert local_stack_state(None, {RUN_DIR_ENV: str(tmp_path)}) is None
    (tmp_path / STATE_FILE).write_text("{not json")
    assert local_stack_state(None, {RUN_DIR_ENV: str(tmp_path)}) is None


def test_one_line_for_each_service_that_is_not_running() -> None:
    state = {
        "services": [
            service("router", "running"),
            service("worker-1", "restarting", restarts=2, last_exit="SIGKILL", restart_at=1000.75),
            service("worker-2", "starting", pid=4242, restarts=1, last_exit="code 1"),
            service("learner", "gave up", restarts=5, last_exit="code 3"),
            service("encoder", "exited"),
        ]
    }
    assert down_lines(state, now_s=1000.0) == [
        "worker-1: restarting (exited: SIGKILL), restart 2 in 0.8 s; log run/worker-1.log",
        "worker-2: starting again (PID 4242, restart 1; exited: code 1), not ready yet; log run/worker-2.log",
        "learner: down: gave up on it after 5 restart(s) (last exit: code 3); log run/learner.log",
        "encoder: down (exited); log run/encoder.log",
    ]
    assert down_lines({"services": [service("router", "running")]}) == []
