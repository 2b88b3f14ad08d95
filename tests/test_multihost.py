"""A new machine joins by starting a sim worker that connects to the router: three machines as Linux
network namespaces (tests/netns.py), every service a real process.

- **hub** (its own network namespace and host name): place-router, place-gateway, place-encoder and a
  place-learner, all connected to the router over the hub's loopback; the router also listens on the
  hub's end of each machine's link, ``tcp/10.231.<n>.1:7447``;
- **host A**, **host B**: nothing but sim workers, started with ``--connect tcp/10.231.<n>.1:7447``
  and no other configuration (multicast scouting off, as in every test).

The test process itself stays in its own namespace (nothing is added to it) and reaches the hub's
router through a unix socket (``unixsock-stream/...``): a client on the hub machine. Jobs are the small
thesis jobs of tests/test_job_faults.py (optimiser "thesis", switches off, partial demonstration,
budget 11 = 1 + 5 x 2 rollouts, seed 18), and every result is compared bit for bit with ``run_job`` of
the same options in this process (``assert_same_as_local``).

1. a job submitted on the hub with ``placectl submit --wait --json`` runs on the workers of both
   machines (each served rollouts; their WorkerInfo.host differ) and gives run_job's result;
2. host A's link is set down while its worker simulates a rollout of the job: the rollout goes to host
   B, the job ends with run_job's result; the link comes back and host A's worker (the same process)
   is seen again (liveliness token) and answers;
3. a worker started on host B while a job runs on host A alone takes part in that job.

How a cut link is noticed quickly. ``ip link set down`` sends no RST and no FIN: both TCP ends just go
quiet, so neither a closed query nor a vanished token comes as it does after a SIGKILL. Two guards:

- zenoh's session lease, ``transport/link/tx/lease: 2000`` ms with ``keep_alive: 4`` (a keep-alive every
  500 ms), in the config file of every process here (zenoh's default: 10000 ms). The lease a process
  announces is the one its peers hold it to: the router drops a worker's session, and with it the
  worker's liveliness token that the learner follows, after the *worker's* lease without news.
  Measured with zenoh 1.10.2 on this setup: worker lease 2 s, router 10 s: token gone 1.6 s after the
  cut; worker 10 s, router 2 s: 7.5 s. Then the learner re-queues the worker's items at once;
- the learner's request timeout, ``--request-timeout-s 3`` (env PLACE_LEARNER_REQUEST_TIMEOUT_S, default
  30 s): the backstop for a worker whose session lives on (hung, or an old zenoh lease). Kept above the
  lease so that a slow first rollout on a fresh worker of this loaded 2-core machine is not re-sent.

The learner runs unchanged but prints its Dispatcher's counters after every generation
(netns.learner_with_stats_main): that is where the re-dispatched count comes from. The measured
figures are printed (``pytest -s``, or on failure). On this 2-core machine (9 runs): the cut link seen
(token gone) 2.00 s after the cut, the iteration in progress done 2.1-2.2 s after it, through the
lease (0 request timeouts, 1-2 queries closed with no reply when the router dropped the session);
1 or 2 items re-dispatched (2 when host A held both samples of that generation: host B's previous
query had not closed yet when they were sent); the cut job 3.2-3.5 s wall time against 2.9-4.2 s for
the CLI's whole `submit --wait` of test 1; host A back 0.05-0.5 s after its link came up; a worker
started mid-job served 2.4-3.8 s after it was started; the file in 26-50 s.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from netns import Host, Hosts, dispatch_stats, learner_command, netns_unavailable
from test_job_faults import (
    DEMO,
    FINISHED,
    GATEWAY_READY,
    LEARNER_READY,
    OPTIONS,
    SWITCHES_OFF,
    WORKER_READY,
    assert_contiguous,
    assert_same_as_local,
    catch_busy,
    local_outcome,
    progress_of,
    served,
    wait_finished,
    wait_iteration,
    wait_until,
)
from zenoh_helpers import ENCODER_READY, ROUTER_READY, stderr_text, wait_for_line

from placectl.clients import gateway as gw
from placectl.schemas.jobs import JobOptions, JobState

pytestmark = [pytest.mark.netns, pytest.mark.zenoh]

PORT = 7447  # each namespace has its own ports: the router's default is free in a fresh hub
LEASE_MS = 2000
KEEP_ALIVE = 4
REQUEST_TIMEOUT_S = 3.0
JOB_LEASE_S = 3.0
MULTIHOST_CONFIG = f"""{{
  // tests/test_multihost.py: explicit endpoints only, and a cut link noticed in about 2 s
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{ link: {{ tx: {{ lease: {LEASE_MS}, keep_alive: {KEEP_ALIVE} }} }} }},
}}
"""
# 1 + 30 x 2: on one worker about 6 s; a worker started at iteration 1 served after about 2.5 s (iteration 12)
JOIN_OPTIONS = JobOptions(optimizer="thesis", budget=61, seed=18, **SWITCHES_OFF)
REJOIN_TIMEOUT_S = 20.0
# = OPTIONS (smooth 0 = off)
SUBMIT_FLAGS = [
    "--optimizer",
    "thesis",
    "--budget",
    "11",
    "--seed",
    "18",
    "--smooth",
    "0",
    "--no-jig-frame",
    "--no-known-target",
    "--shaping",
    "0",
    "--keep-going",
]


@pytest.fixture(scope="module")
def hosts() -> Iterator[Hosts]:
    """hub, host A and host B as network namespaces; deleted (with every process in them) at the end."""
    if (why := netns_unavailable()) is not None:
        pytest.skip(f"network namespaces unavailable: {why}")
    h = Hosts()
    try:
        h.add_hub()
        h.add_machine("host-a")
        h.add_machine("host-b")
        yield h
    finally:
        problems = h.close()
        for p in problems:
            print(f"--- netns clean-up: {p}")
        left = (
            [ns for ns in os.listdir("/run/netns") if ns.startswith(h.tag + "-")] if os.path.isdir("/run/netns") else []
        )
        assert not left, f"namespaces left behind: {left}"


@dataclass
class Hub:
    """The hub's processes and how the test and the machines reach them."""

    hosts: Hosts
    config: Path
    socket: Path
    learner: subprocess.Popen
    session: object  # the test's zenoh session, through the unix socket
    tokens: list[tuple[float, str, str]] = field(default_factory=list)  # (time.time(), worker id, "put" | "delete")
    lock: threading.Lock = field(default_factory=threading.Lock)

    def common(self, host: Host) -> list[str]:
        addr = "127.0.0.1" if host is self.hosts.hub else host.hub_address
        return ["--connect", f"tcp/{addr}:{PORT}", "--config", str(self.config)]

    def worker(self, host: Host, worker_id: str):
        proc = self.hosts.start(
            host, ["-m", "placectl.sim_worker.service", *self.common(host), "--worker-id", worker_id]
        )
        proc.worker_id = worker_id  # type: ignore[attr-defined]
        return proc

    def token_events(self, worker_id: str, kind: str, after: float) -> list[float]:
        with self.lock:
            return [t for t, w, k in self.tokens if w == worker_id and k == kind and t >= after]

    def stats(self) -> list[dict]:
        return dispatch_stats(stderr_text(self.learner))


