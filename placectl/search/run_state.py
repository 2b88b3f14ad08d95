"""A LearnRun (loop.py) in a checkpoint, field by field: what ``learn()`` keeps between iterations.

``{"layout", "config", "theta0", "rng", "optimizer", "history", counters and the best so far}``: the
ParamLayout's three sizes, every LearnConfig field, the numpy Generator's PCG64 state (its two 128-bit
integers as 16 little-endian bytes each, ``has_uint32`` and ``uinteger``), the optimiser
(optimizer_state.py), every Progress of the history, and the run's own numbers. The best sample's
SampleResult is not kept (its outcome is: ``best_placed``, ``best_reason``, ``best_share``), so a
restored run's ``best_result`` is None until it finds a better one.
"""

from __future__ import annotations

import numpy as np

from placectl.errors import PlaceError
from placectl.search.checkpoint import CheckpointError
from placectl.search.loop import LearnConfig, LearnRun, Progress
from placectl.search.optimizer_state import optimizer_from_doc, optimizer_to_doc
from placectl.search.optimizers import OPTIMIZERS
from placectl.search.params import ParamLayout
from placectl.search.state_fields import Fields, pack_array, pack_u128

MAX_LAYOUT = 10_000
PROGRESS_INTS = ("iteration", "rollouts", "executed")
PROGRESS_FLOATS = ("best_cost", "current_cost")
SIGMA_NORMS = ("weights", "goals")
CONFIG_FIELDS = {
    "optimizer": "str",
    "max_iterations": "int",
    "max_rollouts": "int?",
    "stop_on_placed": "bool",
    "target_cost": "float?",
    "popsize": "int",
    "max_wall_s": "float?",
    "worlds_per_sample": "int",
    "recheck_best": "bool",
}


def run_to_doc(run: LearnRun) -> dict:
    lay, st = run.layout, run.rng.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise TypeError(f"a checkpoint keeps a PCG64 generator, not {st['bit_generator']}")
    return {
        "layout": {"n_segments": lay.n_segments, "n_dof": lay.n_dof, "n_basis": lay.n_basis},
        "config": {name: _plain(getattr(run.config, name), kind) for name, kind in CONFIG_FIELDS.items()},
        "theta0": pack_array(run.theta0),
        "rng": {
            "state": pack_u128(st["state"]["state"]),
            "inc": pack_u128(st["state"]["inc"]),
            "has_uint32": int(st["has_uint32"]),
            "uinteger": int(st["uinteger"]),
        },
        "optimizer": optimizer_to_doc(run.optimizer),
        "history": [_progress_to_doc(p) for p in run.history],
        "iteration": int(run.iteration),
        "rollouts": int(run.rollouts),
        "best_theta": pack_array(run.best_theta),
        "best_cost": float(run.best_cost),
        "best_placed": None if run.best_placed is None else bool(run.best_placed),
        "best_reason": str(run.best_reason),
        "best_share": None if run.best_share is None else float(run.best_share),
        "placed": bool(run.placed),
        "contender": None if run.contender is None else pack_array(run.contender),
        "first_placed": None if run.first_placed is None else int(run.first_placed),
        "stopped_because": str(run.stopped_because),
        "wall_s": float(run.wall_s),
    }


def _plain(value: object, kind: str) -> object:
    if value is None and kind.endswith("?"):
        return None
    return {"str": str, "int": int, "float": float, "bool": bool}[kind.rstrip("?")](value)


def run_from_doc(f: Fields) -> LearnRun:
    """The LearnRun of :func:`run_to_doc`; CheckpointError for any field it cannot use."""
    try:
        return _run_from_doc(f)
    except CheckpointError:
        raise
    except (ValueError, TypeError, ArithmeticError, PlaceError) as err:  # a value the constructors refuse
        raise CheckpointError(f"checkpoint field {f.where} cannot be used: {type(err).__name__}: {err}") from None


def _run_from_doc(f: Fields) -> LearnRun:
    layout = _layout(f.fields("layout"))
    d = layout.size
    config = _config(f.fields("config"))
    theta0 = f.array("theta0", shape=(d,))
    run = LearnRun(layout, theta0, optimizer_from_doc(f.fields("optimizer"), layout), config, _rng(f.fields("rng")))
    run.history = [_progress(Fields(p, f"{f.path('history')}[{i}]")) for i, p in enumerate(f.list("history"))]
    run.iteration, run.rollouts = f.int("iteration"), f.int("rollouts")
    run.best_theta, run.best_cost = f.array("best_theta", shape=(d,)), f.float("best_cost")
    run.best_placed, run.best_reason = f.bool("best_placed", optional=True), f.str("best_reason")
    run.best_share, run.placed = f.float("best_share", optional=True), f.bool("placed")
    run.contender = f.array("contender", shape=(d,), optional=True)
    run.first_placed, run.stopped_because = f.int("first_placed", optional=True), f.str("stopped_because")
    run.wall_s = f.float("wall_s")
    f.done()
    return run


def _layout(f: Fields) -> ParamLayout:
    sizes = [f.int(name) for name in ("n_segments", "n_dof", "n_basis")]
    f.done()
    if not all(1 <= n <= MAX_LAYOUT for n in sizes):
        raise CheckpointError(f"checkpoint field {f.where} has sizes {sizes}; each must be 1 to {MAX_LAYOUT}")
    return ParamLayout(*sizes)


def _config(f: Fields) -> LearnConfig:
    values = {}
    for name, kind in CONFIG_FIELDS.items():
        if kind == "str":
            values[name] = f.str(name, OPTIMIZERS)
        else:
            values[name] = getattr(f, kind.rstrip("?"))(name, optional=kind.endswith("?"))
    f.done()
    return LearnConfig(**values)


def _rng(f: Fields) -> np.random.Generator:
    state = {
        "bit_generator": "PCG64",
        "state": {
            "state": int.from_bytes(f.bytes("state", 16), "little"),
            "inc": int.from_bytes(f.bytes("inc", 16), "little"),
        },
        "has_uint32": f.int("has_uint32"),
        "uinteger": f.int("uinteger"),
    }
    f.done()
    if state["has_uint32"] not in (0, 1) or not 0 <= state["uinteger"] < 2**32:
        raise CheckpointError(f"checkpoint field {f.where} has has_uint32 or uinteger out of range (0/1, 0 to 2**32-1)")
    bits = np.random.PCG64()
    bits.state = state
    return np.random.Generator(bits)


def _progress_to_doc(p: Progress) -> dict:
    return {
        **{name: int(getattr(p, name)) for name in PROGRESS_INTS},
        **{name: float(getattr(p, name)) for name in PROGRESS_FLOATS},
        "placed": bool(p.placed),
        "first_placed_rollout": None if p.first_placed_rollout is None else int(p.first_placed_rollout),
        "sigma_norms": {name: float(p.sigma_norms[name]) for name in SIGMA_NORMS},
    }


def _progress(f: Fields) -> Progress:
    norms = f.fields("sigma_norms")
    sigma_norms = {name: norms.float(name) for name in SIGMA_NORMS}
    norms.done()
    p = Progress(
        iteration=f.int("iteration"),
        rollouts=f.int("rollouts"),
        best_cost=f.float("best_cost"),
        current_cost=f.float("current_cost"),
        placed=f.bool("placed"),
        first_placed_rollout=f.int("first_placed_rollout", optional=True),
        executed=f.int("executed"),
        sigma_norms=sigma_norms,
    )
    f.done()
    return p
