#!/usr/bin/env python
"""Sim worker benchmark: whole rollouts through SampleEvaluator against the raw mj_step bound.

On ONE scene (SceneConfig(), compiled once) and ONE demonstration (demo_gen.generate("clean",
default_rng(0)), written as a UR CSV with encoder.synthetic.write_demo and encoded with
encoder.pipeline.encode_demo(..., EncodeOptions())), with its own fitted DMP parameters and a few
perturbed samples (weights + N(0, 0.02^2), goals + N(0, 0.01^2) in m / rad, seeded), measured side by
side in one run:

1. the raw bound: the physics alone on the compiled scene, for exactly the steps of one rollout, from
   the same initial state, with the same control array (servo set-points, velocity feed-forward,
   EQ_ACTIVE release): (a) mujoco.rollout.rollout called as rollout.py calls it, (b) a persistent
   mujoco.rollout.Rollout with preallocated outputs and skip_checks (the plain C loop), (c) mj_step in
   a Python loop (mj_setState of the control row, mj_step). The fastest of them is the bound; all
   three must end in bitwise the state the whole rollout ended in;
2. the whole rollout through SampleEvaluator.evaluate (plan, pre-check, IK, simulation, evaluation,
   cost), for one sample (the fitted parameters) and for a batch (the fitted ones plus perturbed);
3. where the time of one whole rollout goes: plan, pre-check, IK (us per waypoint), servo_controls
   spline, simulation set-up, physics, evaluation, cost, the rest (wrappers around the real calls);
4. rollouts per second per core (one process) and the ratio whole-rollout rate / raw-bound rate.
   Target (printed PASS/MISS, not asserted): the whole rollout at least 0.8 of the raw bound;
5. worker memory: peak RSS (VmHWM) of a fresh `sys.executable` process that builds one
   SampleEvaluator and runs 20 rollouts, against a bare `python -c "import numpy, mujoco"`. Target:
   under 400 MB;
6. 1 and N (default 2) worker processes in parallel (multiprocessing, spawn context, one
   SampleEvaluator each, started together at a barrier): rollouts/s of the machine;
7. a cProfile of single-sample rollouts: own time and cumulative shares.

Timing: time.perf_counter around each call, the garbage collector off while timing, median and min of
--repeats calls after --warmup calls. By default the cases of a comparison run round-robin (one call of
each per round), so that the machine's speed drifting (a shared VM: 30-50 % within seconds) hits the
bound and the whole rollout alike; the ratios are also given per round (paired). --blocks runs each
case's repeats back to back instead, as bench_encoder.py does by default.

BLAS threads: pinned to 1 (OPENBLAS/OMP/MKL_NUM_THREADS, set before numpy is imported; inherited by the
subprocesses) unless --blas-threads says otherwise (0 = the library's default).

Usage: python benchmarks/bench_sim.py [--repeats N] [--batch B] [--seed S] [--processes N]
       [--blas-threads N] [--blocks] [--json]
With --json, stdout carries one JSON object with every figure and the table goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import gc
import json
import multiprocessing as mp
import os
import pickle
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from bench_util import gc_off
from blas_threads import BLAS_THREAD_VARS, pin

BLAS_THREADS = pin(sys.argv[1:], __name__ == "__main__")

import mujoco
import mujoco.rollout
import numpy as np

import placectl.dmp.plan as plan_mod
import placectl.sim.rollout as rollout_mod
import placectl.sim.samples as samples_mod
from placectl.sim.rollout import CONTROL_SPEC, STATE_SPEC
from placectl.sim.samples import SampleEvaluator

DEMO_VARIANT = "clean"
DEMO_SEED = 0
DEFAULT_SEED = 1  # of the perturbations
W_SIGMA = 0.02  # weights: the forcing term's own units
G_SIGMA = 0.01  # goals: m for x, y, z; rad for roll, pitch, yaw
RATIO_TARGET = 0.8
RSS_TARGET_MB = 400.0
MEMORY_ROLLOUTS = 20
MJ_ROLLOUT = mujoco.rollout.rollout  # the original, before any instrumentation


class Cases:
    """Named zero-argument callables, timed in blocks (default) or round-robin."""

    def __init__(self) -> None:
        self.cases: dict[str, Callable[[], object]] = {}

    def add(self, name: str, fn: Callable[[], object]) -> None:
        self.cases[name] = fn

    def run(self, repeats: int, *, interleave: bool, warmup: int) -> dict[str, dict[str, float]]:
        """Statistics per case; the raw seconds (in call order, round by round) are kept in self.times."""
        times: dict[str, list[float]] = {name: [] for name in self.cases}
        self.times = times

        def timed(name: str, fn: Callable[[], object]) -> None:
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)

        with gc_off():
            if interleave:
                for fn in self.cases.values():
                    for _ in range(warmup):
                        fn()
                for _ in range(repeats):
                    for name, fn in self.cases.items():
                        timed(name, fn)
            else:
                for name, fn in self.cases.items():
                    for _ in range(warmup):
                        fn()
                    for _ in range(repeats):
                        timed(name, fn)
        return {name: stat(v) for name, v in times.items()}


def stat(seconds: list[float]) -> dict[str, float]:
    return {
        "median_ms": 1e3 * float(np.median(seconds)),
        "min_ms": 1e3 * float(np.min(seconds)),
        "repeats": len(seconds),
    }


def make_inputs(batch: int, seed: int, w_sigma: float, g_sigma: float) -> dict:
    """The demonstration, its encoding, and a batch: row 0 = the fitted parameters, rows 1.. perturbed."""
    from placectl.dmp.pipeline import encode_demo
    from placectl.dmp.synthetic import write_demo
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.encode import EncodeOptions
    from placectl.sim.demo_gen import generate

    demo = generate(DEMO_VARIANT, np.random.default_rng(DEMO_SEED))
    result = encode_demo(write_demo(demo.t_s, demo.pose), EncodeOptions(), source=f"demo_gen {DEMO_VARIANT}")
    seq = sequence_from_model(result.sequence)
    w0, g0 = seq.weights(), seq.goals()
    rng = np.random.default_rng(seed)
    W = w0 + w_sigma * rng.standard_normal((batch,) + w0.shape)
    G = g0 + g_sigma * rng.standard_normal((batch,) + g0.shape)
    W[0], G[0] = w0, g0
    return {
        "seq": seq,
        "demo_pose": np.asarray(result.demo.positions, dtype=float),
        "W": W,
        "G": G,
        "recorded_points": int(demo.pose.shape[0]),
        "notes": list(demo.notes),
        "rms": dict(result.rms),
    }


class Stages:
    """Wall time of each stage of SampleEvaluator.evaluate, by wrappers around the real calls.

    Nested calls are recorded inclusive; `breakdown` turns them into exclusive stages. The physics
    call's inputs (initial state, control array) and its final state are captured for the bound.
    """

    def __init__(self) -> None:
        self.t: dict[str, float] = {}
        self.captured: list[dict] = []
        self.ik: list[dict] = []

    def add(self, name: str, dt: float) -> None:
        self.t[name] = self.t.get(name, 0.0) + dt

    def wrap(
        self, name: str, fn: Callable, on_result: Callable | None = None, name_of: Callable | None = None
    ) -> Callable:
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
            finally:
                self.add(name_of(args, kwargs) if name_of else name, time.perf_counter() - t0)
            if on_result is not None:
                on_result(args, kwargs, out)
            return out

        return wrapper

    @contextlib.contextmanager
    def installed(self, ev: SampleEvaluator, capture: bool = False) -> Iterator[Stages]:
        sim = ev.simulator
        originals = [
            (plan_mod.Planner, "plan", plan_mod.Planner.plan),
            (samples_mod, "end_within_margins", samples_mod.end_within_margins),
            (samples_mod, "cost_7_10", samples_mod.cost_7_10),
            (samples_mod, "_executed_pose", samples_mod._executed_pose),
            (rollout_mod, "servo_controls", rollout_mod.servo_controls),
            (rollout_mod, "evaluate_final_state", rollout_mod.evaluate_final_state),
            (mujoco.rollout, "rollout", mujoco.rollout.rollout),
        ]

        def plan_name(args, kwargs):  # plan(W, G) is the samples' plan; plan() only gives the cost its bounds
            return "plan" if (len(args) > 1 or "weights" in kwargs) else "plan() for the cost's bounds"

        def on_ik(args, kwargs, out):
            self.ik.append({"waypoints": int(len(args[0])), "us_per_waypoint_own": float(out.us_per_waypoint)})

        def on_physics(args, kwargs, out):
            if capture:
                state = out[0]
                self.captured.append(
                    {
                        "initial": np.array(args[2], dtype=float, copy=True),
                        "control": np.array(args[3], dtype=float, copy=True),
                        "final": np.array(state[0, -1], copy=True),
                        "nstep": int(np.asarray(args[3]).shape[-2]),
                    }
                )

        # instance attributes shadow the methods; restore whatever the instances had before
        shadowed = [(sim, "run"), (sim, "_simulate"), (sim.kinematics, "solve_trajectory")]
        saved = [(obj, name, obj.__dict__.get(name)) for obj, name in shadowed]
        plan_mod.Planner.plan = self.wrap("plan", plan_mod.Planner.plan, name_of=plan_name)
        samples_mod.end_within_margins = self.wrap("pre-check", samples_mod.end_within_margins)
        samples_mod.cost_7_10 = self.wrap("cost", samples_mod.cost_7_10)
        samples_mod._executed_pose = self.wrap("executed pose", samples_mod._executed_pose)
        rollout_mod.servo_controls = self.wrap("servo_controls spline", rollout_mod.servo_controls)
        rollout_mod.evaluate_final_state = self.wrap("evaluate_final_state", rollout_mod.evaluate_final_state)
        mujoco.rollout.rollout = self.wrap("physics", mujoco.rollout.rollout, on_result=on_physics)
        sim.run = self.wrap("Simulator.run", sim.run)
        sim._simulate = self.wrap("Simulator._simulate", sim._simulate)
        sim.kinematics.solve_trajectory = self.wrap("IK", sim.kinematics.solve_trajectory, on_result=on_ik)
        try:
            yield self
        finally:
            for owner, name, fn in originals:
                setattr(owner, name, fn)
            for obj, name, before in saved:
                if before is None:
                    delattr(obj, name)
                else:
                    setattr(obj, name, before)

    def breakdown(self, total_s: float) -> dict[str, float]:
        """Exclusive seconds per stage of one evaluate call that took total_s."""
        g = self.t.get
        run, simulate, ik = g("Simulator.run", 0.0), g("Simulator._simulate", 0.0), g("IK", 0.0)
        spline, physics = g("servo_controls spline", 0.0), g("physics", 0.0)
        out = {
            "plan": g("plan", 0.0),
            "pre-check": g("pre-check", 0.0),
            "IK": ik,
            "servo_controls spline": spline,
            "set-up (control array, reset, initial state)": simulate - spline - physics,
            "physics (mujoco.rollout)": physics,
            "evaluation (final state, sensors, outcome)": run - ik - simulate,
            "cost (cost_7_10)": g("cost", 0.0),
            "plan() for the cost's bounds": g("plan() for the cost's bounds", 0.0),
            "results (executed pose, reasons)": 0.0,
        }
        out["results (executed pose, reasons)"] = total_s - sum(out.values())
        out["  of which evaluate_final_state"] = g("evaluate_final_state", 0.0)
        out["  of which executed pose (quat_to_rpy)"] = g("executed pose", 0.0)
        return out


def instrumented_calls(
    ev: SampleEvaluator, call: Callable[[], object], repeats: int, capture: bool = False
) -> tuple[list[dict], list[float], Stages]:
    """Run `call` repeats times with the stage wrappers installed; per call: the exclusive breakdown."""
    rows, totals, last = [], [], Stages()
    with gc_off():
        for _ in range(repeats):
            st = Stages()
            with st.installed(ev, capture=capture):
                t0 = time.perf_counter()
                call()
                total = time.perf_counter() - t0
            rows.append(st.breakdown(total))
            totals.append(total)
            last = st
    return rows, totals, last


class Bound:
    """The physics of one captured rollout alone, three ways; each returns the final state."""

    def __init__(self, model: mujoco.MjModel, captured: dict) -> None:
        self.m = model
        self.d = mujoco.MjData(model)
        self.initial = np.ascontiguousarray(captured["initial"], dtype=np.float64)
        self.control = np.ascontiguousarray(captured["control"], dtype=np.float64)
        self.nstep = captured["nstep"]
        self.final_ref = captured["final"]
        self.warm0 = np.zeros(model.nv)
        nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        # the preallocated variant's arrays, in the shapes skip_checks expects
        self.initial3 = self.initial.reshape(1, -1)
        self.control3 = self.control.reshape(1, self.nstep, -1)
        self.warm3 = np.zeros((1, model.nv))
        self.state_out = np.empty((1, self.nstep, nstate))
        self.sens_out = np.empty((1, self.nstep, model.nsensordata))
        self.runner = mujoco.rollout.Rollout(nthread=0)
        self.final_py = np.empty(nstate)

    def rollout_as_called(self) -> np.ndarray:
        state, _ = MJ_ROLLOUT(
            self.m, self.d, self.initial, self.control, control_spec=CONTROL_SPEC, initial_warmstart=self.warm0
        )
        return state[0, -1]

    def rollout_prealloc(self) -> np.ndarray:
        self.runner.rollout(
            [self.m],
            [self.d],
            self.initial3,
            self.control3,
            control_spec=CONTROL_SPEC,
            skip_checks=True,
            nstep=self.nstep,
            initial_warmstart=self.warm3,
            state=self.state_out,
            sensordata=self.sens_out,
        )
        return self.state_out[0, -1]

    def python_loop(self) -> np.ndarray:
        m, d, ctrl = self.m, self.d, self.control
        mujoco.mj_resetData(m, d)  # also zeroes the warm start
        mujoco.mj_setState(m, d, self.initial, STATE_SPEC)
        set_state, step = mujoco.mj_setState, mujoco.mj_step
        for k in range(self.nstep):
            set_state(m, d, ctrl[k], CONTROL_SPEC)
            step(m, d)
        mujoco.mj_getState(m, d, self.final_py, STATE_SPEC)
        return self.final_py

    def close(self) -> None:
        self.runner.close()

    def max_diff(self, fn: Callable[[], np.ndarray]) -> float:
        return float(np.max(np.abs(fn() - self.final_ref)))


BOUND_VARIANTS = {
    "mujoco.rollout.rollout, as rollout.py calls it": "rollout_as_called",
    "Rollout, preallocated, skip_checks (C loop)": "rollout_prealloc",
    "mj_step in a Python loop": "python_loop",
}


def _status_mb() -> dict[str, float]:
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmHWM", "VmRSS"):
                out[key] = int(value.split()[0]) / 1024.0
    return out


MEMORY_BASELINE_CODE = """
import numpy, mujoco
import json, resource
status = {}
for line in open("/proc/self/status"):
    key, _, value = line.partition(":")
    if key in ("VmHWM", "VmRSS"):
        status[key] = int(value.split()[0]) / 1024.0
