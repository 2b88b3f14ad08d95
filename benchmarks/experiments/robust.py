"""Robust learning against nominal learning: how often the learned program places when the cell is off.

For each demonstration variant (noisy, partial, shifted; ``placectl demo generate``'s, recorded with seed i)
and seed i, each configuration learns a program (``run_job``, the same code as ``placectl learn``):

- ``nominal``: the user defaults (cma, every switch), no declared uncertainty;
- ``robust``: ``--jig-tolerance T --worlds K``, the budget ``--budget-per-world`` x K, ``--keep-going``;
- ``compliant``: the nominal job with ``--compliant-s`` (the compliant final approach, sim/compliance.py);
- ``robust + compliant``: both.

Every learned program is then replayed in ``--validation-worlds`` fresh worlds (validation.py's stream,
disjoint from training's) at each tolerance of ``--tolerances``: the placed share there is the figure.
The table gives, per configuration and tolerance, the mean placed share over the runs, the worst run, and
the rollouts each run used (search only; the validation's are the same for all). The training tolerance
of a robust job is the one it is validated at.

    python benchmarks/experiments/robust.py --seeds 5 --processes 2          # the docs/experiments.md table
    python benchmarks/experiments/robust.py --variants noisy --seeds 1 --configs nominal robust   # quick

Writes ``--out`` (default out/experiments/robust): ``runs.jsonl`` (one line per run) and ``robust.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import multiprocessing as mp

import numpy as np

CONFIGS = ("nominal", "robust", "compliant", "robust + compliant")
TOLERANCES = ("2,0.5,1", "3,1,2")


def _tolerance(text: str) -> tuple[float, float, float]:
    xy, z, yaw = (float(v) for v in text.split(","))
    return (xy, z, yaw)


def one_run(args: tuple) -> dict:
    variant, config, tolerance, seed, k, budget_per_world, m, compliant_s, *rest = args
    scene_name = rest[0] if rest else None  # a bundled scene (placectl/scenes/data/<name>); None: the cover
    from placectl.dmp.synthetic import write_demo
    from placectl.scenes.description import bundled_scene
    from placectl.schemas.convert_scene import scene_bundle_model
    from placectl.schemas.options import JobOptions, Tolerances
    from placectl.search.job import run_job, spec_from_options
    from placectl.search.local_eval import LocalEvaluator
    from placectl.search.robust import evaluate_in_worlds, uncertainty_of
    from placectl.sim.demo_gen import generate
    from placectl.sim.scene import SceneConfig
    from placectl.sim.worlds import validation_worlds

    scene = bundled_scene(scene_name) if scene_name else None
    demo = generate(variant, np.random.default_rng(seed), None if scene is None else SceneConfig(scene=scene))
    data = write_demo(demo.t_s, demo.pose, fmt="ur", rng=np.random.default_rng(seed), quirks={"flip"})
    fields = {"seed": seed, "jig_offset_m": tuple(float(v) for v in demo.jig_offset_m)}
    if scene is not None:
        fields["scene"] = scene_bundle_model(scene)
    if config == "raw":  # the demonstration as recorded: no denoising, no smoothing, no jig frame, no known target
        fields.update(denoise=False, smooth_s=0.0, jig_frame=False, known_target=False)
    if "compliant" in config:
        fields["compliant_s"] = compliant_s
    if config.startswith("robust"):
        fields.update(jig_tolerance=_tolerance(tolerance), worlds=k, budget=budget_per_world * k, keep_going=True)
        fields["validation_worlds"] = 0  # validated below, like every configuration
    spec = spec_from_options(JobOptions(**fields))
    t0 = time.perf_counter()
    job = run_job(data, spec)
    seconds = time.perf_counter() - t0
    inner = LocalEvaluator(job.problem)
    seq = job.learned
    W, G = seq.weights()[None], seq.goals()[None]
    xy, z, yaw = _tolerance(tolerance)
    u = uncertainty_of(Tolerances(jig_tolerance=(xy, z, yaw)))
    results = evaluate_in_worlds(inner, W, G, validation_worlds(u, m, seed, 0))  # validation.py's worlds at 1x
    peaks = [r.peak_force_n for r in results]
    return {
        "scene": scene_name or "cover",
        "variant": variant,
        "config": config,
        "tolerance": tolerance,
        "seed": seed,
        "placed_nominal": bool(job.learned_rollout.placed),
        "rollouts": job.result.rollouts,
        "first_placed_rollout": job.result.first_placed_rollout,
        "train_share": job.result.best_share,
        "validation_share": sum(r.placed for r in results) / m,
        "peak_force_n_p95": float(np.percentile(peaks, 95)),
        "failures": sorted({r.reason.split(";")[0].split(" by ")[0] for r in results if not r.placed}),
        "seconds": seconds,
    }


def table(runs: list[dict], m: int) -> str:
    lines = [
        f"| configuration | tolerance (mm, mm, deg) | placed in {m} fresh worlds: mean | worst run | runs | "
        "rollouts per run (median, max) | peak force p95 [N] (median) |",
        "|---|---|---|---|---|---|---|",
    ]
    for config in CONFIGS:
        for tol in TOLERANCES:
            rows = [r for r in runs if r["config"] == config and r["tolerance"] == tol]
            if not rows:
                continue
            shares = [r["validation_share"] for r in rows]
            rollouts = [r["rollouts"] for r in rows]
            forces = [r["peak_force_n_p95"] for r in rows]
            lines.append(
                f"| {config} | {tol} | {np.mean(shares):.0%} | {min(shares):.0%} | {len(rows)} | "
                f"{np.median(rollouts):.0f}, {max(rollouts)} | {np.median(forces):.0f} |"
            )
    return "\n".join(lines) + "\n"


def run_all(jobs: list[tuple], processes: int, log_path: Path, line) -> list[dict]:
    """:func:`one_run` of every job on ``processes`` spawned processes, in the order they end; each run appended
    to ``log_path`` (JSON lines) and printed as ``line(run)``."""
    runs = []
    with log_path.open("w") as log, mp.get_context("spawn").Pool(processes) as pool:
        for run in pool.imap_unordered(one_run, jobs):
            runs.append(run)
            log.write(json.dumps(run) + "\n")
            log.flush()
            print(line(run), flush=True)
    return runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", default=["noisy", "partial", "shifted"])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=CONFIGS)
    parser.add_argument("--tolerances", nargs="+", default=list(TOLERANCES), choices=TOLERANCES)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--worlds", type=int, default=6, help="training worlds of a robust job")
    parser.add_argument("--budget-per-world", type=int, default=80, help="a robust job's budget / worlds")
    parser.add_argument("--validation-worlds", type=int, default=50)
    parser.add_argument("--compliant-s", type=float, default=3.5)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--scene", default=None, help="a bundled scene: cover (default), peg, clip, cover_located")
    parser.add_argument("--out", type=Path, default=Path("out/experiments/robust"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (v, c, t, s, args.worlds, args.budget_per_world, args.validation_worlds, args.compliant_s, args.scene)
        for c in args.configs
        for t in args.tolerances
        for v in args.variants
        for s in range(args.seeds)
    ]
    runs = run_all(
        jobs,
        args.processes,
        args.out / "runs.jsonl",
        lambda run: (
            f"{run['config']:<20} {run['tolerance']:<8} {run['variant']:<8} seed {run['seed']}: "
            f"placed {run['validation_share']:.0%} of {args.validation_worlds} fresh worlds "
            f"({run['rollouts']} rollouts, {run['seconds']:.0f} s)"
        ),
    )
    text = table(runs, args.validation_worlds)
    (args.out / "robust.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