@pytest.fixture(scope="module")
def hub(hosts: Hosts, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Hub]:
    import zenoh

    from placectl.clients.encoder import encoders_alive
    from placectl.schemas.keys import tokens_selector
    from placectl.transport.config import connect_session

    home = tmp_path_factory.mktemp("multihost")
    config = home / "multihost-zenoh.json5"
    config.write_text(MULTIHOST_CONFIG, encoding="utf-8")
    sock_dir = Path(tempfile.mkdtemp(prefix="plc-"))  # short: a unix socket path has at most 107 bytes
    sock = sock_dir / "hub.sock"
    h = hosts.hub
    listen = [
        f"tcp/127.0.0.1:{PORT}",
        *(f"tcp/{m.hub_address}:{PORT}" for m in hosts.machines.values() if m.hub_address),
        f"unixsock-stream/{sock}",
    ]
    common = ["--connect", f"tcp/127.0.0.1:{PORT}", "--config", str(config)]
    procs: dict[str, subprocess.Popen] = {}
    session = subscriber = None
    codes: dict[str, int | None] = {}
    try:
        procs["router"] = hosts.start(
            h, ["-m", "placectl.router", "--listen", ",".join(listen), "--config", str(config)]
        )
        wait_for_line(procs["router"], ROUTER_READY)
        procs["gateway"] = hosts.start(
            h,
            [
                "-m",
                "placectl.gateway.service",
                *common,
                "--db",
                str(home / "jobs.sqlite3"),
                "--lease-s",
                f"{JOB_LEASE_S:g}",
            ],
        )
        procs["encoder"] = hosts.start(h, ["-m", "placectl.encoder.service", *common])
        procs["learner"] = hosts.start(
            h,
            learner_command(
                [
                    *common,
                    "--learner-id",
                    "hub-learner",
                    "--poll-s",
                    "0.2",
                    "--lease-s",
                    f"{JOB_LEASE_S:g}",
                    "--request-timeout-s",
                    f"{REQUEST_TIMEOUT_S:g}",
                ]
            ),
        )
        for name, ready in (("gateway", GATEWAY_READY), ("encoder", ENCODER_READY), ("learner", LEARNER_READY)):
            wait_for_line(procs[name], ready)
        for proc in procs.values():
            hosts.check_python(proc)
        session = connect_session([f"unixsock-stream/{sock}"], config_path=config)
        hub = Hub(hosts, config, sock, procs["learner"], session)

        def on_token(sample: zenoh.Sample) -> None:  # a zenoh callback: only record
            kind = "put" if sample.kind == zenoh.SampleKind.PUT else "delete"
            with hub.lock:
                hub.tokens.append((time.time(), str(sample.key_expr).rsplit("/", 1)[-1], kind))

        subscriber = session.liveliness().declare_subscriber(tokens_selector("worker"), on_token, history=True)
        wait_until(
            lambda: gw.gateways_alive(session, timeout_s=1.0) and encoders_alive(session, timeout_s=1.0),
            "gateway and encoder up",
        )
        yield hub
    finally:
        if subscriber is not None:
            subscriber.undeclare()
        if session is not None:
            session.close()
        for name in reversed(list(procs)):  # learner, encoder, gateway, router
            codes[name] = hosts.stop(procs[name])
        for f in sock_dir.iterdir():
            f.unlink(missing_ok=True)
        sock_dir.rmdir()
    assert all(c == 0 for c in codes.values()), f"hub processes did not all exit 0 on SIGTERM: {codes}"


