"""E1: the 2-DoF example of thesis 5.1.2 and 5.2, the thesis's PGPE beside ours.

A demonstrated x-y trajectory is encoded as in the thesis (LWR, Eq. 7-9, 15 bases spaced in phase:
the initial DMPs of Fig. 5-1 / 5-6 carry a visible fitting error) as one DMP and as three, then
improved on the smooth cost of Eq. 5-1 (kappa = 1000) for 500 iterations by basic PGPE (Alg. 4.1, two
samples an iteration) and symmetric PGPE (Alg. 4.2, one pair an iteration), weights and goals with the
credit assignment of Fig. 5-5 (the cycle-cost plots of Fig. 5-3 and 5-7). Ours: CMA-ES on the whole
vector, and the exact optimum: on this cost the rollout is affine in (weights, goals), so the cost is
a convex quadratic, minimised by one linear least-squares solve (no rollouts at all).

Target: the thesis's final 500-iteration cost (its best configuration) reached with at most a third of
its rollouts. Writes out/experiments/e1.md, e1.json, e1_cost.png, e1_trajectories.png.

    python benchmarks/experiments/e1_two_dof.py [--seeds 5] [--iterations 500]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from placectl.dmp.dmp import DmpConstants
from placectl.dmp.fit import fit_sequence
from placectl.dmp.plan import Planner
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout
from placectl.sim.cost import tracking_cost_5_1

DT = 0.008
KAPPA = 1000.0


def demonstration() -> np.ndarray:
    """(P, 2) an x-y movement of 6 s with three distinct parts (a curve, a loop-like bend, a hook)."""
    t = np.arange(0.0, 6.0 + 1e-9, DT) / 6.0
    x = 0.30 * t + 0.04 * np.sin(3 * np.pi * t) ** 2
    y = 0.20 * np.sin(np.pi * t) + 0.05 * np.sin(4 * np.pi * t) * t
    return np.column_stack([x, y])


def encode(demo: np.ndarray, n_segments: int):
    P = demo.shape[0]
    bounds = [int(round(i * (P - 1) / n_segments)) for i in range(n_segments + 1)]
    c = DmpConstants(basis_spacing="phase")  # the thesis's rule of 7.1.4
    return fit_sequence(
        demo, DT, bounds, c, "lwr", dofs=("x", "y"), units=("m", "m"), frame="plane", source_sha256="0" * 64
    )


def segment_costs(pos: np.ndarray, demo: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(B, n_seg) Eq. 5-1 split by segment (the final-point term goes to the last one)."""
    err2 = np.sum((pos - demo[None]) ** 2, axis=2)  # (B, T)
    out = np.stack(
        [err2[:, (0 if k == 0 else bounds[k] + 1) : bounds[k + 1] + 1].sum(axis=1) for k in range(len(bounds) - 1)],
        axis=1,
    )
    out[:, -1] += (KAPPA - 1.0) * err2[:, -1]
    return out


CMA_SIGMA0 = 0.2  # in units of appendix E's sigmas: the initial fit is already close on this smooth cost


def run(seq, demo, optimizer: str, iterations: int, seed: int) -> list[tuple[int, float]]:
    planner = Planner.for_sequence(seq)
    layout = ParamLayout.of(seq)
    theta0 = layout.initial(seq)
    opt = make_optimizer(optimizer, layout, theta0, seed=seed, popsize=10, sigma0=CMA_SIGMA0)
    rng = np.random.default_rng(seed)
    bounds = planner.plan(with_acc=False).bounds
    curve, rollouts = [], 0
    for _ in range(iterations):
        theta = opt.ask(rng)
        pos = planner.plan(*layout.unflatten(theta), with_acc=False).pos
        costs = tracking_cost_5_1(pos, demo, KAPPA)
        opt.tell(theta, costs, segment_costs(pos, demo, bounds))
        rollouts += len(theta)
        mean_cost = tracking_cost_5_1(planner.plan(*layout.unflatten(opt.mean[None]), with_acc=False).pos, demo, KAPPA)[
            0
        ]
        curve.append((rollouts, float(mean_cost)))
    return curve


