"""A local ``placectl learn`` and a job (``placectl submit --wait`` on a real stack: router, gateway, encoder,
a sim worker and a learner, each a process) with the same flags and seed give the same result: the same
best parameters, cost, placement, rollouts and history. Both turn the flags into JobOptions the same way
(cli/option_flags.py) and the options into the search's types with one function (search/job.py
spec_from_options); the learner runs with ``--unsupported fail``, so its rollouts are the sim worker's."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest
from test_learner_service import common, learner, processes, wait_until
from zenoh_helpers import running_router, service_env

from placectl.clients import gateway as gw
from placectl.transport.config import connect_session

pytestmark = pytest.mark.zenoh

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_partial.csv"
FLAGS = [
    "--seed",
    "5",
    "--budget",
    "21",
    "--keep-going",
    "--shaping",
    "0",
    "--format",
    "ur",
    "--jig-offset",
    "0.005,0,0",
]
SAME = ("placed", "best_cost", "iterations", "rollouts", "first_placed_rollout", "stopped_because", "optimizer", "seed")


def placectl(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "placectl", *args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=service_env({"MPLBACKEND": "Agg"}))


@contextlib.contextmanager
def learning_stack(
    config: Path, db: Path, name: str, *, gateway: Sequence[str] = (), learner_flags: Sequence[str] = ()
) -> Iterator[list[str]]:
    """Router, gateway (its extra flags ``gateway``), encoder, a sim worker ``<name>-w1`` and a learner, each a
    process, up and seen; yields the CLI's --connect / --config flags."""
    from placectl.clients.workers import live_workers

    with running_router(config) as endpoint:
        c = common(endpoint, config)
        with processes(
            (["-m", "placectl.gateway.service", *c, "--db", str(db), *gateway], "place-gateway serving"),
            (["-m", "placectl.encoder.service", *c], "place-encoder serving"),
            (["-m", "placectl.sim_worker.service", *c, "--worker-id", f"{name}-w1"], "place-sim-worker serving"),
            learner(endpoint, config, f"{name}-learner", *learner_flags),
        ):
            s = connect_session([endpoint], config_path=config)
            try:
                wait_until(lambda: gw.gateways_alive(s, timeout_s=1.0), "the gateway up")
                wait_until(lambda: live_workers(s, timeout_s=1.0) == [f"{name}-w1"], "the worker up")
            finally:
                s.close()
            yield c


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[str]]:
    db = tmp_path_factory.mktemp("same-result") / "jobs.sqlite3"
    with learning_stack(zenoh_config_file, db, "same", learner_flags=("--unsupported", "fail")) as flags:
        yield flags


def learn_and_submit(
    demo: Path, flags: Sequence[str], stack: list[str], out: Path, *result_flags: str
) -> tuple[dict, dict, str]:
    """``learn --json --out OUT/local`` and ``submit --wait`` with the same flags: learn's JSON, the job's
    result document (``result --json``, with ``result_flags``) and the job id; both exited alike."""
    local = placectl("learn", str(demo), *flags, "--json", "--out", str(out / "local"))
    assert local.returncode in (0, 10), local.stderr
    submitted = placectl("submit", str(demo), *flags, "--wait", "--json", "--timeout", "240", *stack)
    assert submitted.returncode == local.returncode, submitted.stderr
    job_id = json.loads(submitted.stdout)["job_id"]
    fetched = placectl("result", job_id, "--json", *result_flags, *stack)
    assert fetched.returncode == 0, fetched.stderr
    return json.loads(local.stdout), json.loads(fetched.stdout)["result"], job_id


