"""Resource limits per job: the gateway refuses a job over its limits at submission, the learner keeps a
running job within them.

    PLACE_GATEWAY_MAX_BUDGET / --max-budget          largest rollout budget (a job without one gets it)
    PLACE_GATEWAY_MAX_ITERATIONS / --max-iterations  largest iteration budget
    PLACE_GATEWAY_MAX_WALL_S / --max-wall-s          longest wall-time limit (JobOptions.max_wall_s; a job
                                                     without one gets it)
    PLACE_MAX_DEMO_BYTES / --max-demo-bytes          largest demonstration file

The learner stops a search before a generation that would exceed the rollout budget, and after the
iteration in which its wall time reached ``max_wall_s``; a job stopped by its wall time finishes like
one that used up its budget (placed or not_placed, with the best result so far), its summary's
``stopped_because`` saying ``wall-time limit of N s``. The loop's rules are checked without processes;
then for real: router, gateway (small limits), encoder, one sim worker and a learner as processes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
import zenoh
from test_learner_service import SWITCHES_OFF, common, learner, processes, wait_finished, wait_until
from zenoh_helpers import running_router, service_env

from placectl.clients import gateway as gw
from placectl.errors import OptionError, RefusedError, RemoteError, WireCode
from placectl.gateway.handlers import within_limits
from placectl.gateway.settings import GatewaySettings, parse_settings
from placectl.schemas.jobs import JobOptions, JobState
from placectl.search import loop
from placectl.search.loop import LearnConfig, LearnRun
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout
from placectl.transport.config import connect_session

DEMO = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
LAYOUT = ParamLayout(n_segments=2, n_dof=2, n_basis=3)
MAX_BUDGET, MAX_ITERATIONS, MAX_WALL_S, MAX_DEMO_BYTES = 50, 200, 600.0, 256 * 1024
LIMITS_ENV = {
    "PLACE_GATEWAY_MAX_BUDGET": str(MAX_BUDGET),
    "PLACE_GATEWAY_MAX_ITERATIONS": str(MAX_ITERATIONS),
    "PLACE_GATEWAY_MAX_WALL_S": f"{MAX_WALL_S:g}",
    "PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES),
}


# ---------------------------------------------------------------- settings and rules, no processes


def test_the_limits_are_settings_with_bounds_env_and_flags() -> None:
    default = parse_settings([], {})
    assert (default.max_budget, default.max_iterations, default.max_wall_s, default.max_demo_bytes) == (
        100_000,
        10_000,
        86_400.0,
        64 * 2**20,
    )
    env = parse_settings([], LIMITS_ENV)
    assert (env.max_budget, env.max_iterations, env.max_wall_s, env.max_demo_bytes) == (
        MAX_BUDGET,
        MAX_ITERATIONS,
        MAX_WALL_S,
        MAX_DEMO_BYTES,
    )
    flags = parse_settings(
        ["--max-budget", "7", "--max-iterations", "3", "--max-wall-s", "1.5", "--max-demo-bytes", "99"], LIMITS_ENV
    )
    assert (flags.max_budget, flags.max_iterations, flags.max_wall_s, flags.max_demo_bytes) == (7, 3, 1.5, 99)
    for env_name, value, message in [
        ("PLACE_GATEWAY_MAX_BUDGET", "0", "greater than or equal to 1"),
        ("PLACE_GATEWAY_MAX_BUDGET", "2000000", "less than or equal to 1000000"),
        ("PLACE_GATEWAY_MAX_ITERATIONS", "-1", "greater than or equal to 0"),
        ("PLACE_GATEWAY_MAX_WALL_S", "nan", "finite"),
        ("PLACE_GATEWAY_MAX_WALL_S", "0", "greater than 0"),
        ("PLACE_MAX_DEMO_BYTES", "0", "greater than or equal to 1"),
    ]:
        with pytest.raises(OptionError, match=f"{env_name}: .*{message}"):
            parse_settings([], {env_name: value})


def test_the_gateway_refuses_more_than_its_limits_naming_option_value_and_range() -> None:
    settings = GatewaySettings(max_budget=MAX_BUDGET, max_iterations=MAX_ITERATIONS, max_wall_s=MAX_WALL_S)
    cases = [
        ({"budget": 51}, "option budget=51 refused: this gateway accepts 1 to 50 rollouts (PLACE_GATEWAY_MAX_BUDGET)"),
        (
            {"iterations": 201},
            "option iterations=201 refused: this gateway accepts 0 to 200 iterations (PLACE_GATEWAY_MAX_ITERATIONS)",
        ),
        (
            {"max_wall_s": 600.5, "budget": 50},
            "option max_wall_s=600.5 refused: this gateway accepts more than 0 and at most 600 s "
            "(PLACE_GATEWAY_MAX_WALL_S)",
        ),
    ]
    for fields, message in cases:
        with pytest.raises(RefusedError) as info:
            within_limits(JobOptions(**fields), settings)
        assert str(info.value) == message
    at_limits = JobOptions(budget=50, iterations=200, max_wall_s=600.0)
    assert within_limits(at_limits, settings) == at_limits
    filled = within_limits(JobOptions(budget=None), settings)
    assert (filled.budget, filled.max_wall_s) == (MAX_BUDGET, MAX_WALL_S)


class _Result:
    def __init__(self, cost: float) -> None:
        self.cost, self.placed, self.executed = cost, False, True
        self.segment_costs = np.array([cost / 2, cost / 2])


def _evaluate(weights: np.ndarray, goals: np.ndarray) -> list[_Result]:
    return [_Result(float(np.sum(LAYOUT.flatten(w, g) ** 2)) + 1.0) for w, g in zip(weights, goals)]


def _run(name: str, config: LearnConfig) -> LearnRun:
    theta0 = np.full(LAYOUT.size, 0.1)
    return LearnRun(
        LAYOUT, theta0, make_optimizer(name, LAYOUT, theta0, popsize=config.popsize), config, np.random.default_rng(0)
    )


@pytest.mark.parametrize(
    ("name", "popsize", "budget", "rollouts"),
    [
        ("cma", 10, 300, 291),
        ("cma", 10, 25, 21),
        ("cma", 10, 11, 11),
        ("cma", 10, 10, 1),
        ("cma", 7, 30, 29),
        ("pgpe", 10, 25, 21),
        ("thesis", 10, 300, 299),
        ("thesis-basic", 10, 4, 3),
        ("thesis", 10, 1, 1),
    ],
)
def test_the_loop_never_runs_more_rollouts_than_the_budget(name: str, popsize: int, budget: int, rollouts: int) -> None:
    config = LearnConfig(
        optimizer=name, max_iterations=10**6, max_rollouts=budget, stop_on_placed=False, popsize=popsize
    )
    result = _run(name, config).run(_evaluate)
    assert (result.rollouts, result.stopped_because) == (rollouts, "rollout budget")
    assert all(p.rollouts <= budget for p in result.history)


def test_the_wall_time_limit_stops_the_loop_and_survives_a_checkpoint(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter(np.arange(0.0, 1e6, 0.25))  # each reading of the clock a quarter second later
    monkeypatch.setattr(loop, "now", lambda: float(next(clock)))
    config = LearnConfig(optimizer="cma", max_iterations=10**6, stop_on_placed=False, max_wall_s=3.0)
    run = _run("cma", config)
    run.start(_evaluate)
    run.step(_evaluate)
    restored = LearnRun.from_bytes(run.to_bytes())  # another learner goes on with the time spent so far
    assert restored.wall_s == run.wall_s > 0
    result = restored.run(_evaluate)
    assert result.stopped_because == "wall-time limit of 3 s" and restored.wall_s >= 3.0
    assert result.iterations == 11  # each iteration reads the clock twice: 0.25 s; iterations 0 to 11 make 3 s
    assert (
        "wall-time"
        not in _run("cma", LearnConfig(optimizer="cma", max_iterations=3, max_wall_s=None))
        .run(_evaluate)
        .stopped_because
    )


# ---------------------------------------------------------------- for real


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Router, gateway with the small limits, encoder, one sim worker and a learner; yields the router's endpoint."""
    db = tmp_path_factory.mktemp("limits") / "jobs.sqlite3"
    with running_router(zenoh_config_file) as endpoint:
        c = common(endpoint, zenoh_config_file)
        limits = [
            "--max-budget",
            str(MAX_BUDGET),
            "--max-iterations",
            str(MAX_ITERATIONS),
            "--max-wall-s",
            f"{MAX_WALL_S:g}",
            "--max-demo-bytes",
            str(MAX_DEMO_BYTES),
        ]
        with processes(
            (["-m", "placectl.gateway.service", *c, "--db", str(db), *limits], "place-gateway serving"),
            (["-m", "placectl.encoder.service", *c], "place-encoder serving"),
            (["-m", "placectl.sim_worker.service", *c, "--worker-id", "limits-w1"], "place-sim-worker serving"),
            learner(endpoint, zenoh_config_file, "limits-learner", "--unsupported", "fail"),
        ):
            yield endpoint


