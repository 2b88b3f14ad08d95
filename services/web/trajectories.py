"""The per-DoF trajectories a job page draws: the demonstration, the initial and the learned DMP sequences of a
result document on one time grid (the plan grid ``placectl result --out``'s trajectories.png uses)."""

from __future__ import annotations

import math

from placectl.schemas.result import JobResult


def _finite(rows) -> list[list[float | None]]:
    """Rows of floats for JSON: NaN and inf as None."""
    return [[float(v) if math.isfinite(v) else None for v in row] for row in rows]


MAX_POINTS = 400  # per series: a plot 340 px wide shows no more; the plan grid has about 1000 (8 ms steps)


def _every(rows: list, step: int) -> list:
    """Every ``step``-th row and the last."""
    picked = rows[::step]
    return picked if (len(rows) - 1) % step == 0 else [*picked, rows[-1]]


def trajectories_of(doc: JobResult, max_points: int = MAX_POINTS) -> dict:
    """``{t_s: [T], dofs, units, initial: [T][D], learned: [T][D], demo: [T][D] | None, robustness}`` (positions in
    the DoFs' units, t in s), the plan grid thinned to at most about ``max_points`` rows (every k-th and the last);
    ValueError if the document has no learned or initial sequence."""
    from placectl.cli.result_files import plan_trajectories, sequence_of

    if doc.learned is None or doc.initial is None:
        raise ValueError("the result has no learned or initial DMP sequence")
    out = plan_trajectories({"initial": sequence_of(doc.initial), "learned": sequence_of(doc.learned)})
    out["initial"], out["learned"] = _finite(out["initial"]), _finite(out["learned"])
    demo = doc.demo_pose
    fits = demo is not None and demo.shape == (len(out["t_s"]), len(out["dofs"]))
    out["demo"] = _finite(demo) if fits else None
    out["robustness"] = None if doc.robustness is None else doc.robustness.model_dump(mode="json")
    step = max(1, -(-len(out["t_s"]) // max_points))
    for name in ("t_s", "initial", "learned", "demo"):
        if out[name] is not None:
            out[name] = _every(out[name], step)
    return out
