"""The learning loop: ask the optimiser, evaluate the samples, tell it the costs, report, stop.

Stops at the rollout budget, the iteration budget, a target (the first successful placement, or a cost
at or below ``target_cost``), the wall-time limit, or when ``should_stop()`` says so. After every
iteration a ``Progress`` goes to ``on_progress``. The evaluation is a callback, so the loop does not care
whether rollouts run in this process, in a pool, or on sim workers over Zenoh; the result depends only
on the inputs and the seed (the callback must return results in the order of the samples).

Limits: the rollout budget is never exceeded, the search stops before a generation that would not fit
in what is left of it (budget 300 with 10 samples per generation: 1 + 29 x 10 = 291 rollouts). A robust
search (robust.py) simulates each sample in ``worlds_per_sample`` worlds, and every one is a rollout:
``rollouts`` and the budget count them all (K per sample). The wall
time is the time spent in the iterations (rollouts, optimiser, the progress hook), summed over every
process that ran the search (``wall_s`` is part of the state); it is checked after each iteration, so a
run stops at most one iteration after its ``max_wall_s`` (then the result is time-dependent, unlike
every other stop).

The best sample's outcome is kept with its parameters (``best_placed``, ``best_reason``; in the process
that simulated it also ``best_result``, its SampleResult), so nothing is simulated again after the
search and ``rollouts`` is the number of rollouts made. Checkpoints hold the outcome, not the
SampleResult (run_state.py).

Resumable: :class:`LearnRun` is the loop's whole state (optimiser, random generator, counters, best,
history). ``learn()`` drives one; a job service drives it iteration by iteration, checkpoints it after
each (:meth:`LearnRun.to_bytes`: run_state.py's fields in checkpoint.py's framing) and, after a crash,
restores it in another process
(:meth:`LearnRun.from_bytes`) to continue exactly as if it had not stopped: the evaluation callback and
the hooks are arguments of the calls, never part of the state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from placectl.schemas.options import DEFAULTS
from placectl.search import race
from placectl.search.params import ParamLayout

Evaluate = Callable[[np.ndarray, np.ndarray], list]  # (weights, goals) -> [SampleResult]
now = time.monotonic  # the wall clock of max_wall_s (tests replace it)


@dataclass(frozen=True)
class LearnConfig:
    """The loop's options; the defaults are the user's (schemas/options.py DEFAULTS), a JobOptions makes one
    with search/job.py spec_from_options. ``popsize``: samples per iteration."""

    optimizer: str = DEFAULTS.optimizer
    max_iterations: int = DEFAULTS.iterations
    max_rollouts: int | None = DEFAULTS.budget
    stop_on_placed: bool = not DEFAULTS.keep_going
    target_cost: float | None = DEFAULTS.target_cost
    popsize: int = 10
    max_wall_s: float | None = DEFAULTS.max_wall_s  # wall time of the search [s]
    worlds_per_sample: int = DEFAULTS.worlds  # rollouts per evaluated sample (robust.py: K training worlds)
    recheck_best: bool = False  # robust search: the best so far evaluated again in every generation's worlds


@dataclass(frozen=True)
class Progress:
    iteration: int
    rollouts: int
    best_cost: float
    current_cost: float  # mean cost of this iteration's samples
    placed: bool  # any sample placed so far
    first_placed_rollout: int | None
    executed: int  # samples of this iteration that passed the pre-check
    sigma_norms: dict[str, float]


@dataclass(frozen=True)
class LearnResult:
    best_theta: np.ndarray
    best_cost: float
    placed: bool
    iterations: int
    rollouts: int
    first_placed_rollout: int | None
    stopped_because: str
    history: tuple[Progress, ...] = field(default_factory=tuple)
    best_placed: bool | None = None  # did the best sample place (None: a run checkpointed before this was kept)
    best_reason: str = ""  # the best sample's reason ('' when placed)
    best_result: object | None = None  # its SampleResult, if simulated in this process
    best_share: float | None = None  # the share of its worlds it placed in (None: not kept by the checkpoint)


class LearnRun:
    """The state of one search: everything ``learn()`` keeps between iterations (run_state.py writes it).

    ``start(evaluate)`` evaluates theta0 (iteration 0), ``stop_reason()`` says whether to stop (the
    loop's rules, in its order), ``step(evaluate)`` runs one iteration; both return the iteration's
    Progress, recorded in ``history`` before they return. ``result()`` is the LearnResult so far.
    """

    def __init__(
        self, layout: ParamLayout, theta0: np.ndarray, optimizer, config: LearnConfig, rng: np.random.Generator
    ) -> None:
        self.layout, self.config, self.optimizer, self.rng = layout, config, optimizer, rng
        self.theta0 = np.array(theta0, dtype=float)
        self.history: list[Progress] = []
        self.iteration = 0
        self.rollouts = 0
        self.best_theta = self.theta0.copy()
        self.best_cost = float("inf")
        self.best_placed: bool | None = None
        self.best_reason = ""
        self.best_share: float | None = None  # the best sample's placed share of its worlds (robust.py)
        self.best_result: object | None = None  # the best sample's SampleResult (not checkpointed)
        self.placed = False
        self.contender: np.ndarray | None = None  # robust search: the candidate to confirm next (race.py)
        self.first_placed: int | None = None
        self.stopped_because = ""
        self.wall_s = 0.0  # time spent in start() and step() so far, in every process that ran this search

    def _keep_best(self, theta: np.ndarray, result) -> None:
        """``theta`` (n_theta,) and its SampleResult are the best so far."""
        self.best_theta, self.best_cost, self.best_result = theta.copy(), float(result.cost), result
        self.best_placed, self.best_reason = bool(result.placed), str(getattr(result, "reason", ""))
        self.best_share = float(getattr(result, "placed_share", 1.0 if result.placed else 0.0))

    @property
    def started(self) -> bool:
        return bool(self.history)

    def _record(self, progress: Progress, on_progress: Callable[[Progress], None] | None, t0: float) -> Progress:
        """Keep the iteration's progress and its time since ``t0``, then call the hook (its time counts too)."""
        self.history.append(progress)
        self.wall_s += now() - t0
        if on_progress:
            t1 = now()
            on_progress(progress)
            self.wall_s += now() - t1
        return progress

    def start(
        self,
        evaluate: Evaluate | None = None,
        initial_results: list | None = None,
        on_progress: Callable[[Progress], None] | None = None,
    ) -> Progress:
        """Iteration 0: the fit's own rollout (``initial_results`` if already done, else evaluated)."""
        if self.started:
            raise RuntimeError("this LearnRun has already started")
        t0 = now()
        first = initial_results if initial_results is not None else evaluate(*self.layout.unflatten(self.theta0[None]))
        self.rollouts = self.worlds_per_sample
        self._keep_best(self.theta0, first[0])
        self.placed = bool(first[0].placed) and not self._recheck  # a recheck confirms it in the next worlds
        self.first_placed = self.rollouts if self.placed else None
        progress = Progress(
            0,
            self.rollouts,
            self.best_cost,
            self.best_cost,
            self.placed,
            self.first_placed,
            int(first[0].executed),
            self.optimizer.sigma_norms(),
        )
        return self._record(progress, on_progress, t0)

    @property
    def _recheck(self) -> bool:
        return self.config.recheck_best

    @property
    def worlds_per_sample(self) -> int:
        return int(self.config.worlds_per_sample)

    def generation_size(self) -> int:
        """How many rollouts the next iteration runs (the optimiser's samples per ask, times the worlds)."""
        size = getattr(self.optimizer, "samples_per_ask", None)
        if size is not None:
            extra = (1 + (self.contender is not None)) if self._recheck else 0  # race.py
            size = (int(size) + extra) * self.worlds_per_sample
        elif len(self.history) > 1:
            size = self.history[-1].rollouts - self.history[-2].rollouts
        return max(1, int(size or 1))

    def stop_reason(self, should_stop: Callable[[], bool] | None = None) -> str:
        """Why the search stops now ("" to go on): placed, target cost, iteration or rollout budget (the next
        generation would not fit), wall-time limit, request."""
        c = self.config
        if self.placed and c.stop_on_placed:
            return "placed"
        if c.target_cost is not None and self.best_cost <= c.target_cost:
            return "target cost reached"
        if self.iteration >= c.max_iterations:
            return "iteration budget"
        if c.max_rollouts is not None and self.rollouts + self.generation_size() > c.max_rollouts:
            return "rollout budget"
        if c.max_wall_s is not None and self.wall_s >= c.max_wall_s:
            return f"wall-time limit of {c.max_wall_s:g} s"
        if should_stop is not None and should_stop():
            return "stopped on request"
        return ""

    def step(self, evaluate: Evaluate, on_progress: Callable[[Progress], None] | None = None) -> Progress:
        """One iteration: ask, evaluate, tell, update the best.

        With ``recheck_best`` (a robust search) the best is chosen by race.py: the best so far evaluated
        again with every generation, a candidate that beats it there a contender, promoted only if it beats
        it again in the next generation's worlds; placed once the best places in worlds it was not chosen in."""
        if not self.started:
            raise RuntimeError("start() the LearnRun before step()")
        t0 = now()
        self.iteration += 1
        theta = self.optimizer.ask(self.rng)
        batch = race.asked(theta, self.best_theta, self.contender) if self._recheck else theta
        results = evaluate(*self.layout.unflatten(batch))
        evaluated = len(results)
        if self._recheck:
            results, settled = race.settle(theta, results, self.best_theta, self.contender)
            self._keep_best(settled.best_theta, settled.best_result)  # scored in this generation's worlds
            self.contender = settled.contender
            if settled.confirmed and not self.placed:
                self.placed, self.first_placed = True, self.rollouts + evaluated * self.worlds_per_sample
        costs = np.array([r.cost for r in results])
        self.optimizer.tell(theta, costs, np.stack([r.segment_costs for r in results]))
        if not self._recheck:
            self._update_best(theta, results, costs)
        self.rollouts += evaluated * self.worlds_per_sample
        progress = Progress(
            self.iteration,
            self.rollouts,
            self.best_cost,
            float(costs.mean()),
            self.placed,
            self.first_placed,
            int(sum(r.executed for r in results)),
            self.optimizer.sigma_norms(),
        )
        return self._record(progress, on_progress, t0)

    def _update_best(self, theta: np.ndarray, results: list, costs: np.ndarray) -> None:
        """The plain search's rule: the cheapest sample so far is the best, a first placement always is."""
        k = self.worlds_per_sample
        for i, r in enumerate(results):
            if r.placed and self.first_placed is None:
                self.first_placed = self.rollouts + (i + 1) * k
            if costs[i] < self.best_cost or (r.placed and not self.placed):
                self._keep_best(theta[i], r)
            self.placed = self.placed or bool(r.placed)

    def result(self, stopped_because: str | None = None) -> LearnResult:
        if stopped_because is not None:
            self.stopped_because = stopped_because
        return LearnResult(
            self.best_theta.copy(),
            self.best_cost,
            self.placed,
            self.iteration,
            self.rollouts,
            self.first_placed,
            self.stopped_because,
            tuple(self.history),
            self.best_placed,
            self.best_reason,
            self.best_result,
            self.best_share,
        )

    def run(
        self,
        evaluate: Evaluate,
        *,
        on_progress: Callable[[Progress], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
        initial_results: list | None = None,
    ) -> LearnResult:
        """Start (unless started, e.g. restored from a checkpoint) and step until a stop reason."""
        if not self.started:
            self.start(evaluate, initial_results, on_progress)
        while not (why := self.stop_reason(should_stop)):
            self.step(evaluate, on_progress)
        return self.result(why)

    def to_bytes(self, key: bytes | None = None) -> bytes:
        """The whole state as checkpoint bytes (run_state.py's fields, checkpoint.py's framing; signed with
        ``key`` if given)."""
        from placectl.search.checkpoint import dumps
        from placectl.search.run_state import run_to_doc

        return dumps({"run": run_to_doc(self)}, key)

    @classmethod
    def from_bytes(cls, data: bytes, key: bytes | None = None) -> LearnRun:
        """Restore a state saved by :meth:`to_bytes` (CheckpointError if it is not one)."""
        from placectl.search.checkpoint import loads
        from placectl.search.run_state import run_from_doc
        from placectl.search.state_fields import Fields

        doc = Fields(loads(data, key), "checkpoint")
        run = run_from_doc(doc.fields("run"))
        doc.done()
        return run


def learn(
    layout: ParamLayout,
    theta0: np.ndarray,
    optimizer,
    evaluate: Evaluate,
    config: LearnConfig,
    rng: np.random.Generator,
    *,
    on_progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    initial_results: list | None = None,
) -> LearnResult:
    """Run policy search from theta0 (the encoder's fit). ``initial_results``: the fit's own rollout,
    if already done; otherwise it is evaluated first (iteration 0: did the demonstration place?)."""
    run = LearnRun(layout, theta0, optimizer, config, rng)
    return run.run(evaluate, on_progress=on_progress, should_stop=should_stop, initial_results=initial_results)
