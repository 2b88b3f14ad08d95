"""``placectl simulate`` and ``placectl demo generate``: the simulator, locally."""

from __future__ import annotations

from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.cli.common import build_options, note, parse_floats, print_json, read_demo_file
from placectl.cli.encode_cmd import max_demo_bytes
from placectl.cli.option_flags import option_flags
from placectl.errors import OptionError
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
def simulate(
    demo: Path = typer.Argument(..., help="demonstration CSV"),
    jig_offset_m: str | None = typer.Option(None, "--jig-offset", help="DX,DY,DZ [m]: the jig moved from where it was"),
    split: str | None = typer.Option(None, "--split", help="manual split times [s]"),
    as_json: bool = typer.Option(False, "--json", help="print JSON on stdout"),
    render: Path | None = typer.Option(None, "--render", help="write a PNG of the final state"),
    read: ReadOptions | None = None,
) -> None:
    """Encode DEMO and run its initial DMP sequence in the MuJoCo simulation of the UR5 and the jig."""
    import numpy as np

    from placectl.dmp.pipeline import encode_demo
    from placectl.dmp.pose import POSE_DOFS, is_angle
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.encode import EncodeOptions
    from placectl.sim.samples import SampleEvaluator
    from placectl.sim.scene import JigPose, SceneConfig

    offset = jig_offset(jig_offset_m)
    options = build_options(
        EncodeOptions,
        read=read,
        split_s=parse_floats(split, "--split"),
    )
    limit = max_demo_bytes()
    encoded = encode_demo(read_demo_file(demo, limit), options, source=str(demo), max_bytes=limit)
    seq = sequence_from_model(encoded.sequence)
    scene = SceneConfig(jig_pose=JigPose().moved(offset))
    evaluator = SampleEvaluator(scene)
    result = evaluator.evaluate(seq, np.asarray(encoded.demo.positions), seq.weights()[None], seq.goals()[None])[0]
    if render is not None:
        from placectl.render import render_png

        sim = evaluator.simulator
        render_png(sim.model, sim.data, render, lookat_m=scene.jig_pose.pos_m)
    out = {
        "placed": result.placed,
        "executed": result.executed,
        "ik_fraction": result.ik_fraction,
        "cost": result.cost,
        "segment_costs": result.segment_costs.tolist(),
        "pose_error": dict(zip(POSE_DOFS, [None if np.isnan(v) else float(v) for v in result.pose_error])),
        "peak_force_n": result.peak_force_n,
        "reason": result.reason,
        "jig_offset_m": list(offset),
        "segments": len(seq.segments),
    }
    if as_json:
        print_json(out)
    else:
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
    if render is not None:
        note(f"wrote {render}")
    return 0 if result.placed else 10


@demo_app.command("generate")
def demo_generate(
    variant: str = typer.Option("clean", "--variant", help="clean | noisy | partial | shifted"),
    seed: int = typer.Option(0, "--seed", help="seed of the operator's timing and of the noise"),
    fmt: str = typer.Option("ur", "--format", help="ur (timestamp,x,y,z,rx,ry,rz) | rtde"),
    out: Path = typer.Option(..., "-o", "--out", help="file to write"),
    as_json: bool = typer.Option(False, "--json", help="print what was written as JSON on stdout"),
) -> None:
    """Write a human-like teach-in recording of the placement, made by driving the simulated scene."""
    import numpy as np

    from placectl.dmp.synthetic import write_demo
    from placectl.sim.demo_gen import generate

    if fmt not in ("ur", "rtde"):
        raise OptionError(f"--format must be ur or rtde; got {fmt!r}")
    if seed < 0:
        raise OptionError(f"--seed must be a non-negative integer; got {seed}")
    rng = np.random.default_rng(seed)
    demo = generate(variant, rng)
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
