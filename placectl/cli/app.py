"""``placectl``: the user's command line. Each command module registers itself on ``app``.

``placectl --help`` imports every command module, so a command module imports at its top only typer,
pydantic and light placectl modules; numpy, scipy, the DMP pipeline, MuJoCo, zenoh, matplotlib and the
numpy-backed schemas are imported inside the command that uses them (tests/test_cli_fast.py checks it,
benchmarks/bench_cli.py times it). The help is click's plain rendering: rich's costs ~0.15 s of imports.
"""

from __future__ import annotations

import os
import sys
import traceback

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (--render); must precede importing mujoco

import typer
from typer.exceptions import Abort, Exit, TyperException

from placectl.errors import ExitCode, PlaceError

app = typer.Typer(
    name="placectl",
    help="Teach a UR5 a precision placement from one demonstration.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: rendering it with rich imports ~0.15 s of modules
)


@app.callback()
def _root() -> None:
    """Teach a UR5 a precision placement from one demonstration (see README)."""


def _register() -> None:
    from placectl.cli import (  # noqa: F401  (registers commands)
        encode_cmd,
        export_cmd,
        jobs_cmd,
        learn_cmd,
        result_cmd,
        scene_cmd,
        sim_cmd,
        store_cmd,
        up_cmd,
    )


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; every error becomes one line on stderr and a distinct exit code (README)."""
    _register()
    try:
        rv = app(args=argv, prog_name="placectl", standalone_mode=False)
        code = int(rv) if isinstance(rv, int) else 0
    except PlaceError as err:
        for line in getattr(err, "problems", None) or (str(err),):  # a SceneError: one line per problem
            print(f"placectl: error: {line}", file=sys.stderr)
        code = int(err.exit_code)
    except Abort:
        print("placectl: aborted", file=sys.stderr)
        code = 130
    except Exit as exc:
        code = exc.exit_code
    except TyperException as exc:  # usage errors: bad flags, missing arguments
        print(f"placectl: error: {exc.format_message()}", file=sys.stderr)
        code = int(ExitCode.USAGE)
    except KeyboardInterrupt:
        print("placectl: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:  # the reader went away (placectl watch ... | head): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 0
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, no traceback
        if os.environ.get("PLACE_DEBUG"):
            traceback.print_exc()
        print(
            f"placectl: internal error: {type(exc).__name__}: {exc} (set PLACE_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        code = int(ExitCode.INTERNAL)
    if argv is None:
        sys.exit(code)
    return code