@pytest.fixture(scope="module")
def session(stack: str, zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    from placectl.clients.encoder import encoders_alive
    from placectl.clients.workers import live_workers

    s = connect_session([stack], config_path=zenoh_config_file)
    try:
        wait_until(
            lambda: gw.gateways_alive(s, timeout_s=1.0) and encoders_alive(s, timeout_s=1.0), "gateway and encoder up"
        )
        wait_until(lambda: live_workers(s, timeout_s=1.0) == ["limits-w1"], "the worker up")
        yield s
    finally:
        s.close()


def cli(endpoint: str, config: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args, "--connect", endpoint, "--config", str(config)],
        env=service_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.zenoh
def test_a_job_over_the_limits_is_refused_at_submission(
    stack: str, session: zenoh.Session, zenoh_config_file: Path, tmp_path: Path
) -> None:
    for options, needle in [
        (JobOptions(budget=MAX_BUDGET + 1), "option budget=51 refused: this gateway accepts 1 to 50 rollouts"),
        (JobOptions(iterations=MAX_ITERATIONS + 1), "option iterations=201 refused"),
        (JobOptions(max_wall_s=MAX_WALL_S * 2, budget=1), "option max_wall_s=1200 refused"),
    ]:
        with pytest.raises(RefusedError, match=needle):
            gw.submit_job(session, DEMO, client="greedy", options=options)
    big = tmp_path / "big.csv"
    big.write_bytes(DEMO + b"\n" * MAX_DEMO_BYTES)
    with pytest.raises(RemoteError, match=f"over the gateway's limit of {MAX_DEMO_BYTES} bytes") as info:
        gw.submit_job(session, big.read_bytes(), client="greedy")
    assert info.value.code is WireCode.TOO_LARGE
    assert gw.list_jobs(session, client="greedy") == []
    # The CLI: one line, exit 7 for the gateway's limits, 3 for the file.
    (tmp_path / "demo.csv").write_bytes(DEMO)
    proc = cli(stack, zenoh_config_file, "submit", str(tmp_path / "demo.csv"), "--budget", "51")
    assert proc.returncode == 7 and proc.stderr.strip() == (
        "placectl: error: option budget=51 refused: this gateway accepts 1 to 50 rollouts (PLACE_GATEWAY_MAX_BUDGET)"
    ), proc.stderr
    proc = cli(stack, zenoh_config_file, "submit", str(big))
    assert (
        proc.returncode == 3 and "(PLACE_MAX_DEMO_BYTES)" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    ), proc.stderr
    # Within the limits, a job without a budget or wall time gets the gateway's maximum: what it runs with is shown.
    job_id = gw.submit_job(session, DEMO, client="greedy", options=JobOptions(budget=None, iterations=0)).job_id
    shown = gw.show_job(session, job_id).options
    assert (shown.budget, shown.max_wall_s) == (MAX_BUDGET, MAX_WALL_S)
    gw.cancel_job(session, job_id)


@pytest.mark.zenoh
def test_the_learner_keeps_the_rollout_budget(session: zenoh.Session) -> None:
    """CMA-ES with 10 samples a generation and a budget of 25: iteration 0 and two generations (21); a third
    would need 31."""
    options = JobOptions(optimizer="cma", budget=25, iterations=MAX_ITERATIONS, seed=3, **SWITCHES_OFF)
    job_id = gw.submit_job(session, DEMO, client="budget", options=options).job_id
    assert wait_finished(session, job_id, timeout_s=120) in (JobState.PLACED, JobState.NOT_PLACED)
    summary = json.loads(gw.job_result(session, job_id).result)["summary"]
    assert (summary["rollouts"], summary["iterations"], summary["stopped_because"]) == (21, 2, "rollout budget")
    events = gw.job_events(session, job_id).events
    assert max(e.data["rollouts"] for e in events if e.kind == "progress") == 21 <= options.budget
    assert gw.show_job(session, job_id).job.rollouts == 21


@pytest.mark.zenoh
def test_the_learner_stops_a_job_at_its_wall_time_limit(session: zenoh.Session) -> None:
    """A job that would run 24 iterations (49 rollouts, several seconds) with a limit of 1 s: stopped after the
    iteration that reached it, finished with the best result so far and the reason."""
    options = JobOptions(
        optimizer="thesis", budget=MAX_BUDGET, iterations=MAX_ITERATIONS, seed=18, max_wall_s=1.0, **SWITCHES_OFF
    )
    job_id = gw.submit_job(session, DEMO, client="wall", options=options).job_id
    state = wait_finished(session, job_id, timeout_s=120)
    reply = gw.job_result(session, job_id)
    summary = json.loads(reply.result)["summary"]
    assert state in (JobState.PLACED, JobState.NOT_PLACED) and reply.error is None
    assert summary["stopped_because"] == "wall-time limit of 1 s"
    assert 1 <= summary["iterations"] < MAX_ITERATIONS and summary["rollouts"] < MAX_BUDGET, summary
    progress = [e.data for e in gw.job_events(session, job_id).events if e.kind == "progress"]
    assert progress[-1]["iteration"] == summary["iterations"]