@pytest.fixture(scope="module")
def local():
    return local_outcome(OPTIONS)


def wait_workers(hub: Hub, worker_ids: list[str], timeout_s: float = 60.0) -> None:
    """Exactly these workers' tokens are up (cold workers import MuJoCo and Pinocchio: seconds)."""
    from placectl.clients.workers import live_workers

    wait_until(
        lambda: live_workers(hub.session, timeout_s=1.0) == sorted(worker_ids),
        f"exactly the workers {worker_ids} up",
        timeout_s,
    )


def started_workers(hub: Hub, *specs: tuple[Host, str]) -> list[subprocess.Popen]:
    procs = [hub.worker(host, wid) for host, wid in specs]
    for proc in procs:
        wait_for_line(proc, WORKER_READY, timeout_s=60)
        hub.hosts.check_python(proc)
    wait_workers(hub, [wid for _, wid in specs])
    return procs


def stop_workers(hub: Hub, procs: list[subprocess.Popen]) -> None:
    ids = {p.worker_id for p in procs}  # type: ignore[attr-defined]
    with hub.lock:
        print(f"token events of {sorted(ids)}: {[(round(t % 1000, 3), w, k) for t, w, k in hub.tokens if w in ids]}")
    codes = {p.worker_id: hub.hosts.stop(p) for p in procs}  # type: ignore[attr-defined]
    assert all(c == 0 for c in codes.values()), f"workers did not all exit 0 on SIGTERM: {codes}"


