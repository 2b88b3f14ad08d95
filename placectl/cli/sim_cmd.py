"""``placectl simulate`` and ``placectl demo generate``: the simulator, locally (simulate's worlds and
learned results: sim_replay.py)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.cli.common import build_options, note, parse_floats, print_json, read_demo_files
from placectl.cli.encode_cmd import max_demo_bytes
from placectl.cli.option_flags import option_flags
from placectl.cli.scene_option import SCENE_OPTION, load_scene_option
from placectl.errors import OptionError
from placectl.schemas.options import MAX_SEED, MAX_VALIDATION_WORLDS, Tolerances
from placectl.schemas.orientation import ORIENTATION_HELP
from placectl.schemas.read_options import ReadOptions

demo_app = typer.Typer(help="Demonstrations to learn from.", no_args_is_help=True)
app.add_typer(demo_app, name="demo")

MAX_JIG_OFFSET_M = 0.2


def jig_offset(text: str | None) -> tuple[float, float, float]:
    values = parse_floats(text, "--jig-offset", count=3, example="0.02,0,0") or [0.0, 0.0, 0.0]
    if max(abs(v) for v in values) > MAX_JIG_OFFSET_M:
        raise OptionError(f"--jig-offset components must be within +-{MAX_JIG_OFFSET_M} m; got {text!r}")
    return (values[0], values[1], values[2])


@app.command()
@option_flags(ReadOptions, param="read")
@option_flags(Tolerances, param="tolerances")
def simulate(
    demo: list[Path] | None = typer.Argument(
        None, help="demonstration CSV, or several of one task encoded as one (or --result)"
    ),
    result_path: Path | None = typer.Option(
        None, "--result", help="replay a learned result: result.json or its directory (learn --out, result --out)"
    ),
    jig_offset_m: str | None = typer.Option(
        None, "--jig-offset", help="DX,DY,DZ [m]: the jig moved from where it was (--result: the job's own)"
    ),
    split: str | None = typer.Option(None, "--split", help="manual split times [s]"),
    orientation: str | None = typer.Option(
        None, "--orientation", help=f"auto (default) | rpy | quat: {ORIENTATION_HELP}"
    ),
    worlds: int = typer.Option(20, "--worlds", help="random worlds drawn from the tolerances (none declared: 1)"),
    seed: int = typer.Option(0, "--seed", help="seed of the worlds (a job's seed and --worlds M: its validation's)"),
    as_json: bool = typer.Option(False, "--json", help="print JSON on stdout"),
    render: Path | None = typer.Option(None, "--render", help="write a PNG of the final state (nominal world)"),
    video: Path | None = typer.Option(
        None, "--video", help="write a video of the rollout (nominal world): FILE.mp4 (H.264) or FILE.webm (VP9)"
    ),
    scene: Path | None = SCENE_OPTION,
    read: ReadOptions | None = None,
    tolerances: Tolerances | None = None,
) -> None:
    """Run a demonstration's encoded DMPs, or a learned result's (--result), in the MuJoCo simulation of the
    UR5 and the jig: in the nominal world, or with tolerances in --worlds random worlds (exit 0 when every
    world placed, 10 when not)."""

    from placectl.cli.sim_replay import print_world_rows, world_rows
    from placectl.search.robust import uncertainty_of
    from placectl.sim.samples import SampleEvaluator

    demo = demo or None  # typer gives [] for no file
    if (demo is None) == (result_path is None):
        raise OptionError("simulate takes a DEMO file or --result PATH (one of the two)")
    if not 1 <= worlds <= MAX_VALIDATION_WORLDS:
        raise OptionError(f"--worlds must be between 1 and {MAX_VALIDATION_WORLDS}; got {worlds}")
    if not 0 <= seed <= MAX_SEED:
        raise OptionError(f"--seed must be between 0 and {MAX_SEED}; got {seed}")
    uncertainty = uncertainty_of(tolerances)
    if render is not None and not uncertainty.nominal:
        raise OptionError("--render draws the nominal world: leave out the tolerances to use it")
    if video is not None:
        if not uncertainty.nominal:
            raise OptionError("--video shows the nominal world: leave out the tolerances to use it")
        from placectl.video import check_video_path

        check_video_path(video)
    replay = _replay(demo, result_path, jig_offset_m, split, read, orientation)
    scene_file = load_scene_option(scene)
    if scene_file is not None:
        replay = dataclasses.replace(replay, scene_file=scene_file)
    if video is not None:
        from placectl.video_render import recording_evaluator

        evaluator = recording_evaluator(replay)  # the same evaluator, keeping the rollout's states
    else:
        evaluator = SampleEvaluator(replay.scene())
    if not uncertainty.nominal:
        out = world_rows(uncertainty, worlds, seed, evaluator, replay)
        print_json(out) if as_json else print_world_rows(out)
        return 0 if out["placed_share"] == 1.0 else 10
    result = _nominal(evaluator, replay, as_json)
    if render is not None:
        from placectl.render import render_png

        sim = evaluator.simulator
        render_png(sim.model, sim.data, render, lookat_m=evaluator.simulator.config.jig_pose.pos_m)
        note(f"wrote {render}")
    if video is not None:
        from placectl.video import check_video_path
        from placectl.video_render import note_video, recording_of, write_video

        note_video(write_video(recording_of(evaluator, result), video, check_video_path(video)), video)
    return 0 if result.placed else 10


def _replay(
    demo: list[Path] | None,
    result_path: Path | None,
    jig_offset_m: str | None,
    split: str | None,
    read,
    orientation=None,
):
    """What to run: the demonstration's encoding, or the learned result's sequence."""
    import numpy as np

    from placectl.cli.sim_replay import Replay, replay_of_result
    from placectl.dmp.pipeline import encode_demos
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.encode import EncodeOptions

    offset = None if jig_offset_m is None else jig_offset(jig_offset_m)
    if result_path is not None:
        if split is not None or orientation is not None or read != ReadOptions():
            raise OptionError("--split, --orientation and the reading options apply to a DEMO file, not to --result")
        return replay_of_result(result_path, offset)
    options = build_options(EncodeOptions, read=read, split_s=parse_floats(split, "--split"), orientation=orientation)
    limit = max_demo_bytes()
    encoded = encode_demos(read_demo_files(demo, limit), options, max_bytes=limit)
    seq = sequence_from_model(encoded.sequence)
    name = ", ".join(str(d) for d in demo)
    return Replay(seq, np.asarray(encoded.demo.positions), None, offset or (0.0, 0.0, 0.0), name)


def _nominal(evaluator, replay, as_json: bool):
    """The replay in the nominal world, printed (as JSON, or a summary); its SampleResult."""
    import numpy as np

    from placectl.cli.sim_replay import run_in_worlds, world_row
    from placectl.dmp.pose import POSE_DOFS, is_angle
    from placectl.sim.worlds import NOMINAL_WORLD

    result = run_in_worlds(evaluator, replay, None)[0]
    out = {
        "placed": result.placed,
        "executed": result.executed,
        "ik_fraction": result.ik_fraction,
        "cost": result.cost,
        "segment_costs": result.segment_costs.tolist(),
        "pose_error": dict(zip(POSE_DOFS, [None if np.isnan(v) else float(v) for v in result.pose_error])),
        "peak_force_n": result.peak_force_n,
        "reason": result.reason,
        "jig_offset_m": list(replay.jig_offset_m),
        "segments": len(replay.sequence.segments),
        "source": replay.source,
        "placed_share": float(result.placed),
        "rows": [world_row(0, NOMINAL_WORLD, result)],
    }
    if as_json:
        print_json(out)
        return result
    err = result.pose_error
    print(
        f"placed: {'yes' if result.placed else 'no'}   executed: {'yes' if result.executed else 'no'}   "
        f"ik_fraction: {result.ik_fraction:.3f}   cost: {result.cost:.3f}   peak force: {result.peak_force_n:.1f} N"
    )
    if result.executed:
        print(
            "pose error in the jig frame: "
            + "  ".join(
                f"{k} {v * (1 if is_angle(i) else 1e3):+.2f} {'rad' if is_angle(i) else 'mm'}"
                for i, (k, v) in enumerate(zip(POSE_DOFS, err))
            )
        )
    if result.reason:
        print(f"why not placed: {result.reason}")
    return result


@demo_app.command("generate")
def demo_generate(
    variant: str = typer.Option("clean", "--variant", help="clean | noisy | partial | shifted"),
    seed: int = typer.Option(0, "--seed", help="seed of the operator's timing and of the noise"),
    fmt: str = typer.Option("ur", "--format", help="ur (timestamp,x,y,z,rx,ry,rz) | rtde"),
    out: Path = typer.Option(..., "-o", "--out", help="file to write"),
    as_json: bool = typer.Option(False, "--json", help="print what was written as JSON on stdout"),
    scene: Path | None = SCENE_OPTION,
) -> None:
    """Write a human-like teach-in recording of the placement, made by driving the simulated scene (the scene
    file's operator keyframes)."""
    import numpy as np

    from placectl.dmp.synthetic import write_demo
    from placectl.sim.demo_gen import generate

    if fmt not in ("ur", "rtde"):
        raise OptionError(f"--format must be ur or rtde; got {fmt!r}")
    if seed < 0:
        raise OptionError(f"--seed must be a non-negative integer; got {seed}")
    rng = np.random.default_rng(seed)
    from placectl.sim.scene import SceneConfig

    scene_file = load_scene_option(scene)
    demo = generate(variant, rng, None if scene_file is None else SceneConfig(scene=scene_file))
    quirks = {"flip"} if fmt == "ur" else {"duplicates", "rtde_extra_columns"}
    data = write_demo(demo.t_s, demo.pose, fmt=fmt, rng=rng, quirks=quirks)
    out.write_bytes(data)
    for line in demo.notes:
        note(f"note: {line}")
    note(f"wrote {out}: {variant}, {demo.t_s[-1]:.2f} s at 125 Hz, {fmt} format")
    if as_json:
        print_json(
            {
                "out": str(out),
                "variant": variant,
                "seed": seed,
                "format": fmt,
                "duration_s": float(demo.t_s[-1]),
                "samples": int(demo.t_s.shape[0]),
                "bytes": len(data),
                "jig_offset_m": [float(v) for v in demo.jig_offset_m],
                "notes": list(demo.notes),
            }
        )