def exact_optimum(seq, demo) -> tuple[float, int]:
    """min over (weights, goals) of Eq. 5-1: the plan is affine in theta, so one weighted least squares.
    Returns the cost and the number of plan rollouts spent (d + 1 to build the exact Jacobian)."""
    planner = Planner.for_sequence(seq)
    layout = ParamLayout.of(seq)
    theta0 = layout.initial(seq)
    f0 = planner.plan(*layout.unflatten(theta0[None]), with_acc=False).pos[0].ravel()
    J = np.empty((f0.size, layout.size))
    for i in range(layout.size):  # exact: the map is affine, so unit differences are the Jacobian
        e = theta0.copy()
        e[i] += 1.0
        J[:, i] = planner.plan(*layout.unflatten(e[None]), with_acc=False).pos[0].ravel() - f0
    w = np.ones(demo.shape[0])
    w[-1] = KAPPA
    sw = np.sqrt(np.repeat(w, demo.shape[1]))
    delta = np.linalg.lstsq(J * sw[:, None], (demo.ravel() - f0) * sw, rcond=None)[0]
    theta = theta0 + delta
    cost = float(tracking_cost_5_1(planner.plan(*layout.unflatten(theta[None]), with_acc=False).pos, demo, KAPPA)[0])
    return cost, layout.size + 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--out", type=Path, default=Path("out/experiments"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    demo = demonstration()
    results = {}
    for n_seg in (1, 3):
        seq = encode(demo, n_seg)
        initial = float(tracking_cost_5_1(Planner.for_sequence(seq).plan(with_acc=False).pos, demo, KAPPA)[0])
        exact, exact_rollouts = exact_optimum(seq, demo)
        results[f"{n_seg} DMP"] = {"initial": initial, "exact_optimum": exact, "exact_rollouts": exact_rollouts}
        for opt in ("thesis-basic", "thesis", "cma"):
            iters = args.iterations if opt != "cma" else max(1, args.iterations * 2 // 10)  # same rollout budget
            curves = [run(seq, demo, opt, iters, s) for s in range(args.seeds)]
            results[f"{n_seg} DMP"][opt] = curves
            print(
                f"{n_seg} DMP {opt:12s}: final cost median {np.median([c[-1][1] for c in curves]):.4g} "
                f"after {curves[0][-1][0]} rollouts",
                file=sys.stderr,
            )
    (args.out / "e1.json").write_text(json.dumps(results))
    md = report(results, args.iterations)
    (args.out / "e1.md").write_text(md)
    plot(results, demo, args.out)
    print(md)
    return 0


def rollouts_to_reach(curve, cost: float) -> int | None:
    return next((r for r, c in curve if c <= cost), None)


def report(results: dict, iterations: int) -> str:
    lines = [
        f"### E1: 2-DoF example (Eq. 5-1, kappa 1000), {iterations} thesis iterations",
        "",
        "| encoding | method | initial cost | final cost (median over seeds) | rollouts | rollouts to reach the "
        "thesis's best final cost |",
        "|---|---|---|---|---|---|",
    ]
    thesis_best = min(np.median([c[-1][1] for c in results[k][m]]) for k in results for m in ("thesis", "thesis-basic"))
    for key, res in results.items():
        for m in ("thesis-basic", "thesis", "cma"):
            finals = [c[-1][1] for c in res[m]]
            reach = [rollouts_to_reach(c, thesis_best) for c in res[m]]
            reach_txt = "-" if any(r is None for r in reach) else f"{np.median(reach):g}"
            name = {"thesis-basic": "thesis basic PGPE", "thesis": "thesis symmetric PGPE", "cma": "CMA-ES (ours)"}[m]
            lines.append(
                f"| {key} | {name} | {res['initial']:.4g} | {np.median(finals):.4g} | {res[m][0][-1][0]} | "
                f"{reach_txt} |"
            )
        n = res["exact_rollouts"]
        reach = n if res["exact_optimum"] <= thesis_best else "-"
        lines.append(
            f"| {key} | exact least squares (ours) | {res['initial']:.4g} | {res['exact_optimum']:.4g} | {n} | "
            f"{reach} |"
        )
    lines.append("")
    lines.append(f"The thesis's best final cost: {thesis_best:.4g}.")
    return "\n".join(lines) + "\n"


def plot(results: dict, demo: np.ndarray, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, key in zip(axes, results):
        for i, m in enumerate(("thesis-basic", "thesis", "cma")):
            for j, c in enumerate(results[key][m]):
                c = np.array(c)
                ax.plot(c[:, 0], c[:, 1], color=f"C{i}", alpha=0.5, lw=1, label=m if j == 0 else None)
        ax.axhline(results[key]["exact_optimum"], color="k", ls=":", label="exact optimum")
        ax.set_yscale("log")
        ax.set_title(f"{key} (cf. thesis Fig. 5-3 / 5-7)")
        ax.set_xlabel("rollouts")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("cost of the mean (Eq. 5-1)")
    fig.tight_layout()
    fig.savefig(out / "e1_cost.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
