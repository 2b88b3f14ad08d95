"""The services a wire fuzzer talks to: a place-router, a place-gateway (its SQLite job store in ``tmp``), a
place-encoder and a place-sim-worker, each a process with the admin-space config (fuzz_wire_client.py) and
RuntimeWarnings as errors (as pytest's filterwarnings has them: a NaN or an overflow in a service is
answered ``internal``, so the fuzzer sees it), stopped by PID at the end (tests/zenoh_helpers.py). Yields
the endpoint, the config file, the processes by role and a connected client session (once every role's
token is visible)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from subprocess import Popen

import zenoh
from fuzz_wire_client import write_admin_config
from test_encoder_service import ENCODER_READY, encoder_args
from test_gateway_service import GATEWAY_READY, gateway_args
from test_sim_worker_service import WORKER_READY, worker_args
from zenoh_helpers import running, running_router

from placectl.schemas.keys import ROLES, alive_selector
from placectl.transport.config import connect_session

WORKER_ID = "fuzz-w1"
STRICT = {"PYTHONWARNINGS": "error::RuntimeWarning"}  # numeric garbage (overflow, NaN) answers ``internal``
TOKENS_TIMEOUT_S = 30.0


@dataclass
class Stack:
    endpoint: str
    config: Path
    procs: dict[str, Popen]
    session: zenoh.Session


def _roles_alive(session: zenoh.Session) -> set[str]:
    keys = [str(r.ok.key_expr) for r in session.liveliness().get(alive_selector(), timeout=2.0) if r.ok is not None]
    return {k.split("/")[2] for k in keys}


@contextlib.contextmanager
def fuzz_stack(tmp: Path) -> Iterator[Stack]:
    config = write_admin_config(tmp / "fuzz-zenoh.json5")
    with contextlib.ExitStack() as stack:
        endpoint = stack.enter_context(running_router(config))
        procs = {
            "gateway": stack.enter_context(
                running(gateway_args(endpoint, config, tmp / "fuzz-jobs.sqlite3"), GATEWAY_READY, env=STRICT)
            ),
            "encoder": stack.enter_context(running(encoder_args(endpoint, config), ENCODER_READY, env=STRICT)),
            "worker": stack.enter_context(running(worker_args(endpoint, config, WORKER_ID), WORKER_READY, env=STRICT)),
        }
        session = connect_session([endpoint], config_path=config)
        stack.callback(session.close)
        deadline = time.monotonic() + TOKENS_TIMEOUT_S
        while (alive := _roles_alive(session)) < set(procs):
            assert time.monotonic() < deadline, f"only {sorted(alive)} of {list(ROLES)} announced themselves"
            time.sleep(0.05)
        yield Stack(endpoint, config, procs, session)