def test_a_local_run_and_a_job_with_the_same_options_give_the_same_result(stack: list[str], tmp_path: Path) -> None:
    mine, theirs, _ = learn_and_submit(DEMO, FLAGS, stack, tmp_path)
    assert {k: mine[k] for k in SAME} == {k: theirs["summary"][k] for k in SAME}
    assert mine["rollouts"] == 21 and mine["seed"] == 5
    local_doc = json.loads((tmp_path / "local" / "result.json").read_text())
    assert local_doc["best_theta"] == theirs["best_theta"]  # bit-identical parameters
    assert local_doc["fit"] == theirs["fit"] and theirs["fit"]["met"]  # the encoder's fit check, in both results
    history = json.loads((tmp_path / "local" / "history.json").read_text())
    assert [h["best_cost"] for h in history] == [h["best_cost"] for h in theirs["history"]]
    assert [h["current_cost"] for h in history] == [h["current_cost"] for h in theirs["history"]]
    assert theirs["summary"]["evaluator"] != "local"  # the job's rollouts ran on the sim worker


def test_a_job_of_three_demonstrations_gives_the_result_of_learn_with_the_three(
    stack: list[str], tmp_path: Path
) -> None:
    """The gateway keeps all three files, the learner has the encoder encode all three: the same result."""
    examples = DEMO.parent
    demos = [str(examples / f"demo_{v}.csv") for v in ("clean", "noisy", "clean")]
    flags = ["--seed", "2", "--budget", "11", "--keep-going", "--smooth", "0"]
    local = placectl("learn", *demos, *flags, "--json", "--out", str(tmp_path / "local"))
    assert local.returncode in (0, 10), local.stderr
    submitted = placectl("submit", *demos, *flags, "--wait", "--json", "--timeout", "240", *stack)
    assert submitted.returncode == local.returncode, submitted.stderr
    fetched = placectl("result", json.loads(submitted.stdout)["job_id"], "--json", *stack)
    theirs = json.loads(fetched.stdout)["result"]
    mine = json.loads(local.stdout)
    assert {k: mine[k] for k in SAME} == {k: theirs["summary"][k] for k in SAME}
    local_doc = json.loads((tmp_path / "local" / "result.json").read_text())
    assert local_doc["best_theta"] == theirs["best_theta"]
    from placectl.dmp.pipeline import encode_demo
    from placectl.schemas.encode import EncodeOptions

    clean_alone = encode_demo(Path(demos[0]).read_bytes(), EncodeOptions()).demo.positions
    assert len(theirs["demo_pose"]) != len(clean_alone)  # the job learned from the three, not from the first


def test_a_job_in_a_users_scene_is_served_by_the_running_worker_and_gives_learns_result(
    stack: list[str], tmp_path: Path
) -> None:
    """A scene the worker has never seen (the cover's files with the jig elsewhere, so another digest) travels
    with the job's problem: the worker, started before the file existed, compiles it and serves the job, and the
    result is learn's with the same --scene, bit for bit."""
    import shutil

    cover = Path(__file__).resolve().parents[1] / "placectl" / "scenes" / "data" / "cover"
    scene_dir = tmp_path / "my_scene"
    shutil.copytree(cover, scene_dir)
    text = (scene_dir / "scene.yaml").read_text()
    moved = text.replace("pos: [0.45, -0.15, 0.15], yaw: 0.0", "pos: [0.455, -0.15, 0.15], yaw: 0.02")
    assert moved != text
    (scene_dir / "scene.yaml").write_text(moved)
    flags = [*FLAGS[:7], "--scene", str(scene_dir / "scene.yaml")]
    mine, theirs, job_id = learn_and_submit(DEMO, flags, stack, tmp_path)
    assert {k: mine[k] for k in SAME} == {k: theirs["summary"][k] for k in SAME}
    local_doc = json.loads((tmp_path / "local" / "result.json").read_text())
    assert local_doc["best_theta"] == theirs["best_theta"]
    assert theirs["summary"]["evaluator"] != "local"
    assert theirs["scene"]["source"].endswith("scene.yaml") and theirs["scene"] == local_doc["scene"]
    default = placectl("learn", str(DEMO), *FLAGS[:7], "--json")  # the bundled scene: another result
    assert json.loads(default.stdout)["best_cost"] != mine["best_cost"]
    shown = placectl("status", job_id, "--json", *stack)
    assert json.loads(shown.stdout)["options"]["scene"]["bytes"] > 1000  # its size, not its bytes
