"""``placectl learn``: a learning job run locally (no Zenoh), with progress and outputs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.cli.common import build_options, note, parse_floats, print_json, read_demo_file
from placectl.cli.encode_cmd import max_demo_bytes, read_options
from placectl.cli.sim_cmd import jig_offset
from placectl.errors import ExitCode, OptionError

MAX_ITERATIONS = 100_000


class ProgressPrinter:
    """One updating line on a terminal, plain lines otherwise; always on stderr."""

    def __init__(self, stream=None) -> None:
        stream = sys.stderr if stream is None else stream  # looked up per call: stderr may be replaced (tests)
        self.stream, self.tty = stream, stream.isatty()

    def __call__(self, p) -> None:
        line = (
            f"iteration {p.iteration:4d}  rollouts {p.rollouts:5d}  best {p.best_cost:10.3f}  "
            f"current {p.current_cost:10.3f}  placed {'yes' if p.placed else 'no '}  "
            f"sigma w {p.sigma_norms['weights']:.3g} g {p.sigma_norms['goals']:.3g}"
        )
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


class StopOnInterrupt:
    """The first Ctrl-C asks the search to stop after the current iteration (outputs are still
    written); a second one aborts."""

    def __init__(self) -> None:
        import signal

        self.requested = False
        self._previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\nstopping after this iteration (Ctrl-C again to abort)", file=sys.stderr)

    def __call__(self) -> bool:
        return self.requested

    def restore(self) -> None:
        import signal

        signal.signal(signal.SIGINT, self._previous)


@app.command()
def learn(
    demo: Path = typer.Argument(..., help="demonstration CSV"),
    optimizer: str = typer.Option("cma", "--optimizer", help="thesis | thesis-basic | pgpe | cma"),
    iterations: int = typer.Option(150, "--iterations", help="iteration budget"),
    budget: int | None = typer.Option(300, "--budget", help="rollout budget"),
    seed: int = typer.Option(0, "--seed", help="seed of the search: the same seed gives the same result"),
    jig_offset_m: str | None = typer.Option(
        None, "--jig-offset", help="DX,DY,DZ [m]: the jig moved since the demonstration"
    ),
    workers: int = typer.Option(1, "--workers", help="processes for rollouts"),
    smooth: float | None = typer.Option(0.6, "--smooth", help="Savitzky-Golay window [s] before encoding; 0 = off"),
    jig_frame: bool = typer.Option(True, "--jig-frame/--no-jig-frame", help="goals move with the jig"),
    known_target: bool = typer.Option(
        True, "--known-target/--no-known-target", help="the last goal is the jig's placed pose"
    ),
    shaping: float = typer.Option(
        1.0, "--shaping", help="weight of the dense placement cost; 0 = the thesis's binary cost"
    ),
    subspace: str = typer.Option("goals", "--subspace", help="what pgpe / cma learn: all | goals | last"),
    keep_going: bool = typer.Option(False, "--keep-going", help="do not stop at the first placement"),
    target_cost: float | None = typer.Option(None, "--target-cost", help="stop once the best cost is at or below this"),
    split: str | None = typer.Option(None, "--split", help="manual split times [s]"),
    as_json: bool = typer.Option(False, "--json", help="print JSON on stdout"),
    out: Path | None = typer.Option(None, "--out", help="directory for the learned DMPs, history and plots"),
) -> None:
    """Improve the demonstration's DMPs by policy search in the simulation, locally."""
    import numpy as np

    from placectl.schemas.encode import EncodeOptions
    from placectl.search.job import JobSpec, run_job
    from placectl.search.loop import LearnConfig
    from placectl.search.optimizers import OPTIMIZERS, SUBSPACES
    from placectl.search.problem import Switches

    if optimizer not in OPTIMIZERS:
        raise OptionError(f"--optimizer must be one of {', '.join(OPTIMIZERS)}; got {optimizer!r}")
    if subspace not in SUBSPACES:
        raise OptionError(f"--subspace must be one of {', '.join(SUBSPACES)}; got {subspace!r}")
    if not 0 <= iterations <= MAX_ITERATIONS:
        raise OptionError(f"--iterations must be between 0 and {MAX_ITERATIONS}; got {iterations}")
    if budget is not None and not 1 <= budget <= 10 * MAX_ITERATIONS:
        raise OptionError(f"--budget must be between 1 and {10 * MAX_ITERATIONS} rollouts; got {budget}")
    if not 1 <= workers <= 64:
        raise OptionError(f"--workers must be between 1 and 64; got {workers}")
    if seed < 0:
        raise OptionError(f"--seed must be a non-negative integer; got {seed}")
    if target_cost is not None and not (np.isfinite(target_cost) and target_cost >= 0):
        raise OptionError(f"--target-cost must be a finite number >= 0; got {target_cost}")
    if not (np.isfinite(shaping) and shaping >= 0) or (
        smooth is not None and not (np.isfinite(smooth) and 0 <= smooth <= 5)
    ):
        raise OptionError("--shaping must be >= 0 and --smooth between 0 and 5 s")
    encode = build_options(
        EncodeOptions,
        read=read_options("auto", "m", "rad", "s", None, None, None, False),
        split_s=parse_floats(split, "--split"),
    )
    spec = JobSpec(
        encode=encode,
        switches=Switches(smooth_s=smooth or None, jig_frame=jig_frame, known_target=known_target, shaping=shaping),
        config=LearnConfig(
            optimizer=optimizer,
            max_iterations=iterations,
            max_rollouts=budget,
            stop_on_placed=not keep_going,
            target_cost=target_cost,
        ),
        subspace=subspace,
        jig_offset_m=jig_offset(jig_offset_m),
        seed=seed,
        workers=workers,
    )
    printer = ProgressPrinter()
    limit = max_demo_bytes()
    stop = StopOnInterrupt()
    try:
        job = run_job(read_demo_file(demo, limit), spec, source=str(demo), on_progress=printer, should_stop=stop)
    finally:
        stop.restore()
        printer.close()
    r = job.result
    summary = {
        "placed": bool(job.learned_rollout.placed),
        "best_cost": r.best_cost,
        "iterations": r.iterations,
        "rollouts": r.rollouts,
        "first_placed_rollout": r.first_placed_rollout,
        "stopped_because": r.stopped_because,
        "optimizer": optimizer,
        "seed": seed,
        "reason": job.learned_rollout.reason,
    }
    if out is not None:
        write_outputs(out, job, summary)
    if as_json:
        print_json(summary)
    else:
        print(
            f"placed: {'yes' if summary['placed'] else 'no'}   best cost {r.best_cost:.3f}   {r.iterations} iterations, "
            f"{r.rollouts} rollouts   first placed at rollout {r.first_placed_rollout}   ({r.stopped_because})"
        )
        if job.learned_rollout.reason:
            print(f"why not placed: {job.learned_rollout.reason}")
    if out is not None:
        note(f"wrote {out}/learned.json, history.json, result.json, trajectories.png, cost.png")
    return 0 if summary["placed"] else int(ExitCode.NOT_PLACED)


def write_outputs(out: Path, job, summary: dict) -> None:
    from placectl.plots import plot_cost_history, plot_learned
    from placectl.schemas.convert_dmp import sequence_to_model
    from placectl.search.job import progress_dict

    out.mkdir(parents=True, exist_ok=True)
    (out / "learned.json").write_text(sequence_to_model(job.learned).model_dump_json(indent=1))
    (out / "initial.json").write_text(sequence_to_model(job.initial).model_dump_json(indent=1))
    (out / "history.json").write_text(json.dumps([progress_dict(p) for p in job.result.history], indent=1))
    (out / "result.json").write_text(json.dumps(summary, indent=1))
    plot_learned(job.problem.demo_pose, job.initial, job.learned, out / "trajectories.png")
    plot_cost_history(job.result.history, out / "cost.png")
