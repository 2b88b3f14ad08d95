"""CMA-ES in a checkpoint (placectl/search/cma_state.py): a restored strategy holds the same numbers as the one
saved, every one of them, and goes on with the same samples, with CSA (dimension < 300) and TPA (>= 300)
step-size control, for checkpoints after several iterations. Real cma, no Zenoh, no MuJoCo."""

from __future__ import annotations

import types

import numpy as np
import pytest

from placectl.search.cma_state import FIELDS, NOT_KEPT
from placectl.search.loop import LearnConfig, LearnRun
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout

IGNORED = ("timer", "logger", "_tell2_args", "sigma_vec._parameters", "sm._parameters")
"""Not compared: cma's wall clocks and logger, the last tell's arguments, lazily filled caches (NOT_KEPT)."""


def leaves(obj: object, path: str = "", out: dict | None = None, seen: set | None = None) -> dict:
    """Every number, string, None and array reachable from a cma object, by attribute path."""
    out = {} if out is None else out
    seen = set() if seen is None else seen
    if path.lstrip(".") in IGNORED or isinstance(obj, (type, types.FunctionType, types.MethodType)):
        return out
    if isinstance(obj, np.ndarray):
        out[path] = obj.copy()  # cma updates some in place
    elif obj is None or isinstance(obj, (bool, int, float, str, np.generic)):
        out[path] = obj
    elif isinstance(obj, (list, tuple)):
        out[path + "#len"] = len(obj)
        for i, x in enumerate(obj):
            leaves(x, f"{path}[{i}]", out, seen)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            leaves(v, f"{path}{{{k}}}", out, seen)
    elif type(obj).__module__.startswith("cma") and hasattr(obj, "__dict__"):
        if id(obj) not in seen:
            seen.add(id(obj))
            for k, v in vars(obj).items():
                leaves(v, f"{path}.{k}", out, seen)
    else:  # anything else (a range, numpy's eigh): compared by its text, without memory addresses
        text = repr(obj)
        out[path] = (type(obj).__name__, "" if " at 0x" in text else text)
    return out


def same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and np.array_equal(a, b, equal_nan=True)
        )
    return type(a) is type(b) and (a == b or (a != a and b != b))


def evaluate_on(layout: ParamLayout):
    target = np.random.default_rng(7).normal(0, 0.3, layout.size)

    class Result:
        def __init__(self, cost: float, seg: np.ndarray) -> None:
            self.cost, self.segment_costs, self.placed, self.executed = cost, seg, False, True

    def evaluate(weights: np.ndarray, goals: np.ndarray) -> list:
        theta = np.stack([layout.flatten(weights[i], goals[i]) for i in range(weights.shape[0])])
        cost = ((theta - target) ** 2).sum(axis=1)
        return [Result(float(c), np.full(layout.n_segments, c / layout.n_segments)) for c in cost]

    return evaluate


def new_run(layout: ParamLayout, popsize: int, subspace: str, iterations: int) -> LearnRun:
    theta0 = np.zeros(layout.size)
    config = LearnConfig(optimizer="cma", max_iterations=iterations, stop_on_placed=False, popsize=popsize)
    opt = make_optimizer("cma", layout, theta0, seed=4, popsize=popsize, subspace=subspace)
    return LearnRun(layout, theta0, opt, config, np.random.default_rng(4))


CASES = [  # (layout, popsize, subspace): CSA at dimension 12, 24 and 192, TPA at 384; selective mirrors below 6
    (ParamLayout(2, 2, 2), 5, "all"),
    (ParamLayout(2, 2, 2), 3, "all"),
    (ParamLayout(4, 6, 15), 4, "all"),
    (ParamLayout(2, 6, 15), 10, "all"),
    (ParamLayout(4, 6, 15), 8, "all"),
    (ParamLayout(4, 6, 15), 6, "goals"),
]


class Recorded:
    """The evaluation, keeping every sample it was asked for as one (B, size) array per call."""

    def __init__(self, evaluate) -> None:
        self.evaluate, self.asked = evaluate, []

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list:
        n = len(weights)
        self.asked.append(np.concatenate([weights.reshape(n, -1), goals.reshape(n, -1)], axis=1))
        return self.evaluate(weights, goals)


@pytest.mark.parametrize(("layout", "popsize", "subspace"), CASES)
def test_a_restored_cma_holds_every_number_and_asks_the_same_samples(
    layout: ParamLayout, popsize: int, subspace: str
) -> None:
    iterations = 9
    evaluate = Recorded(evaluate_on(layout))
    whole = new_run(layout, popsize, subspace, iterations)
    whole.start(evaluate)
    evaluate.asked.clear()
    states = [(whole.to_bytes(), leaves(whole.optimizer.es))]
    while not whole.stop_reason():
        whole.step(evaluate)
        states.append((whole.to_bytes(), leaves(whole.optimizer.es)))
    tpa = type(whole.optimizer.es.adapt_sigma).__name__
    assert tpa == ("CMAAdaptSigmaTPA" if whole.optimizer.es.N >= 300 else "CMAAdaptSigmaCSA")
    for k in (0, 1, 4, iterations - 1):
        data, saved = states[k]
        run = LearnRun.from_bytes(data)
        back = leaves(run.optimizer.es)
        assert back.keys() == saved.keys(), sorted(set(back) ^ set(saved))
        differ = [p for p in saved if not same(saved[p], back[p])]
        assert not differ, differ
        again = Recorded(evaluate.evaluate)
        while not run.stop_reason():
            run.step(again)
        assert len(again.asked) == iterations - k
        assert all(np.array_equal(a, b) for a, b in zip(again.asked, evaluate.asked[k:]))  # the same samples
        assert np.array_equal(run.optimizer.es.mean, whole.optimizer.es.mean) and run.history == whole.history


@pytest.mark.parametrize(("layout", "popsize", "subspace"), CASES)
def test_what_a_run_changes_is_kept_or_said_why_not(layout: ParamLayout, popsize: int, subspace: str) -> None:
    """Every attribute path a run changes is in FIELDS or NOT_KEPT (a new cma version that adds state fails here)."""
    run = new_run(layout, popsize, subspace, 5)
    fresh = leaves(run.optimizer.es)
    run.run(evaluate_on(layout))
    after = leaves(run.optimizer.es)
    kept = {f"{part}.{name}".lstrip(".") for part, names in FIELDS.items() for name in names} | {"sp.weights"}
    changed = {p for p in after if p not in fresh or not same(fresh[p], after[p])}
    roots = {p.lstrip(".").split("[")[0].split("{")[0].split("#")[0] for p in changed}
    assert roots <= kept | set(NOT_KEPT), sorted(roots - kept - set(NOT_KEPT))
    assert "sp.weights" in roots or popsize != 6  # the weights cma finalises again in its first tell
