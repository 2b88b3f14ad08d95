"""CMA-ES (optimizers.CmaEs) in a checkpoint: its numbers only, never a ``cma`` object.

Writing takes the named numeric attributes of the ``cma.CMAEvolutionStrategy`` (:data:`FIELDS`, per
part of it: the strategy itself, its fitness record, best solution, step-size adaptation, sampler,
stagnation record, solution archives and the recombination weights, which cma finalises again in its
first tell). Reading makes a *fresh* CmaEs with the same construction
numbers (dimension from the mask, popsize, seed, sigma0: typed numbers, so cma's option strings are our
code's own) and overwrites those attributes, then lets cma recompute what it derives from them
(``_updateBDfromSM``: C, B, D and the diagonal dC as views of the sampler's). Found by reading cma 4.6's
source and checked by tests/test_checkpoint_cma.py: every numeric attribute a run changes is in
:data:`FIELDS` or in :data:`NOT_KEPT` (with the reason), and a restored run continues bit for bit, with
CSA (dimension below 300) and TPA (300 and more) step-size control.

A value is a two-element list ``[tag, payload]``: the tag one of :data:`TAGS` (Python and numpy
scalars, None, an array, a list of values, a range: cma keeps which injected samples are mirrors as
one), so a scalar keeps its exact type (cma's ``sigma`` starts a float and becomes a numpy float64).
Arrays are float64 except :data:`INT_ARRAYS`; vectors and matrices of the search's dimension have their
shape checked (:data:`VECTORS`, :data:`MATRICES`). A matrix in Fortran order (the sampler's B, as
``eigh`` returns it) is written transposed under the tag "farray" and read back in Fortran order: the
memory layout changes how BLAS rounds a product, so a C-ordered copy would go on with other numbers
after an iteration or two.
"""

from __future__ import annotations

import numpy as np

from placectl.search.checkpoint import CheckpointError
from placectl.search.state_fields import Fields, pack_array, unpack_array

FIELDS: dict[str, tuple[str, ...]] = {
    "": (
        "mean",
        "mean_old",
        "mean_old_old",
        "mean_after_tell",
        "sigma",
        "_sigma_old",
        "_sigma_rescaled_by",
        "pc",
        "pc2",
        "pc_neg",
        "countiter",
        "countevals",
        "count_eigen",
        "itereigenupdated",
        "_flgtelldone",
        "_is_independent_sample",
        "_isotropic_mean_shift",
        "_isotropic_mean_shift_iteration",
        "ary",
        "pop",
        "pop_sorted",
        "pop_injection_directions",
        "pop_injection_solutions",
        "hsiglist",
        "evaluations_per_f_value",
        "noiseS",
        "number_of_injections",
        "number_of_injections_delivered",
        "number_of_solutions_asked",
        "_mirrormethod1_done",
        "_indices_of_selective_mirrors",  # a range
    ),
    "fit": (
        "bndpen",
        "fit",
        "fit_plus_pen",
        "flatfit_iterations",
        "fvals",
        "hist",
        "histbest",
        "histmedian",
        "idx",
        "median",
        "median0",
        "median_got_worse",
        "median_min",
        "median_previous",
    ),
    "best": ("compared", "evals", "evalsall", "f", "x", "x_geno"),
    "best.last": ("f", "x"),
    "adapt_sigma": (  # CMAAdaptSigmaCSA's and CMAAdaptSigmaTPA's state, whichever the dimension chose
        "_last_multiplier",
        "_last_z",
        "_ps_updated_iteration",
        "cs",
        "damps",
        "delta",
        "is_initialized",
        "initialized",
        "is_initialized_base",
        "ps",
        "s",
    ),
    "sm": (
        "C",
        "B",
        "D",
        "count_eigen",
        "count_tell",
        "last_update",
        "_inverse_root_C",
        "_corr_condition",
        "_corr_condition_count_eigen",
        "_beta_diagonal_acceleration",
    ),
    "_stoptolxstagnation": ("count", "count_x", "x"),
    "sent_solutions": ("last_iteration", "last_solution_index"),
    "archive": ("last_iteration", "last_solution_index"),
    "_injected_solutions_archive": ("last_iteration",),
    "more_to_write": ("_lenhist",),
    "_round_integer_variables": ("count",),
    "sp.weights": ("_c1", "_cmu", "finalized", "mu", "mueff"),
}
"""Per part of the strategy (a dotted attribute path from it; "" the strategy), the attributes kept."""