def job_stats(hub: Hub, job_id: str) -> dict:
    """The dispatcher's counters over this job: its last line minus the last line before the job."""
    lines = hub.stats()
    first = next(i for i, s in enumerate(lines) if s["job_id"] == job_id)
    last = max(i for i, s in enumerate(lines) if s["job_id"] == job_id)
    before = (
        lines[first - 1]
        if first > 0
        else {k: 0 for k in lines[last] if k not in ("job_id", "iteration", "at")} | {"by_worker": {}}
    )
    end = lines[last]
    delta = {k: end[k] - before.get(k, 0) for k in end if k not in ("job_id", "iteration", "at", "by_worker")}
    workers = set(end["by_worker"]) | set(before["by_worker"])
    delta["by_worker"] = {w: end["by_worker"].get(w, 0) - before["by_worker"].get(w, 0) for w in sorted(workers)}
    delta["by_worker"] = {w: n for w, n in delta["by_worker"].items() if n}
    return delta


def submit(hub: Hub, options: JobOptions, client: str) -> str:
    return gw.submit_job(hub.session, DEMO, client=client, filename="demo_partial.csv", options=options).job_id


# ---------------------------------------------------------------- 1. one job, two machines


def test_a_job_submitted_on_the_hub_runs_on_the_workers_of_both_machines(
    hosts: Hosts, hub: Hub, local, tmp_path: Path
) -> None:
    a, b = hosts.machines["host-a"], hosts.machines["host-b"]
    procs = started_workers(hub, (a, "a-worker"), (b, "b-worker"))
    try:
        from placectl.clients.workers import worker_info

        infos = {w: worker_info(hub.session, w) for w in ("a-worker", "b-worker")}
        assert {w: i.host for w, i in infos.items()} == {"a-worker": a.hostname, "b-worker": b.hostname}
        assert {w: i.pid for w, i in infos.items()} == {p.worker_id: p.pid for p in procs}  # type: ignore[attr-defined]
        before = served(hub.session, ["a-worker", "b-worker"])
        demo = tmp_path / "demo_partial.csv"
        demo.write_bytes(DEMO)
        t0 = time.monotonic()
        done = hosts.run(
            hosts.hub,
            [
                "-m",
                "placectl",
                "submit",
                str(demo),
                "--wait",
                "--json",
                *SUBMIT_FLAGS,
                "--client",
                "mh-one",
                *hub.common(hosts.hub),
            ],
            timeout_s=120,
        )
        wall_s = time.monotonic() - t0
        assert done.returncode in (0, 10), f"placectl submit exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
        outcome = json.loads(done.stdout)
        assert done.returncode == (0 if outcome["placed"] else 10), outcome  # exits with the job's outcome
        after = served(hub.session, ["a-worker", "b-worker"])
    finally:
        stop_workers(hub, procs)
    job_id = outcome["job_id"]
    show = gw.show_job(hub.session, job_id)
    # the CLI's "off" is 0, OPTIONS' None; the gateway fills in its wall-time limit (PLACE_GATEWAY_MAX_WALL_S, 86400 s)
    assert show.options == OPTIONS.model_copy(update={"smooth_s": 0.0, "max_wall_s": 86400.0}), show.options
    per_worker = {w: after[w] - before[w] for w in after}
    stats = job_stats(hub, job_id)
    print(
        f"hub submit --wait: {outcome['state']} in {wall_s:.2f} s (CLI start to exit); "
        f"requests served per worker {per_worker}; "
        f"hosts {[i.host for i in infos.values()]}; dispatcher {stats}"
    )
    assert outcome["state"] == show.job.state.value and show.job.state in (JobState.PLACED, JobState.NOT_PLACED)
    assert all(n > 0 for n in per_worker.values()), f"not both machines' workers served the job: {per_worker}"
    assert set(stats["by_worker"]) == {"a-worker", "b-worker"}, stats
    assert_same_as_local(hub.session, job_id, local)  # smooth 0 and None are the same switch: run_job of OPTIONS
    events = gw.job_events(hub.session, job_id).events
    assert_contiguous(events, local)
    assert {p["live_workers"] for p in progress_of(events)} == {2}


# ---------------------------------------------------------------- 2. a machine cut off mid-job