print(json.dumps({"status": status, "ru_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""

MEMORY_WORKER_CODE = """
import json, pickle, resource, sys

def status():
    out = {}
    for line in open("/proc/self/status"):
        key, _, value = line.partition(":")
        if key in ("VmHWM", "VmRSS"):
            out[key] = int(value.split()[0]) / 1024.0
    return out

stages = [("start", status())]
import numpy, mujoco
stages.append(("import numpy, mujoco", status()))
from placectl.sim.samples import SampleEvaluator
stages.append(("import placectl.sim.samples", status()))
with open(sys.argv[1], "rb") as f:
    inp = pickle.load(f)
n = int(sys.argv[2])
ev = SampleEvaluator()
stages.append(("SampleEvaluator()", status()))
rows = inp["rows"]
executed = placed = 0
for i in range(n):
    b = rows[i % len(rows)]
    r = ev.evaluate(inp["seq"], inp["demo_pose"], inp["W"][b:b + 1], inp["G"][b:b + 1])[0]
    executed += r.executed
    placed += r.placed
    if i == 0:
        stages.append(("after 1 rollout", status()))
stages.append((f"after {n} rollouts", status()))
print(json.dumps({"stages": stages, "ru_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "rollouts": n, "executed": executed, "placed": placed}))
"""


def run_child(code: str, *args: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, env=os.environ.copy(), timeout=600
    )
    if proc.returncode != 0:
        raise RuntimeError(f"child exited {proc.returncode}: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def measure_memory(inputs_path: str, n_rollouts: int) -> dict:
    base = run_child(MEMORY_BASELINE_CODE)
    worker = run_child(MEMORY_WORKER_CODE, inputs_path, str(n_rollouts))
    peak = worker["stages"][-1][1]["VmHWM"]
    return {
        "baseline_cmd": 'python -c "import numpy, mujoco"',
        "baseline_VmHWM_mb": base["status"]["VmHWM"],
        "baseline_ru_maxrss_mb": base["ru_maxrss_mb"],
        "worker_stages": worker["stages"],
        "worker_VmHWM_mb": peak,
        "worker_ru_maxrss_mb": worker["ru_maxrss_mb"],
        "worker_over_baseline_mb": peak - base["status"]["VmHWM"],
        "rollouts": worker["rollouts"],
        "executed": worker["executed"],
        "placed": worker["placed"],
    }


def _parallel_worker(inputs_path: str, n_rollouts: int, warmup: int, barrier, queue) -> None:
    """One sim worker process: its own SampleEvaluator; n_rollouts single-sample evaluate calls."""
    try:
        with open(inputs_path, "rb") as f:
            inp = pickle.load(f)
        ev = SampleEvaluator()
        seq, demo, W, G = inp["seq"], inp["demo_pose"], inp["W"][:1], inp["G"][:1]
        for _ in range(warmup):
            ev.evaluate(seq, demo, W, G)
        gc.collect()
        gc.disable()
        barrier.wait(timeout=300)
        t0, c0 = time.perf_counter(), time.process_time()
        placed = 0
        for _ in range(n_rollouts):
            placed += ev.evaluate(seq, demo, W, G)[0].placed
        t1, c1 = time.perf_counter(), time.process_time()
        queue.put(
            {
                "pid": os.getpid(),
                "t0": t0,
                "t1": t1,
                "cpu_s": c1 - c0,
                "rollouts": n_rollouts,
                "placed": placed,
                "VmHWM_mb": _status_mb()["VmHWM"],
            }
        )
    except Exception as exc:  # noqa: BLE001 - reported by the parent
        queue.put({"pid": os.getpid(), "error": f"{type(exc).__name__}: {exc}"})


def measure_parallel(inputs_path: str, n_proc: int, n_rollouts: int, warmup: int) -> dict:
    """n_proc spawned workers released together at a barrier; rate = all rollouts / (last end - first start)."""
    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(n_proc), ctx.Queue()
    procs = [
        ctx.Process(target=_parallel_worker, args=(inputs_path, n_rollouts, warmup, barrier, queue))
        for _ in range(n_proc)
    ]
    for p in procs:
        p.start()
    rows = [queue.get(timeout=900) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    errors = [r["error"] for r in rows if "error" in r]
    if errors:
        raise RuntimeError("; ".join(errors))
    wall = max(r["t1"] for r in rows) - min(r["t0"] for r in rows)
    total = sum(r["rollouts"] for r in rows)
    return {
        "processes": n_proc,
        "rollouts_per_process": n_rollouts,
        "wall_s": wall,
        "rollouts_per_s": total / wall,
        "per_process": [
            {
                "rollouts_per_s": r["rollouts"] / (r["t1"] - r["t0"]),
                "wall_s": r["t1"] - r["t0"],
                "cpu_s": r["cpu_s"],
                "cpu_share": r["cpu_s"] / (r["t1"] - r["t0"]),
                "placed": r["placed"],
                "VmHWM_mb": r["VmHWM_mb"],
            }
            for r in rows
        ],
    }


def profile_rollouts(ev: SampleEvaluator, call: Callable[[], object], n: int) -> dict:
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(n):
        call()
    prof.disable()
    stats = pstats.Stats(prof)
    total = max(stats.total_tt, 1e-12)

    def label(file: str, line: int, fn: str) -> str:
        return fn if file == "~" else f"{Path(file).name}:{line}({fn})"

    top_own = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:14]
    own = [
        {"function": label(*k), "calls_per_rollout": v[1] / n, "own_share": v[2] / total, "cum_share": v[3] / total}
        for k, v in top_own
    ]
    cum: dict[str, float] = {}
    calls: dict[str, float] = {}
    for (_file, _line, fn), (_cc, nc, _tt, ct, _callers) in stats.stats.items():
        key = fn.split(" of ")[0].replace("<method '", "").replace("<built-in method ", "").rstrip(">'")
        cum[key] = max(cum.get(key, 0.0), ct / total)
        calls[key] = max(calls.get(key, 0.0), nc / n)
    wanted = (
        "evaluate",
        "plan",
        "solve_trajectory",
        "_iterate",
        "rollout",
        "servo_controls",
        "evaluate_final_state",
        "cost_7_10",
        "forwardKinematics",
        "updateFramePlacement",
        "log6",
        "Jlog6",
        "computeJointJacobians",
        "getFrameJacobian",
        "solve",
        "actInv",
        "_check_pose_result",
    )
    return {
        "rollouts": n,
        "profiled_s_per_rollout": total / n,
        "top_own_time": own,
        "cum_share": {k: cum[k] for k in wanted if k in cum},
        "calls_per_rollout": {k: calls[k] for k in wanted if k in calls},
    }


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "numpy": np.__version__, "mujoco": mujoco.__version__}
    try:
        import pinocchio

        out["pinocchio"] = pinocchio.__version__
    except Exception:  # noqa: BLE001 - a version string only: any failure to read it prints "?"
        out["pinocchio"] = "?"
    try:
        import scipy

        out["scipy"] = scipy.__version__
    except Exception:  # noqa: BLE001 - a version string only: any failure to read it prints "?"
        out["scipy"] = "?"
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=10, help="timed calls per case (default 10)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed calls per case first (default 2)")
    ap.add_argument(
        "--batch", type=int, default=8, help="samples in the batch: the fitted one + B-1 perturbed (default 8)"
    )
    ap.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help=f"seed of the perturbations (default {DEFAULT_SEED})"
    )
    ap.add_argument("--w-sigma", type=float, default=W_SIGMA, help=f"weight perturbation sigma (default {W_SIGMA})")
    ap.add_argument(
        "--g-sigma", type=float, default=G_SIGMA, help=f"goal perturbation sigma, m / rad (default {G_SIGMA})"
    )
    ap.add_argument("--processes", type=int, default=2, help="worker processes of the parallel run (default 2)")
    ap.add_argument("--parallel-rollouts", type=int, default=20, help="rollouts per worker process (default 20)")
    ap.add_argument(
        "--memory-rollouts",
        type=int,
        default=MEMORY_ROLLOUTS,
        help=f"rollouts of the memory child (default {MEMORY_ROLLOUTS})",
    )
    ap.add_argument("--profile-rollouts", type=int, default=5, help="rollouts under cProfile (default 5)")
    ap.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        metavar="N",
        help="BLAS threads (default 1; 0 = the library's default); applied before numpy is imported",
    )
    ap.add_argument(
        "--blocks",
        action="store_true",
        help="time each case's repeats back to back instead of round-robin (see the docstring)",
    )
    ap.add_argument("--json", action="store_true", help="JSON with every figure on stdout, the table on stderr")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.batch < 1 or args.processes < 1 or args.warmup < 0:
        ap.error("--repeats, --batch and --processes must be at least 1, --warmup at least 0")
    out = sys.stderr if args.json else sys.stdout

    def say(line: str = "") -> None:
        print(line, file=out, flush=True)

    t_start = time.perf_counter()
    load_start = os.getloadavg()
    blas_desc = {v: os.environ.get(v, "unset") for v in BLAS_THREAD_VARS}
    interleave = not args.blocks
    order = "round-robin" if interleave else "blocks"

    # inputs (outside the timing)
    t0 = time.perf_counter()
    inp = make_inputs(args.batch, args.seed, args.w_sigma, args.g_sigma)
    inputs_s = time.perf_counter() - t0
    seq, demo_pose, W, G = inp["seq"], inp["demo_pose"], inp["W"], inp["G"]
    ev = SampleEvaluator()
    m = ev.simulator.model

    def one():
        return ev.evaluate(seq, demo_pose, W[:1], G[:1])

    def batch():
        return ev.evaluate(seq, demo_pose, W, G)

    # the batch's outcome, and the physics inputs of every executed sample (one instrumented call)
    st = Stages()
    with st.installed(ev, capture=True):
        batch_results = batch()
    executed_rows = [b for b, r in enumerate(batch_results) if r.executed]
    captured = dict(zip(executed_rows, st.captured))
    samples = [
        {
            "row": b,
            "executed": r.executed,
            "placed": r.placed,
            "cost": r.cost,
            "ik_fraction": r.ik_fraction,
            "reason": r.reason,
            "nstep": captured[b]["nstep"] if b in captured else 0,
        }
        for b, r in enumerate(batch_results)
    ]
    n_exec = len(executed_rows)
    if 0 not in captured:
        say(f"the fitted parameters were not simulated: {batch_results[0].reason}")
        return 1
    cap0 = captured[0]
    nstep = cap0["nstep"]
    n_points = int(demo_pose.shape[0])
    sim_s = nstep * m.opt.timestep
    settle_steps = int(round(ev.simulator.options.settle_s / m.opt.timestep))

    # 1 + 2: raw bound variants and whole rollouts of the fitted sample, side by side
    bounds = {b: Bound(m, captured[b]) for b in executed_rows}
    bound0 = bounds[0]
    equal = {name: bound0.max_diff(getattr(bound0, meth)) for name, meth in BOUND_VARIANTS.items()}
    cases = Cases()
    for name, meth in BOUND_VARIANTS.items():
        cases.add(f"bound: {name}", getattr(bound0, meth))
    cases.add("whole: evaluate, 1 sample", one)
    timing = cases.run(args.repeats, interleave=interleave, warmup=args.warmup)
    bound_name = min(BOUND_VARIANTS, key=lambda n: timing[f"bound: {n}"]["median_ms"])
    bound_meth = BOUND_VARIANTS[bound_name]

    # batch against the bound (same variant) of each of its executed samples
    cases_b = Cases()
    cases_b.add(f"whole: evaluate, batch of {args.batch}", batch)
    for b in executed_rows:
        cases_b.add(f"bound row {b}", getattr(bounds[b], bound_meth))
    timing_b = cases_b.run(args.repeats, interleave=interleave, warmup=args.warmup)
    batch_bound_ms = sum(timing_b[f"bound row {b}"]["median_ms"] for b in executed_rows)
    batch_bound_min_ms = sum(timing_b[f"bound row {b}"]["min_ms"] for b in executed_rows)
    batch_equal = max(bounds[b].max_diff(getattr(bounds[b], bound_meth)) for b in executed_rows)
    for bd in bounds.values():
        bd.close()

    # 3: breakdown of one whole rollout (fitted sample)
    for _ in range(args.warmup):
        one()
    rows, totals, st_last = instrumented_calls(ev, one, args.repeats)
    breakdown = {
        k: {
            "median_ms": 1e3 * float(np.median([r[k] for r in rows])),
            "min_ms": 1e3 * float(np.min([r[k] for r in rows])),
        }
        for k in rows[0]
    }
    instrumented_ms = stat(totals)
    ik_info = st_last.ik[0]
    ik_us_per_wp = 1e3 * breakdown["IK"]["median_ms"] / ik_info["waypoints"]
    phys_us_per_step = 1e3 * breakdown["physics (mujoco.rollout)"]["median_ms"] / nstep

    # 4: rates and ratios
    whole1 = timing["whole: evaluate, 1 sample"]
    bound1 = timing[f"bound: {bound_name}"]
    wholeB = timing_b[f"whole: evaluate, batch of {args.batch}"]
    # paired: bound / whole of the same round (round-robin), median over the rounds; with --blocks the
    # pairs are only the same repeat index (kept in the JSON, not printed)
    paired = np.array(cases.times[f"bound: {bound_name}"]) / np.array(cases.times["whole: evaluate, 1 sample"])
    paired_b = np.sum([cases_b.times[f"bound row {b}"] for b in executed_rows], axis=0) / np.array(
        cases_b.times[f"whole: evaluate, batch of {args.batch}"]
    )
    rates = {
        "paired_ratio_median": float(np.median(paired)),
        "paired_ratio_range": [float(paired.min()), float(paired.max())],
        "batch_paired_ratio_median": float(np.median(paired_b)),
        "batch_paired_ratio_range": [float(paired_b.min()), float(paired_b.max())],
        "bound_rollouts_per_s": 1e3 / bound1["median_ms"],
        "whole_rollouts_per_s": 1e3 / whole1["median_ms"],
        "ratio": bound1["median_ms"] / whole1["median_ms"],
        "ratio_of_mins": bound1["min_ms"] / whole1["min_ms"],
        "batch_executed_rollouts_per_s": n_exec * 1e3 / wholeB["median_ms"],
        "batch_samples_per_s": args.batch * 1e3 / wholeB["median_ms"],
        "batch_bound_rollouts_per_s": n_exec * 1e3 / batch_bound_ms,
        "batch_ratio": batch_bound_ms / wholeB["median_ms"],
        "batch_ratio_of_mins": batch_bound_min_ms / wholeB["min_ms"],
    }
    targets = [
        {
            "name": f"whole rollout >= {RATIO_TARGET:g} of the raw bound (1 sample, rate ratio)",
            "status": "PASS" if rates["ratio"] >= RATIO_TARGET else "MISS",
            "value": rates["ratio"],
        },
        {
            "name": f"whole rollout >= {RATIO_TARGET:g} of the raw bound (batch of {args.batch}, {n_exec} executed)",
            "status": "PASS" if rates["batch_ratio"] >= RATIO_TARGET else "MISS",
            "value": rates["batch_ratio"],
        },
    ]

    # 7: cProfile of single-sample rollouts (before the subprocesses, while caches are ours)
    profile = profile_rollouts(ev, one, max(1, args.profile_rollouts))

    # 5 + 6: memory and parallel processes (fresh interpreters, the inputs pickled to a file)
    memory = parallel = None
    memory_error = parallel_error = None
    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        path = os.path.join(tmp, "inputs.pkl")
        with open(path, "wb") as f:
            pickle.dump({"seq": seq, "demo_pose": demo_pose, "W": W, "G": G, "rows": executed_rows}, f)
        try:
            memory = measure_memory(path, args.memory_rollouts)
            targets.append(
                {
                    "name": f"worker peak RSS < {RSS_TARGET_MB:g} MB (SampleEvaluator + {memory['rollouts']} rollouts)",
                    "status": "PASS" if memory["worker_VmHWM_mb"] < RSS_TARGET_MB else "MISS",
                    "value": memory["worker_VmHWM_mb"],
                }
            )
        except Exception as exc:  # noqa: BLE001 - a failed section is reported in the table, the others still run
            memory_error = f"{type(exc).__name__}: {exc}"
        try:
            counts = sorted({1, args.processes})
            parallel = {n: measure_parallel(path, n, args.parallel_rollouts, args.warmup) for n in counts}
        except Exception as exc:  # noqa: BLE001 - a failed section is reported in the table, the others still run
            parallel_error = f"{type(exc).__name__}: {exc}"

    wall_s = time.perf_counter() - t_start
    report = {
        "benchmark": "bench_sim",
        "machine": {
            **versions(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "blas_threads": blas_desc,
            "loadavg_1min_start_end": [load_start[0], os.getloadavg()[0]],
        },
        "demo": {
            "generator": f'demo_gen.generate("{DEMO_VARIANT}", default_rng({DEMO_SEED}))',
            "recorded_points": inp["recorded_points"],
            "notes": inp["notes"],
            "encoded": "encode_demo(write_demo(t_s, pose), EncodeOptions())",
            "plan_points": n_points,
            "dt_s": seq.dt_s,
            "segments": len(seq.segments),
            "reproduction_rms": inp["rms"],
            "inputs_s": inputs_s,
        },
        "samples": {
            "batch": args.batch,
            "seed": args.seed,
            "w_sigma": args.w_sigma,
            "g_sigma": args.g_sigma,
            "rows": samples,
            "executed": n_exec,
        },
        "rollout": {
            "physics_steps": nstep,
            "move_steps": nstep - settle_steps,
            "settle_steps": settle_steps,
            "timestep_s": m.opt.timestep,
            "simulated_s": sim_s,
            "ik_waypoints": ik_info["waypoints"],
        },
        "timing": {
            "repeats": args.repeats,
            "warmup": args.warmup,
            "clock": "time.perf_counter",
            "order": order,
            "gc": "disabled while timing",
            "wall_s": wall_s,
        },
        "bound": {
            "variants": {n: timing[f"bound: {n}"] for n in BOUND_VARIANTS},
            "chosen": bound_name,
            "final_state_max_abs_diff": equal,
            "batch_final_state_max_abs_diff": batch_equal,
            "us_per_step": 1e3 * bound1["median_ms"] / nstep,
            "us_per_step_min": 1e3 * bound1["min_ms"] / nstep,
        },
        "whole": {
            "one_sample": whole1,
            "batch": wholeB,
            "batch_bound_ms": batch_bound_ms,
            "batch_bound_rows": {b: timing_b[f"bound row {b}"] for b in executed_rows},
        },
        "breakdown": {
            "stages": breakdown,
            "instrumented_total": instrumented_ms,
            "ik_us_per_waypoint": ik_us_per_wp,
            "ik_us_per_waypoint_own": ik_info["us_per_waypoint_own"],
            "physics_us_per_step": phys_us_per_step,
        },
        "rates": rates,
        "memory": memory,
        "memory_error": memory_error,
        "parallel": parallel,
        "parallel_error": parallel_error,
        "profile": profile,
        "targets": targets,
    }

    # table
    def ms(t):
        return f"{t['median_ms']:8.2f} ({t['min_ms']:7.2f})"

    say(
        f"bench_sim: one scene, one demonstration; median (min) of {args.repeats} repeats after {args.warmup} warm-up, "
        f"timed in {order}, ms"
    )
    v = report["machine"]
    say(
        f"machine: Python {v['python']}, numpy {v['numpy']}, mujoco {v['mujoco']}, pinocchio {v['pinocchio']}, "
        f"{v['cpus']} CPUs, {v['platform']}; BLAS threads: " + ", ".join(f"{k}={val}" for k, val in blas_desc.items())
    )
    la = v["loadavg_1min_start_end"]
    say(
        f"load average (1 min) at the start {la[0]:.2f}, at the end {la[1]:.2f} (this run adds about 1, "
        f"and up to {args.processes} during section 6)"
    )
    say(
        f"demo: {report['demo']['generator']}: {inp['recorded_points']} recorded points -> encode_demo "
        "(EncodeOptions()): "
        f"{n_points} plan points at {seq.dt_s * 1e3:g} ms, {len(seq.segments)} segments; inputs built in "
        f"{inputs_s:.2f} s"
    )
    say(
        f"rollout of the fitted parameters: {ik_info['waypoints']} IK waypoints, {nstep} physics steps "
        f"({nstep - settle_steps} moving + {settle_steps} settling) of {m.opt.timestep * 1e3:g} ms = {sim_s:.2f} s "
        "simulated"
    )
    say(
        f"batch: row 0 fitted, rows 1..{args.batch - 1} weights + N(0, {args.w_sigma:g}^2), goals + N(0, "
        f"{args.g_sigma:g}^2) "
        f"(seed {args.seed}): {n_exec} executed, {sum(s['placed'] for s in samples)} placed"
    )
    for s in samples:
        say(
            f"  row {s['row']}: {'executed' if s['executed'] else 'not run '} {'placed' if s['placed'] else '      '} "
            f"steps {s['nstep']:5d} cost {s['cost']:9.3f}  {s['reason'][:90]}"
        )
    say()
    say("== 1. raw bound: the physics alone, same initial state, same control array, same steps ==")
    say(f"{'variant':52} {'ms':>18}  {'us/step':>8}  {'rollouts/s':>10}  {'max|final - whole|':>18}")
    for n in BOUND_VARIANTS:
        t = timing[f"bound: {n}"]
        say(
            f"{n:52} {ms(t)}  {1e3 * t['median_ms'] / nstep:8.1f}  {1e3 / t['median_ms']:10.2f}  {equal[n]:18.1e}"
            + ("  <- bound" if n == bound_name else "")
        )
    say("(docs/design.md, MuJoCo: 22-25 us per step in free space, 32-41 us with contacts)")
    say()
    say("== 2. whole rollouts through SampleEvaluator.evaluate (plan, pre-check, IK, physics, evaluation, cost) ==")
    say(f"{'case':52} {'ms':>18}  {'per rollout ms':>14}  {'rollouts/s':>10}")
    say(
        f"{'1 sample (fitted parameters)':52} {ms(whole1)}  {whole1['median_ms']:14.2f}  "
        f"{rates['whole_rollouts_per_s']:10.2f}"
    )
    say(
        f"{f'batch of {args.batch} ({n_exec} executed)':52} {ms(wholeB)}  "
        f"{wholeB['median_ms'] / max(n_exec, 1):14.2f}  "
        f"{rates['batch_executed_rollouts_per_s']:10.2f}"
    )
    say(
        f"{'  bound of the batch (sum over its executed rows)':52} {batch_bound_ms:8.2f} ({batch_bound_min_ms:7.2f})  "
        f"{batch_bound_ms / max(n_exec, 1):14.2f}  {rates['batch_bound_rollouts_per_s']:10.2f}"
    )
    say(f"(docs/design.md, MuJoCo: a 10 s rollout 0.18-0.20 s on one core; this one simulates {sim_s:.2f} s)")
    say()
    say(
        "== 3. where one whole rollout goes (1 sample; wrappers around the real calls; median (min) of "
        f"{args.repeats}) =="
    )
    total_med = instrumented_ms["median_ms"]
    for k, t in breakdown.items():
        extra = ""
        if k == "IK":
            extra = (
                f"  {ik_us_per_wp:.1f} us per waypoint "
                f"({ik_info['waypoints']}; own clock {ik_info['us_per_waypoint_own']:.1f})"
            )
        elif k.startswith("physics"):
            extra = f"  {phys_us_per_step:.1f} us per step ({nstep})"
        share = "" if k.startswith("  ") else f"{100 * t['median_ms'] / total_med:5.1f} %"
        say(f"{k:52} {ms(t)}  {share:>7}{extra}")
    say(f"{'total (instrumented)':52} {ms(instrumented_ms)}  (uninstrumented {whole1['median_ms']:.2f})")
    say()
    say("== 4. rollouts per second per core (one process) and the ratio to the raw bound ==")
    say(
        f"raw bound ({bound_name}): {rates['bound_rollouts_per_s']:.2f} rollouts/s; whole rollout: "
        f"{rates['whole_rollouts_per_s']:.2f} rollouts/s; ratio {rates['ratio']:.3f} (of mins "
        f"{rates['ratio_of_mins']:.3f}"
        + (
            f"; paired per round: median {rates['paired_ratio_median']:.3f}, range "
            f"{rates['paired_ratio_range'][0]:.3f}-"
            f"{rates['paired_ratio_range'][1]:.3f})"
            if interleave
            else ")"
        )
    )
    say(
        f"batch of {args.batch}: {rates['batch_executed_rollouts_per_s']:.2f} executed rollouts/s "
        f"({rates['batch_samples_per_s']:.2f} samples/s) against {rates['batch_bound_rollouts_per_s']:.2f} for their "
        "physics alone; "
        f"ratio {rates['batch_ratio']:.3f} (of mins {rates['batch_ratio_of_mins']:.3f}"
        + (f"; paired median {rates['batch_paired_ratio_median']:.3f})" if interleave else ")")
    )
    say(
        f"(ratio = whole-rollout rate / raw-bound rate = bound time / whole time; the rest of the rollout would "
        f"have to fit in {1e3 * bound1['median_ms'] * (1 / RATIO_TARGET - 1) / 1e3:.1f} ms for {RATIO_TARGET:g})"
    )
    say()
    say("== 5. worker memory (fresh processes, peak RSS = VmHWM) ==")
    if memory is None:
        say(f"not measured: {memory_error}")
    else:
        say(f"baseline {memory['baseline_cmd']}: {memory['baseline_VmHWM_mb']:.1f} MB")
        for name, s in memory["worker_stages"]:
            say(f"  worker {name:40} VmRSS {s['VmRSS']:7.1f} MB  VmHWM {s['VmHWM']:7.1f} MB")
        say(
            f"worker peak {memory['worker_VmHWM_mb']:.1f} MB (ru_maxrss {memory['worker_ru_maxrss_mb']:.1f} MB), "
            f"{memory['worker_over_baseline_mb']:.1f} MB over the baseline; {memory['executed']} of "
            f"{memory['rollouts']} "
            f"rollouts executed, {memory['placed']} placed"
        )
    say()
    say(
        f"== 6. worker processes in parallel (spawn, one SampleEvaluator each, {args.parallel_rollouts} single-sample "
        f"rollouts each, released at a barrier) =="
    )
    if parallel is None:
        say(f"not measured: {parallel_error}")
    else:
        one_proc = parallel[min(parallel)]["rollouts_per_s"]
        for n, p in parallel.items():
            per = ", ".join(f"{q['rollouts_per_s']:.2f}/s (CPU {100 * q['cpu_share']:.0f} %)" for q in p["per_process"])
            say(
                f"{n} process{'es' if n > 1 else '  '}: {p['rollouts_per_s']:6.2f} rollouts/s in {p['wall_s']:.2f} s "
                f"(x{p['rollouts_per_s'] / one_proc:.2f} of 1 process); per process {per}"
            )
    say()
    say(
        f"== 7. cProfile of {profile['rollouts']} single-sample rollouts "
        f"({1e3 * profile['profiled_s_per_rollout']:.1f} ms "
        f"per rollout under the profiler) =="
    )
    say("cumulative share: " + ", ".join(f"{k} {100 * s:.0f} %" for k, s in profile["cum_share"].items()))
    say("calls per rollout: " + ", ".join(f"{k} {c:.0f}" for k, c in profile["calls_per_rollout"].items()))
    say("top own time:")
    for p in profile["top_own_time"]:
        say(
            f"  {100 * p['own_share']:5.1f} %  (cum {100 * p['cum_share']:5.1f} %)  {p['calls_per_rollout']:8.0f} "
            f"calls  {p['function']}"
        )
    say()
    say("== targets ==")
    for tg in targets:
        val = f"{tg['value']:.1f} MB" if "RSS" in tg["name"] else f"{tg['value']:.3f}"
        say(f"{tg['status']:4}  {tg['name']}  [{val}]")
    say(f"(total wall time: {wall_s:.1f} s)")

    if args.json:
        json.dump(report, sys.stdout, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