NOT_KEPT = {
    "C": "derived: the sampler's C (_updateBDfromSM)",
    "B": "derived: the sampler's B",
    "D": "derived: the sampler's D",
    "dC": "derived: the diagonal of C",
    "timer": "wall-clock time of cma's own logger",
    "logger": "cma's data logger (verbose -9: writes nothing)",
    "_tell2_args": "the arguments of the last tell, read by nothing after it",
    "sigma_vec._parameters": "a cache of learning rates, recomputed from the options",
    "sm._parameters": "a cache of learning rates, recomputed from the options",
}
"""What a run changes that is not kept, and why (tests/test_checkpoint_cma.py checks the two lists cover all)."""

VECTORS = frozenset(
    {
        "mean",
        "mean_old",
        "mean_old_old",
        "mean_after_tell",
        "pc",
        "pc2",
        "pc_neg",
        "_isotropic_mean_shift",
        "adapt_sigma.ps",
        "sm.D",
        "_stoptolxstagnation.x",
        "best.x",
        "best.x_geno",
        "best.last.x",
    }
)
MATRICES = frozenset({"sm.C", "sm.B"})
INT_ARRAYS = frozenset({"fit.idx"})
TAGS = ("none", "bool", "int", "float", "np.bool", "np.int64", "np.float64", "array", "farray", "list", "range")
MAX_LIST = 100_000


def _value(v: object) -> list:
    if v is None:
        return ["none", None]
    if isinstance(v, np.ndarray):
        if v.dtype.name not in ("float64", "int64"):
            raise TypeError(f"a CMA-ES array of dtype {v.dtype.name} cannot be checkpointed (float64, int64 only)")
        if v.ndim > 1 and v.flags.f_contiguous and not v.flags.c_contiguous:  # the layout changes BLAS's rounding
            return ["farray", pack_array(v.T, v.dtype.name)]
        return ["array", pack_array(v, v.dtype.name)]
    if isinstance(v, (list, tuple)):
        return ["list", [_value(x) for x in v]]
    if isinstance(v, range):
        return ["range", [v.start, v.stop, v.step]]
    for tag, kind in (("np.bool", np.bool_), ("np.int64", np.integer), ("np.float64", np.floating)):
        if isinstance(v, kind):
            return [tag, bool(v) if tag == "np.bool" else (int(v) if tag == "np.int64" else float(v))]
    if isinstance(v, bool):
        return ["bool", v]
    if isinstance(v, int):
        return ["int", v]
    if isinstance(v, float):
        return ["float", v]
    raise TypeError(f"a CMA-ES attribute of type {type(v).__name__} cannot be checkpointed")


def _from_value(value: object, where: str, key: str, dim: int) -> object:
    """The value of attribute ``key`` (dotted path from the strategy) checkpointed at ``where``."""
    if not (isinstance(value, list) and len(value) == 2 and value[0] in TAGS):
        raise CheckpointError(f"checkpoint field {where} must be [tag, value] with a tag of {', '.join(TAGS)}")
    tag, v = value
    scalar = {"bool": bool, "np.bool": bool, "int": int, "np.int64": int, "float": float, "np.float64": float}
    if tag in scalar and type(v) is not scalar[tag]:
        raise CheckpointError(f"checkpoint field {where} is tagged {tag} but holds a {type(v).__name__}")
    if tag == "none":
        if v is not None:
            raise CheckpointError(f"checkpoint field {where} is tagged none but holds a value")
        return None
    if tag in ("array", "farray"):
        shape = (dim,) if key in VECTORS else (dim, dim) if key in MATRICES else None
        arr = unpack_array(v, where, "int64" if key in INT_ARRAYS else "float64", shape)
        return arr.T if tag == "farray" else arr
    if tag == "range":
        if not (isinstance(v, list) and len(v) == 3 and all(type(x) is int for x in v) and v[2] != 0):
            raise CheckpointError(f"checkpoint field {where} must be a range: three integers, the step not 0")
        return range(*v)
    if tag == "list":
        if not isinstance(v, list) or len(v) > MAX_LIST or key.endswith("[]"):
            raise CheckpointError(
                f"checkpoint field {where} must be a list of at most {MAX_LIST} values (none of them a list)"
            )
        return [_from_value(x, f"{where}[{i}]", f"{key}[]", dim) for i, x in enumerate(v)]
    return {"np.bool": np.bool_, "np.int64": np.int64, "np.float64": np.float64}.get(tag, lambda x: x)(v)