def test_a_machine_cut_off_mid_job_its_rollout_goes_to_the_other_and_it_rejoins(hosts: Hosts, hub: Hub, local) -> None:
    """a-cut (first by id: sample 0 of every iteration) is caught simulating after iteration 2 and
    host A's link is set down: no RST, so the router drops its session after its 2 s lease, its token
    goes, the learner re-queues its rollout on b-cut. The link comes back after the job: the same
    a-cut process reconnects and its token is seen again."""
    from placectl.clients.workers import worker_info

    a, b = hosts.machines["host-a"], hosts.machines["host-b"]
    procs = started_workers(hub, (a, "a-cut"), (b, "b-cut"))
    cut = False
    try:
        before = served(hub.session, ["a-cut", "b-cut"])
        t_submit = time.time()
        job_id = submit(hub, OPTIONS, "mh-cut")
        wait_iteration(hub.session, job_id, 2)
        catch_busy(hub.session, ["a-cut"], job_id)
        t_cut = time.time()
        hosts.set_link(a, up=False)
        cut = True
        at_cut = gw.show_job(hub.session, job_id).job
        state = wait_finished(hub.session, job_id, timeout_s=60)
        t_end = time.time()
        with contextlib.suppress(AssertionError):  # asserted below, with the figures printed first
            wait_until(lambda: hub.token_events("a-cut", "delete", t_cut), "a-cut's token gone", LEASE_MS / 1000 + 5)
        gone = hub.token_events("a-cut", "delete", t_cut)
        b_after = served(hub.session, ["b-cut"])["b-cut"]
        assert gone, f"a-cut's token was still up {time.time() - t_cut:.1f} s after its link was cut"
        time.sleep(0.5)  # a-cut's own end gives up on the old session too (the router's lease is also 2 s)
        t_up = time.time()
        hosts.set_link(a, up=True)
        cut = False
        try:
            wait_until(
                lambda: hub.token_events("a-cut", "put", t_up),
                "a-cut's token seen again after the link came up",
                REJOIN_TIMEOUT_S,
            )
        finally:
            back = hub.token_events("a-cut", "put", t_up)
            print(
                f"a-cut's token after the link came up: {[round(t - t_up, 3) for t in back]} s; "
                f"token events since the cut: {[(round(t - t_cut, 3), w, k) for t, w, k in hub.tokens if t >= t_cut]}"
            )
        info = worker_info(hub.session, "a-cut")
        a_after = info.served
        # and the learner uses it again: the same job once more, on both machines
        again = submit(hub, OPTIONS, "mh-cut")
        assert wait_finished(hub.session, again, timeout_s=60) in (JobState.PLACED, JobState.NOT_PLACED)
    finally:
        if cut:
            hosts.set_link(a, up=True)
        stop_workers(hub, procs)
    stats, stats_again = job_stats(hub, job_id), job_stats(hub, again)
    after_cut = [s for s in hub.stats() if s["job_id"] == job_id and s["at"] > t_cut]
    a_taken_after_cut = after_cut[-1]["by_worker"].get("a-cut", 0) - after_cut[0]["by_worker"].get("a-cut", 0)
    lost = a_after - before["a-cut"] - stats["by_worker"].get("a-cut", 0)  # simulated on A, answer never arrived
    events = gw.job_events(hub.session, job_id).events
    at = {e.data["iteration"]: e.at for e in events if e.kind == "progress"}
    cut_iteration = at_cut.iterations + 1  # the iteration a-cut was simulating
    recovered_s = (
        at[cut_iteration] - t_cut if cut_iteration in at else t_end - t_cut
    )  # the final rollout if past the last
    detect_s = gone[0] - t_cut if gone else None
    rejoin_s = back[0] - t_up
    print(
        f"host A cut while a-cut simulated iteration {cut_iteration} "
        f"(job {at_cut.state.value} at iteration {at_cut.iterations}); "
        f"token gone {detect_s:.2f} s after the cut; iteration {cut_iteration} done {recovered_s:.2f} s after the cut; "
        f"job {state.value}, wall {t_end - t_submit:.2f} s; "
        f"redispatched {stats['redispatched']}, timeouts {stats['timeouts']}, no_reply {stats['no_reply']}, "
        f"items per worker {stats['by_worker']}, {lost} rollout(s) simulated on host A whose answer never arrived; "
        f"a-cut back {rejoin_s:.2f} s after the link came up (pid {info.pid}); "
        f"the next job's items per worker {stats_again['by_worker']}"
    )
    assert at_cut.state is JobState.RUNNING and at_cut.iterations < local.result.iterations
    assert gone, "a-cut's token never went away after its link was cut"
    assert detect_s < LEASE_MS / 1000 + 1.5, (
        f"the cut was seen after {detect_s:.2f} s, not within the {LEASE_MS} ms lease"
    )
    assert recovered_s < REQUEST_TIMEOUT_S + 2.0, f"iteration {cut_iteration} took {recovered_s:.2f} s after the cut"
    assert stats["redispatched"] >= 1, f"nothing was re-dispatched: {stats}"
    assert stats["by_worker"].get("b-cut", 0) > 0 and b_after - before["b-cut"] > 0
    assert a_taken_after_cut == 0, f"results taken from a-cut after the cut: {after_cut}"
    assert info.pid == procs[0].pid and info.host == a.hostname, "the same a-cut process came back"
    assert set(stats_again["by_worker"]) == {"a-cut", "b-cut"}, f"the job after the rejoin: {stats_again}"
    assert_same_as_local(hub.session, again, local)
    assert state in (JobState.PLACED, JobState.NOT_PLACED)
    assert_same_as_local(hub.session, job_id, local)
    assert_contiguous(events, local)
    live = [p["live_workers"] for p in progress_of(events)]
    assert live[0] == 2 and live[-1] == 1, f"live workers per iteration: {live}"  # went on without host A


