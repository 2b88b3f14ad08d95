"""Load: 50 jobs submitted at once by 5 clients on a stack of real processes (tests/load_driver.py).

One router (127.0.0.1, a free port, multicast off), a gateway on a fresh SQLite file, an encoder, 2 sim
workers and 3 learners (so 3 jobs run at a time and share the workers). 5 client threads, each with its
own zenoh session and client id, start together and submit 10 jobs each: small thesis jobs (1 + 3
iterations x 2 rollouts), 5 seeds across the clients, every other job with a client key. While they run,
every keyed job is submitted again (it must re-attach). Then, from the gateway's listing, each job's
events and result:

- none lost, none duplicated: the gateway lists exactly the 50 acknowledged jobs; every one ended placed
  or not placed; each was claimed once, never requeued, finished once (one finish event, claims 1);
  the resubmissions re-attached (same id, created False) and the count stayed 50;
- determinism under load: jobs with equal options have identical result documents, and each group's
  is ``run_job``'s of the same options in this process, bit for bit (test_job_faults.assert_same_as_local);
- fair sharing, concretely: the gateway hands out the oldest queued job, so the claims follow the queue
  order exactly (no job is claimed after a job submitted later, none waits while later ones finish);
  each job's wait for a learner is at most (unfinished jobs ahead / learners + 1) x (the longest run +
  poll + 5 s), i.e. learners never idle while jobs wait; every learner ran jobs; both workers served
  rollouts, neither less than a fifth of them;
- the gateway's memory: VmRSS sampled every 0.25 s before, during and after; below 400 MB, grown < 100 MB.

Printed: jobs per minute, p50 / p95 / max of submission -> claim / first progress / finish, the RSS
figures, the workers' shares. Timings are only printed (beyond sanity bounds), never asserted.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from load_driver import (
    Analysis,
    JobRecord,
    Sampler,
    Submission,
    analyse,
    collect,
    comparable,
    fmt_stats,
    listing,
    resubmit_keyed,
    run_clients,
    running_stack,
    served,
    wait_ready,
    wait_terminal,
)
from test_job_faults import assert_same_as_local, local_outcome
from zenoh_helpers import stderr_text

from placectl.schemas.jobs import JobOptions, JobState
from placectl.transport.config import connect_session

CLIENTS = [f"load-c{i}" for i in range(1, 6)]
JOBS_PER_CLIENT = 10
LEARNERS, WORKERS = 3, 2
POLL_S = 0.2
FINISH_TIMEOUT_S = 180.0
RSS_LIMIT_MB, RSS_GROWTH_MB = 400.0, 100.0
MIN_WORKER_SHARE = 0.2


@dataclass
class Load:
    submissions: list[Submission]
    errors: list[str]
    resubmitted: list[tuple[Submission, str, bool]]
    listed: dict[str, list]
    listed_after: dict[str, list]
    records: list[JobRecord]
    analysis: Analysis
    served: dict[str, int]
    rss_mb: dict[str, float]  # the gateway: before, peak, after
    elapsed_s: float
    learners: list[str]
    logs: dict[str, str]  # each process's stderr up to the end of the load
    session: object


@pytest.fixture(scope="module")
def load(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Load]:
    db = tmp_path_factory.mktemp("load") / "jobs.sqlite3"
    with running_stack(zenoh_config_file, db, learners=LEARNERS, workers=WORKERS, poll_s=POLL_S) as stack:
        session = connect_session([stack.endpoint], config_path=stack.config)
        try:
            wait_ready(session, stack)
            before = served(session, stack.workers)
            with Sampler(stack.pids(), interval_s=0.25) as sampler:
                rss_before = sampler.series("gateway")[0] / 1024
                t0 = time.monotonic()
                run = run_clients(stack.endpoint, stack.config, CLIENTS, JOBS_PER_CLIENT)
                resubmitted = resubmit_keyed(session, run.submissions)  # while the jobs run
                listed = wait_terminal(session, CLIENTS, len(run.submissions), FINISH_TIMEOUT_S)
                elapsed = time.monotonic() - t0
                after = served(session, stack.workers)
                records = collect(session, listed)
                listed_after = listing(session, CLIENTS)
            logs = {name: stderr_text(proc) for name, proc in stack.procs.items()}
            gateway_rss = sampler.series("gateway")
            load = Load(
                run.submissions,
                run.errors,
                resubmitted,
                listed,
                listed_after,
                records,
                analyse(records, run.submissions, LEARNERS, POLL_S),
                {w: after[w] - before[w] for w in stack.workers},
                {"before": rss_before, "peak": max(gateway_rss) / 1024, "after": gateway_rss[-1] / 1024},
                elapsed,
                stack.learners,
                logs,
                session,
            )
            print_figures(load, sampler)
            yield load
        finally:
            session.close()
    assert all(code == 0 for code in stack.exit_codes.values()), (
        f"not every process exited 0 on SIGTERM: {stack.exit_codes}"
    )


def print_figures(load: Load, sampler: Sampler) -> None:
    f = load.analysis.figures
    print(
        f"\n{f['jobs']} jobs from {len(CLIENTS)} clients, {LEARNERS} learners, {WORKERS} workers: all ended in "
        f"{load.elapsed_s:.1f} s (first submission -> last finish {f['span_s']:.1f} s): {f['jobs_per_min']:.1f} "
        f"jobs/min; {f['states']}"
    )
    print(f"submission -> claim:          {fmt_stats(f['submit_to_claim_s'])}")
    print(f"submission -> first progress: {fmt_stats(f['submit_to_first_progress_s'])}")
    print(f"submission -> finish:         {fmt_stats(f['submit_to_finish_s'])}")
    print(f"claim -> finish (a job's run): {fmt_stats(f['run_s'])}")
    print(
        f"learners' idle gaps while jobs waited: {fmt_stats(f['learner_idle_gap_s'])}; jobs per learner "
        f"{f['jobs_per_learner']}"
    )
    print(
        f"queue order: {f['client_switches_in_queue']} switches of client in {f['jobs']} jobs (the submissions "
        "interleaved)"
    )
    print(f"mean wait per client: { {c: round(v['mean'], 2) for c, v in f['per_client_wait_s'].items()} }")
    total = sum(load.served.values())
    print(
        f"rollout requests served: {load.served} "
        f"({', '.join(f'{w} {n / max(total, 1):.0%}' for w, n in load.served.items())})"
    )
    r = load.rss_mb
    print(
        f"gateway VmRSS: before {r['before']:.1f} MB, peak {r['peak']:.1f} MB, after {r['after']:.1f} MB "
        f"(growth {r['after'] - r['before']:+.1f} MB, {len(sampler.series('gateway'))} samples); gateway fds "
        f"{max(sampler.fds())} at most"
    )
    for name, v in sampler.figures().items():
        print(f"  {name:8s} RSS start {v['start_mb']:7.1f} MB  peak {v['peak_mb']:7.1f} MB  end {v['end_mb']:7.1f} MB")
    print(f"submission errors: {load.errors or 'none'}; invariant problems: {load.analysis.problems or 'none'}")


@pytest.mark.zenoh
def test_fifty_jobs_from_five_clients_all_end_none_lost(load: Load) -> None:
    assert not load.errors, load.errors
    assert len(load.submissions) == len(CLIENTS) * JOBS_PER_CLIENT and all(s.created for s in load.submissions)
    submitted = {s.job_id for s in load.submissions}
    assert len(submitted) == len(CLIENTS) * JOBS_PER_CLIENT
    for client in CLIENTS:
        listed = [j.job_id for j in load.listed[client]]
        assert len(listed) == len(set(listed)) == JOBS_PER_CLIENT, (client, listed)
        assert set(listed) == {s.job_id for s in load.submissions if s.client == client}
    states = {r.state for r in load.records}
    assert states <= {JobState.PLACED, JobState.NOT_PLACED}, [
        (r.job_id, r.state) for r in load.records if r.state not in states
    ]
    assert load.analysis.figures["lost"] == load.analysis.figures["unacknowledged"] == 0
    assert load.analysis.figures["client_switches_in_queue"] >= 2 * len(CLIENTS), (
        "the clients submitted at the same time"
    )


@pytest.mark.zenoh
def test_no_process_logged_an_error_under_load(load: Load) -> None:
    for name, log in load.logs.items():
        assert "Traceback" not in log and "failed" not in log and "cannot" not in log, f"--- {name}:\n{log}"


@pytest.mark.zenoh
def test_each_job_was_claimed_once_and_finished_once(load: Load) -> None:
    for r in load.records:
        kinds = [e.kind for e in r.events]
        assert kinds.count("claimed") == 1 and "requeued" not in kinds and r.claims == 1, (r.job_id, kinds)
        finished = [e.data for e in r.events if e.kind == "finished"]
        assert len(finished) == 1 and finished[0]["claims"] == 1 and finished[0]["learner_id"] == r.holder
        assert {e.data["learner_id"] for e in r.events if e.kind == "progress"} == {r.holder}
        assert [e.seq for e in r.events] == list(range(len(r.events)))
    assert load.analysis.figures["duplicated"] == 0


@pytest.mark.zenoh
def test_keyed_resubmissions_under_load_reattach(load: Load) -> None:
    keyed = [s for s in load.submissions if s.key is not None]
    assert len(keyed) == len(CLIENTS) * JOBS_PER_CLIENT // 2 and len(load.resubmitted) == len(keyed)
    for sub, job_id, created in load.resubmitted:
        assert (job_id, created) == (sub.job_id, False), (sub, job_id, created)
    flat = [j.job_id for js in load.listed_after.values() for j in js]
    assert len(flat) == len(set(flat)) == len(CLIENTS) * JOBS_PER_CLIENT


@pytest.mark.zenoh
def test_equal_options_give_identical_results_equal_to_run_job(load: Load) -> None:
    assert load.analysis.figures["result_mismatches"] == 0, load.analysis.problems
    groups: dict[str, list[JobRecord]] = {}
    for r in load.records:
        groups.setdefault(r.options_json, []).append(r)
    assert len(groups) == 5 and all(len(rs) == JOBS_PER_CLIENT for rs in groups.values())
    for opts, rs in groups.items():
        assert all(comparable(r.doc) == comparable(rs[0].doc) for r in rs)
        assert len({r.holder for r in rs}) > 1  # and they ran on different learners
        assert_same_as_local(load.session, rs[0].job_id, local_outcome(JobOptions.model_validate_json(opts)))
    assert {r.state for r in load.records} == {JobState.PLACED, JobState.NOT_PLACED}  # seed 7 places, the others do not


@pytest.mark.zenoh
def test_the_learners_take_jobs_in_submission_order_and_never_idle_while_jobs_wait(load: Load) -> None:
    f = load.analysis.figures
    assert f["fifo_violations"] == 0 and f["overtaken"] == 0, load.analysis.problems
    assert f["wait_over_bound"] == 0, load.analysis.problems
    assert f["learner_idle_gap_s"]["n"] > 0 and f["learner_idle_gap_s"]["max"] <= POLL_S + 5.0
    assert sorted(f["jobs_per_learner"]) == sorted(load.learners), f["jobs_per_learner"]  # every learner ran jobs
    # sanity only: a small job of 8 rollouts on a shared 2-core machine
    assert f["run_s"]["max"] < 60 and f["submit_to_first_progress_s"]["n"] == len(load.records)


@pytest.mark.zenoh
def test_both_workers_served_a_fair_share_of_the_rollouts(load: Load) -> None:
    total = sum(load.served.values())
    rollouts = sum(r.doc["summary"]["rollouts"] for r in load.records)  # every sample (no rollout after the search)
    assert total >= len(load.records) * 4  # at least the requests of iteration 0 and the 3 pairs
    assert total <= rollouts  # one request holds one or two samples
    assert min(load.served.values()) >= MIN_WORKER_SHARE * total, load.served


@pytest.mark.zenoh
def test_the_gateway_s_memory_stays_bounded(load: Load) -> None:
    r = load.rss_mb
    assert r["peak"] < RSS_LIMIT_MB and r["after"] - r["before"] < RSS_GROWTH_MB, r
