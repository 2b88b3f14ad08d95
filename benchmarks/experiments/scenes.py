"""The learner on every bundled scene: the cover and jig (the thesis's), the peg in a hole, the clip on a rail.

For each scene, demonstration variant (``placectl demo generate --scene``: clean, noisy, shifted) and seed i
(the recording's seed and the job's), two jobs run as ``placectl learn`` runs them (robust.py's ``one_run``):

- ``nominal``: the user defaults, no declared uncertainty; "placed before learning" is its first rollout (the
  encoded demonstration as it is) placing; then how many rollouts it took to place;
- ``robust``: ``--jig-tolerance`` (``--tolerance``, default 2,0.5,1) ``--worlds K`` (budget
  ``--budget-per-world`` x K); ``compliant`` and ``robust + compliant``: the same with the compliant final
  approach (``--compliant-s 3.5``), as robust.py's configurations;
- ``raw``: the nominal job with the encoder's and the problem's switches off (``--no-denoise --smooth 0
  --no-jig-frame --no-known-target``): the demonstration as recorded, which is what "does not place without
  learning" is about (the defaults' denoising and known target often place a noisy or shifted one at once);

and both learned programs are replayed in ``--validation-worlds`` fresh worlds at that tolerance.

    python benchmarks/experiments/scenes.py --seeds 3 --processes 2          # the docs/experiments.md table
    python benchmarks/experiments/scenes.py --scenes peg --variants noisy --seeds 1 --configs nominal   # quick

Writes ``--out`` (default out/experiments/scenes): ``runs.jsonl`` and ``scenes.md``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from robust import run_all  # noqa: E402  (this directory's robust.py)

TOLERANCE = "2,0.5,1"
CONFIGS = ("raw", "nominal", "compliant", "robust", "robust + compliant")


def _learning(rows: list[dict]) -> str:
    """'B of N; P of N, median, max': placed at the first rollout, placed when learned, rollouts to place."""
    if not rows:
        return "-"
    before = sum(r["first_placed_rollout"] == 1 for r in rows)
    to_place = [r["first_placed_rollout"] for r in rows if r["placed_nominal"] and r["first_placed_rollout"]]
    rollouts = f"{np.median(to_place):.0f}, {max(to_place)}" if to_place else "-"
    placed = sum(r["placed_nominal"] for r in rows)
    return f"{before} of {len(rows)}; {placed} of {len(rows)}, {rollouts}"


def _share(rows: list[dict]) -> str:
    """'S% (R)': the mean share of fresh worlds placed, the median rollouts; '-' without runs."""
    if not rows:
        return "-"
    return f"{np.mean([r['validation_share'] for r in rows]):.0%} ({np.median([r['rollouts'] for r in rows]):.0f})"


def table(runs: list[dict], m: int, tolerance: str) -> str:
    """One row per scene and variant: the raw and the defaults' learning, then each configuration's share of
    the ``m`` fresh worlds at ``tolerance`` (mean over seeds) and its rollouts (median)."""
    configs = [c for c in CONFIGS if c != "raw" and any(r["config"] == c for r in runs)]
    xy, z, yaw = tolerance.split(",")
    lines = [
        "| scene | variant | runs | raw: placed before learning; placed after, rollouts to place (median, max) | "
        "defaults: placed before learning; placed after, rollouts to place | "
        + " | ".join(f"{c}: placed in {m} fresh worlds at +-{xy} mm, {z} mm, {yaw} deg (rollouts)" for c in configs)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(configs),
    ]
    for scene in dict.fromkeys(r["scene"] for r in runs):
        for variant in dict.fromkeys(r["variant"] for r in runs if r["scene"] == scene):
            of = {
                c: [r for r in runs if (r["scene"], r["variant"], r["config"]) == (scene, variant, c)] for c in CONFIGS
            }
            n = max(len(rows) for rows in of.values())
            shares = [_share(of[c]) for c in configs]
            lines.append(
                f"| {scene} | {variant} | {n} | {_learning(of['raw'])} | {_learning(of['nominal'])} | "
                + " | ".join(shares)
                + " |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["cover", "peg", "clip"])
    parser.add_argument("--variants", nargs="+", default=["clean", "noisy", "shifted"])
    parser.add_argument("--configs", nargs="+", default=["raw", "nominal", "robust"], choices=CONFIGS)
    parser.add_argument("--tolerance", default=TOLERANCE, help="XY_MM,Z_MM,YAW_DEG of the jig (robust and validation)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--worlds", type=int, default=6)
    parser.add_argument("--budget-per-world", type=int, default=80)
    parser.add_argument("--validation-worlds", type=int, default=50)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("out/experiments/scenes"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (v, c, args.tolerance, s, args.worlds, args.budget_per_world, args.validation_worlds, 3.5, scene)
        for scene in args.scenes
        for c in args.configs
        for v in args.variants
        for s in range(args.seeds)
    ]
    runs = run_all(
        jobs,
        args.processes,
        args.out / "runs.jsonl",
        lambda run: (
            f"{run['scene']:<6} {run['config']:<8} {run['variant']:<8} seed {run['seed']}: "
            f"first placed at rollout {run['first_placed_rollout']}, learned placed {run['placed_nominal']}, "
            f"{run['validation_share']:.0%} of {args.validation_worlds} fresh worlds "
            f"({run['rollouts']} rollouts, {run['seconds']:.0f} s)"
        ),
    )
    runs.sort(key=lambda r: (args.scenes.index(r["scene"]), r["variant"], r["config"], r["seed"]))
    text = table(runs, args.validation_worlds, args.tolerance)
    (args.out / "scenes.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
