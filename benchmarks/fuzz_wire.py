#!/usr/bin/env python
"""Wire fuzzing benchmark: --cases cases (default 10 000) per service, all of them over Zenoh.

The stack of tests/fuzz_stack.py: a place-router (admin space on, read only), a place-gateway (SQLite job
store in a temporary directory), a place-encoder and a place-sim-worker, each a process started as the
tests start them. The fuzzer (this process, one zenoh client session) discovers every key they serve and
the message type each takes (tests/fuzz_wire_client.py: the router's admin space, then a probe of each
key), replays the good scenarios of tests/fuzz_corpus.py as its corpus, then per service runs hypothesis
(generate phase only, no example database, @seed(--seed)) on each of the service's keys in turn, the
--cases split evenly between them: each example is one case of tests/fuzz_mutate.py (random bytes,
truncated, bit-flipped, field-mutated valid messages; a mutated rollout problem resealed under its own
digest half the time), sent as one query (timeout fuzz_wire_client.REPLY_TIMEOUT_S, 20 s). Every --batch
cases (default 100) and at the end: the service's process still runs and answers a good request.

Per service it reports: cases (by kind), the answers (ok, each wire error code), dropped (no reply in
20 s: a hang, since no placectl key drops a query by design), crashes (the process exited, or a good
request went unanswered after a batch), internal errors and malformed replies, and the median and max
reply time (query sent to reply received, this process's clock). Exit status 1 if any service had a
crash, a hang, an ``internal`` answer or a malformed reply; 0 otherwise.

    pip install -e '.[test]'          # hypothesis
    python benchmarks/fuzz_wire.py                          # 10 000 cases per service, a table
    python benchmarks/fuzz_wire.py --cases 500 --json       # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))

from bench_util import TerminatedError, on_sigterm  # noqa: E402
from fuzz_check import FAILURES, Tally  # noqa: E402
from fuzz_corpus import RESEAL  # noqa: E402
from fuzz_mutate import Case, cases  # noqa: E402
from fuzz_stack import fuzz_stack  # noqa: E402
from fuzz_wire_client import Served, Wire  # noqa: E402
from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402


class ServiceDownError(Exception):
    """The service's process exited or stopped answering good requests: no point in more cases."""


def fuzz_role(wire: Wire, role: str, n_cases: int, batch: int, seed_: int) -> Tally:
    tally = Tally(role)
    served = wire.of(role)

    def fuzz_key(target: Served, n: int) -> None:
        @seed(seed_)
        @settings(
            max_examples=n,
            deadline=None,
            database=None,
            phases=[Phase.generate],
            suppress_health_check=list(HealthCheck),
        )
        @given(case=cases(wire.corpus.examples(target.request_type or ""), RESEAL))
        def fuzz(case: Case) -> None:
            wire.send(target, case.payload, tally, case.kind, case.what)
            if tally.cases % batch == 0 and (why := wire.alive(role)):
                raise ServiceDownError(why)

        fuzz()

    try:
        for i, target in enumerate(served):  # each key its share (the last one the rest)
            fuzz_key(target, n_cases // len(served) + (n_cases % len(served) if i == len(served) - 1 else 0))
        if why := wire.alive(role):
            raise ServiceDownError(why)
    except ServiceDownError as down:
        tally.crashes += 1
        tally.failures.append(f"crash after {tally.cases} cases: {down}")
    return tally


def table(summaries: list[dict]) -> str:
    codes = sorted({code for s in summaries for code in s["answers"]})
    head = ["service", "keys", "cases", *codes, "crashes", "hangs", "median ms", "max ms"]
    rows = [head]
    for s in summaries:
        rows.append(
            [
                s["service"],
                str(s["keys"]),
                str(s["cases"]),
                *(str(s["answers"].get(code, 0)) for code in codes),
                str(s["crashes"]),
                str(s["hangs"]),
                f"{1000 * s['median_reply_s']:.2f}",
                f"{1000 * s['max_reply_s']:.1f}",
            ]
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=10_000, help="cases per service (default 10000)")
    parser.add_argument("--batch", type=int, default=100, help="check liveness every this many cases")
    parser.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    parser.add_argument("--roles", default="gateway,encoder,worker", help="services to fuzz, comma separated")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, on_sigterm)
    summaries = []
    started_s = time.monotonic()
    try:
        with (
            contextlib.redirect_stdout(sys.stderr),  # the process helpers print the services' stderr: not data
            tempfile.TemporaryDirectory(prefix="fuzz-wire-") as tmp,
            fuzz_stack(Path(tmp)) as stack,
        ):
            wire = Wire(stack.session, stack.procs)
            print(f"discovered {len(wire.served)} keys:", file=sys.stderr)
            for s in wire.served:
                print(f"  {s.role:8} {s.key:40} {s.request_type or '(any payload)'} -> {s.reply_type}", file=sys.stderr)
            for role in args.roles.split(","):
                role_started_s = time.monotonic()
                tally = fuzz_role(wire, role, args.cases, args.batch, args.seed)
                summary = tally.summary() | {"wall_s": round(time.monotonic() - role_started_s, 1)}
                summaries.append(summary)
                print(f"{role}: {summary['cases']} cases in {summary['wall_s']} s", file=sys.stderr)
    except TerminatedError as err:
        print(f"stopped by {err}", file=sys.stderr)
        return 2
    failed = [s for s in summaries if s["crashes"] or any(s["answers"].get(a, 0) for a in FAILURES)]
    print(table(summaries), file=sys.stderr)
    for s in failed:
        for line in s["failures"]:
            print(f"FAIL {s['service']}: {line}", file=sys.stderr)
    total_s = time.monotonic() - started_s
    print(
        f"{'FAIL' if failed else 'PASS'}: {len(failed)} of {len(summaries)} services failed ({total_s:.0f} s)",
        file=sys.stderr,
    )
    if args.json:
        print(
            json.dumps({"cases_per_service": args.cases, "seed": args.seed, "services": summaries, "wall_s": total_s})
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
