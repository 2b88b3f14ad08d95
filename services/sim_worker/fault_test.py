"""The sim worker's test-only fault switch, PLACE_WORKER_FAULT_TEST: kill or hang itself on chosen samples.

Off unless set (never set it in production). A rollout that crashes the worker's process or never ends
cannot be made on demand with a real scene, so the poison-sample tests (tests/test_poison_workers.py)
ask the worker to do it itself: ``kill@I/S`` SIGKILLs its own process when a request carrying sample S
of iteration I arrives (before simulating: no answer, the token goes with the session), ``hang@I/S``
blocks its one simulation thread forever (the process, its token and its info queryable stay up).
Several, comma separated: ``kill@2/1,hang@4/0``.
"""

from __future__ import annotations

import os
import re
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from placectl.schemas.rollout import RolloutRequest, SampleResultModel

ENV_NAME = "PLACE_WORKER_FAULT_TEST"
_FAULT = re.compile(r"(kill|hang)@(\d+)/(\d+)")

EvaluateFn = Callable[[RolloutRequest], list[SampleResultModel]]


@dataclass(frozen=True)
class Fault:
    """Do ``action`` on a request that carries sample ``sample`` of iteration ``iteration``."""

    action: Literal["kill", "hang"]
    iteration: int
    sample: int

    def hits(self, req: RolloutRequest) -> bool:
        return req.iteration == self.iteration and req.first_sample <= self.sample < req.first_sample + req.n_samples


def parse_faults(text: str | None) -> tuple[Fault, ...]:
    """The faults of a PLACE_WORKER_FAULT_TEST value (None or "": none); ValueError naming the valid form."""
    if not text:
        return ()
    faults = []
    for part in text.split(","):
        match = _FAULT.fullmatch(part.strip())
        if match is None:
            raise ValueError(
                f"{ENV_NAME} part {part.strip()!r}: expected kill@<iteration>/<sample> or hang@<iteration>/<sample>"
            )
        faults.append(Fault(match[1], int(match[2]), int(match[3])))  # type: ignore[arg-type]
    return tuple(faults)


def with_faults(evaluate: EvaluateFn, faults: tuple[Fault, ...]) -> EvaluateFn:
    """``evaluate`` itself without faults; else one that first does the fault a request hits."""
    if not faults:
        return evaluate

    def faulty(req: RolloutRequest) -> list[SampleResultModel]:
        for fault in faults:
            if fault.hits(req):
                if fault.action == "kill":
                    os.kill(os.getpid(), signal.SIGKILL)
                threading.Event().wait()  # hang: never set
        return evaluate(req)

    return faulty
