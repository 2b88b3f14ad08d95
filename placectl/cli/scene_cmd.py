"""``placectl scene check`` and ``placectl scene render``: a scene file checked, and pictured, before it runs."""

from __future__ import annotations

from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.cli.common import note, print_json
from placectl.cli.scene_option import max_scene_bytes
from placectl.errors import ExitCode

scene_app = typer.Typer(help="Scene files: your part and your fixture (README 'Your part, your fixture').")
app.add_typer(scene_app, name="scene", no_args_is_help=True)


@scene_app.command("check")
def check(
    file: Path = typer.Argument(..., help="scene file (YAML or JSON)"),
    as_json: bool = typer.Option(False, "--json", help="print {ok, problems, figures} as JSON on stdout"),
) -> None:
    """Check a scene file before anything runs in it: every problem one line (exit 3), else its figures and ok."""
    from placectl.sim.scene_check import check_path

    report = check_path(file, max_scene_bytes())
    if as_json:
        print_json({"ok": report.ok, "problems": list(report.problems), "figures": report.figures()})
        if not report.ok:
            raise typer.Exit(int(ExitCode.BAD_INPUT))
        return
    report.raise_if_refused()
    for line in report.lines():
        print(line)
    print("ok")


@scene_app.command("render")
def render(
    file: Path = typer.Argument(..., help="scene file (YAML or JSON)"),
    out: Path = typer.Option(..., "-o", "--out", help="PNG to write"),
    demo: Path | None = typer.Option(
        None,
        "--demo",
        help="a demonstration CSV of flange poses (as demo generate writes): draw the part where its first pose "
        "holds it, through the grasp",
    ),
    as_json: bool = typer.Option(False, "--json", help="print what was drawn as JSON on stdout"),
) -> None:
    """A PNG of the part placed in the fixture, the arm holding it (or, with --demo, at the demonstration's
    start). MUJOCO_GL=egl (default) or osmesa."""
    from placectl.cli.scene_render import render_scene

    drawn = render_scene(file, out, demo, max_scene_bytes())
    if as_json:
        print_json(drawn)
    note(f"wrote {out}" + ("" if drawn["held"] else " (the UR5 cannot reach the part there: the arm is at home)"))