def _part(es, path: str):
    obj = es
    for name in filter(None, path.split(".")):
        obj = getattr(obj, name)
    return obj


def cma_to_doc(opt) -> dict:
    """A CmaEs as a checkpoint map: its construction numbers, its last samples and the strategy's numbers."""
    es = opt.es
    for archive in (es.sent_solutions, es.archive, es._injected_solutions_archive):
        if len(archive):
            raise ValueError("a CMA-ES is checkpointed between iterations only (cma still holds asked solutions)")
    state = {}
    for path, names in FIELDS.items():
        part = _part(es, path)
        state[path] = {n: _value(getattr(part, n)) for n in names if n in vars(part)}
    return {
        "weights": [float(w) for w in es.sp.weights],
        "theta0": pack_array(opt.theta0),
        "active": pack_array(opt.active, "bool"),
        "scale": pack_array(opt.scale),
        "popsize": int(opt.popsize),
        "seed": int(opt.seed),
        "sigma0": float(opt.sigma0),
        "z": pack_array(opt._z),
        "stagnation_x_is_mean": es._stoptolxstagnation.x is es.mean,
        "es": state,
    }


def cma_from_doc(f: Fields, layout):
    """The CmaEs of :func:`cma_to_doc`: made fresh from its numbers, then its strategy's state set."""
    from placectl.search.optimizers import CmaEs

    d = layout.size
    theta0, active, scale = f.array("theta0", shape=(d,)), f.array("active", "bool", (d,)), f.array("scale", shape=(d,))
    popsize, seed, sigma0 = f.int("popsize"), f.int("seed"), f.float("sigma0")
    if not (2 <= popsize <= 10_000 and 0 <= seed <= 2**63 and 0.0 < sigma0 < 1e6 and active.any()):
        raise CheckpointError(
            f"checkpoint CMA-ES has popsize {popsize}, seed {seed}, sigma0 {sigma0}, {int(active.sum())} active "
            "parameters: expected popsize 2-10000, seed 0-2**63, sigma0 in (0, 1e6), at least one active"
        )
    opt = CmaEs(layout, theta0, popsize=popsize, seed=seed, sigma0=sigma0, active=active, scale=scale)
    n = int(active.sum())
    opt._z = f.array("z", shape=(None, n))
    x_is_mean = f.bool("stagnation_x_is_mean")
    weights = f.list("weights")
    if len(weights) != len(opt.es.sp.weights) or not all(isinstance(w, float) for w in weights):
        raise CheckpointError(f"checkpoint field {f.path('weights')} must be {len(opt.es.sp.weights)} floats")
    opt.es.sp.weights[:] = weights  # re-finalised in the first tell (cma's countiter <= 1), in place
    states = f.fields("es")
    es = opt.es
    for path, names in FIELDS.items():
        part, saved = _part(es, path), states.fields(path)
        for name in names:
            if saved.has(name):
                key = f"{path}.{name}" if path else name
                setattr(part, name, _from_value(saved.raw(name), f"{states.where}.{key}", key, n))
            elif name in vars(part):
                delattr(part, name)
        saved.done()
    states.done()
    f.done()
    if x_is_mean:
        es._stoptolxstagnation.x = es.mean
    es._updateBDfromSM(es.sm)
    if es.countiter > 0:  # cma makes its wall clock in the first ask: a restored run needs one of its own
        from cma.utilities.utils import ElapsedWCTime

        es.timer = ElapsedWCTime()
    return opt