# ---------------------------------------------------------------- 3. a machine joins mid-job


def test_a_worker_started_on_another_machine_mid_job_takes_part_in_the_job(hosts: Hosts, hub: Hub) -> None:
    a, b = hosts.machines["host-a"], hosts.machines["host-b"]
    procs = started_workers(hub, (a, "a-solo"))
    try:
        t_submit = time.time()
        job_id = submit(hub, JOIN_OPTIONS, "mh-join")
        wait_iteration(hub.session, job_id, 1)
        t_start = time.time()
        newcomer = hub.worker(b, "b-newcomer")
        procs.append(newcomer)
        wait_for_line(newcomer, WORKER_READY, timeout_s=60)
        hosts.check_python(newcomer)
        wait_until(lambda: hub.token_events("b-newcomer", "put", t_start), "b-newcomer's token", 10)
        t_joined = hub.token_events("b-newcomer", "put", t_start)[0]
        at_join = gw.show_job(hub.session, job_id).job
        state = wait_finished(hub.session, job_id, timeout_s=120)
        t_end = time.time()
        newcomer_served = served(hub.session, ["b-newcomer"])["b-newcomer"]
    finally:
        stop_workers(hub, procs)
    reference = local_outcome(JOIN_OPTIONS)
    stats = job_stats(hub, job_id)
    events = gw.job_events(hub.session, job_id).events
    live = [p["live_workers"] for p in progress_of(events)]
    print(
        f"b-newcomer started at iteration >= 1, its token up {t_joined - t_start:.2f} s later (job at iteration "
        f"{at_join.iterations}, {at_join.state.value}); job {state.value}, wall {t_end - t_submit:.2f} s; "
        f"items per worker {stats['by_worker']}, redispatched {stats['redispatched']}; live workers per iteration "
        f"{live}"
    )
    assert at_join.state is JobState.RUNNING and at_join.iterations < reference.result.iterations, (
        f"the job was at iteration {at_join.iterations} ({at_join.state.value}) when b-newcomer joined: make "
        "JOIN_OPTIONS longer"
    )
    assert stats["by_worker"].get("b-newcomer", 0) > 0 and newcomer_served > 0, f"b-newcomer took no part: {stats}"
    assert live[0] == 1 and live[-1] == 2, f"live workers per iteration: {live}"
    assert state in FINISHED and state in (JobState.PLACED, JobState.NOT_PLACED)
    assert_same_as_local(hub.session, job_id, reference)
    assert_contiguous(events, reference)
