"""Each optimiser of optimizers.py in a checkpoint, field by field (CMA-ES: cma_state.py).

``{"kind": "thesis" | "pgpe" | "cma", ...}``: the thesis's PGPE as its configuration, the number of
pairs and every block's PgpeState (mu, sigma, sigma_init (block,), best, baseline) with the block's
last perturbations (n, block); ClipUp PGPE as theta_0, its mask and scale, z, sigma, the velocity and
the last perturbations (pairs, d) and its settings. Reading makes the optimiser with its constructor
(the blocks follow from the run's ParamLayout) and sets the state, checking every array's shape.
"""

from __future__ import annotations

import numpy as np

from placectl.search.checkpoint import CheckpointError
from placectl.search.cma_state import cma_from_doc, cma_to_doc
from placectl.search.optimizers import ClipUp, ClipUpState, CmaEs, ModernPgpe, ThesisPgpe
from placectl.search.params import ParamLayout
from placectl.search.pgpe_thesis import SIGMA_GUARDS, PgpeConfig, PgpeState
from placectl.search.state_fields import Fields, pack_array, unpack_array

KINDS = ("thesis", "pgpe", "cma")


def optimizer_to_doc(opt) -> dict:
    if isinstance(opt, ThesisPgpe):
        return {"kind": "thesis", **_thesis_to_doc(opt)}
    if isinstance(opt, ModernPgpe):
        return {"kind": "pgpe", **_pgpe_to_doc(opt)}
    if isinstance(opt, CmaEs):
        return {"kind": "cma", **cma_to_doc(opt)}
    raise TypeError(f"no checkpoint form for an optimiser of type {type(opt).__name__}")


def optimizer_from_doc(f: Fields, layout: ParamLayout):
    kind = f.str("kind", KINDS)
    return {"thesis": _thesis_from_doc, "pgpe": _pgpe_from_doc, "cma": cma_from_doc}[kind](f, layout)


def _thesis_to_doc(opt: ThesisPgpe) -> dict:
    c = opt.config
    return {
        "symmetric": bool(opt.symmetric),
        "n": int(opt.n),
        "config": {"alpha_mu": float(c.alpha_mu), "alpha_sigma": float(c.alpha_sigma), "sigma_guard": c.sigma_guard},
        "states": [
            {
                "mu": pack_array(st.mu),
                "sigma": pack_array(st.sigma),
                "sigma_init": pack_array(st.sigma_init),
                "best": float(st.best),
                "baseline": float(st.baseline),
            }
            for st in opt.states
        ],
        "eps": [pack_array(e) for e in opt._eps],
    }


def _thesis_from_doc(f: Fields, layout: ParamLayout) -> ThesisPgpe:
    symmetric, n = f.bool("symmetric"), f.int("n")
    c = f.fields("config")
    config = PgpeConfig(c.float("alpha_mu"), c.float("alpha_sigma"), c.str("sigma_guard", SIGMA_GUARDS))
    c.done()
    if not 1 <= n <= 10_000:
        raise _error(f.path("n"), f"{n} samples", "1 to 10000")
    opt = ThesisPgpe(
        layout,
        np.zeros(layout.size),
        symmetric=symmetric,
        config=config,
        samples_per_iteration=2 * n if symmetric else n,
    )
    sizes = [sl.stop - sl.start for sl, _, _ in opt.blocks]
    states, eps = f.list("states"), f.list("eps")
    if len(states) != len(sizes) or len(eps) not in (0, len(sizes)):
        raise _error(f.path("states"), f"{len(states)} states and {len(eps)} perturbations", f"{len(sizes)} of each")
    opt.states = []
    for i, (raw, size) in enumerate(zip(states, sizes)):
        s = Fields(raw, f"{f.path('states')}[{i}]")
        arrays = [s.array(name, shape=(size,)) for name in ("mu", "sigma", "sigma_init")]
        opt.states.append(PgpeState(*arrays, best=s.float("best"), baseline=s.float("baseline")))
        s.done()
    opt._eps = [
        unpack_array(e, f"{f.path('eps')}[{i}]", "float64", (opt.n, size))
        for i, (e, size) in enumerate(zip(eps, sizes))
    ]
    f.done()
    return opt


def _pgpe_to_doc(opt: ModernPgpe) -> dict:
    return {
        "theta0": pack_array(opt.theta0),
        "active": pack_array(opt.active, "bool"),
        "scale": pack_array(opt.scale),
        "z": pack_array(opt.z),
        "sigma": pack_array(opt.sigma),
        "velocity": pack_array(opt.clipup.velocity),
        "eps": pack_array(opt._eps),
        "pairs": int(opt.pairs),
        "max_speed": float(opt.max_speed),
        "step": float(opt.step),
        "momentum": float(opt.momentum),
        "sigma_lr": float(opt.sigma_lr),
        "sigma_max_change": float(opt.sigma_max_change),
    }


def _pgpe_from_doc(f: Fields, layout: ParamLayout) -> ModernPgpe:
    d = layout.size
    pairs = f.int("pairs")
    if not 1 <= pairs <= 10_000:
        raise _error(f.path("pairs"), f"{pairs} pairs", "1 to 10000")
    clipup = ClipUp(f.float("max_speed"), f.float("momentum"), f.float("sigma_lr"), f.float("sigma_max_change"))
    theta0, active, scale = f.array("theta0", shape=(d,)), f.array("active", "bool", (d,)), f.array("scale", shape=(d,))
    opt = ModernPgpe(layout, theta0, popsize=2 * pairs, clipup=clipup, active=active, scale=scale)
    opt.scale, opt.step = scale, f.float("step")
    opt.z, opt.sigma = f.array("z", shape=(d,)), f.array("sigma", shape=(d,))
    opt.clipup = ClipUpState(f.array("velocity", shape=(d,)))
    opt._eps = f.array("eps", shape=(pairs, d))
    f.done()
    return opt


def _error(where: str, got: str, expected: str) -> CheckpointError:
    return CheckpointError(f"checkpoint field {where} holds {got}; expected {expected}")
