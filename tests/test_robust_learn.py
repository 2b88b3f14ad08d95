"""Robust learning locally, with real MuJoCo: the same result with 1 or 2 pool processes, a nominal job bitwise
the plain search, the validation reported in the result files, ``simulate --result`` replaying a learned
result in the validation's own worlds, and bad options refused in one line (exit 3) before anything runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from placectl.cli.app import main
from placectl.cli.result_files import read_result_file, write_result_files
from placectl.errors import ExitCode
from placectl.schemas.options import JobOptions
from placectl.search.job import new_run, problem_of, result_of, run_job, spec_from_options
from placectl.search.local_eval import LocalEvaluator

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"
DEMO = EXAMPLES / "demo_clean.csv"
# two worlds per candidate, one generation after the fit (2 + 10 x 2 rollouts), 3 validation worlds per scale
ROBUST = JobOptions(
    jig_tolerance=(2.0, 1.0, 0.3),
    friction_tolerance=0.2,
    worlds=2,
    risk="cvar:0.5",
    budget=22,
    keep_going=True,
    validation_worlds=3,
    seed=4,
)


@pytest.fixture(scope="module")
def robust_runs() -> dict:
    data = DEMO.read_bytes()
    return {workers: run_job(data, spec_from_options(ROBUST, workers=workers)) for workers in (1, 2)}


def test_a_robust_learn_gives_the_same_result_with_one_or_two_processes(robust_runs: dict) -> None:
    a, b = robust_runs[1], robust_runs[2]
    assert a.result.rollouts == b.result.rollouts == 22 and [p.rollouts for p in a.result.history] == [2, 22]
    assert a.result.history == b.result.history and (a.result.best_theta == b.result.best_theta).all()
    assert a.result.best_share == b.result.best_share and a.robustness == b.robustness
    r = a.robustness
    assert r.validation_worlds == 3 and r.rollouts == 12 and [s for s, _ in r.envelope] == [0.5, 1.0, 1.5, 2.0]
    assert r.train_placed_share == a.result.best_share and r.peak_force_n_p95 > 0


def test_the_result_files_report_the_robustness_and_simulate_replays_the_validation_worlds(
    robust_runs: dict, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    job = robust_runs[1]
    spec = spec_from_options(ROBUST)
    doc = result_of(job, spec)
    write_result_files(tmp_path, doc)
    back = read_result_file(tmp_path).robustness
    assert back is not None and back.validation_placed_share == job.robustness.validation_placed_share
    assert [(e.scale, e.placed_share) for e in back.envelope] == list(job.robustness.envelope)

    flags = ["--jig-tolerance", "2,1,0.3", "--friction-tolerance", "0.2", "--worlds", "3", "--seed", "4"]
    code = main(["simulate", "--result", str(tmp_path), *flags, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["placed_share"] == back.validation_placed_share  # the validation's own worlds, replayed
    assert code == (0 if out["placed_share"] == 1.0 else ExitCode.NOT_PLACED) and len(out["rows"]) == 3
    assert {"perturbation", "placed", "reason", "jig_dx_m", "friction_scale"} <= out["rows"][0].keys()
    assert all(row["reason"] == "" for row in out["rows"] if row["placed"])

    code = main(["simulate", "--result", str(tmp_path / "result.json")])
    text = capsys.readouterr().out
    assert text.startswith("placed: yes" if code == 0 else "placed: no")  # no tolerance: the nominal world


def test_a_nominal_job_is_bitwise_the_plain_search() -> None:
    options = JobOptions(budget=11, keep_going=True, seed=2)
    spec = spec_from_options(options)
    assert spec.robust.nominal and spec.config.worlds_per_sample == 1 and spec.config.max_rollouts == 11
    data = (EXAMPLES / "demo_partial.csv").read_bytes()
    job = run_job(data, spec)
    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import encode_options_of

    problem = problem_of(encode_demo(data, encode_options_of(spec)), spec)
    plain = new_run(problem, spec).run(LocalEvaluator(problem))  # the search without robust.py
    assert job.result.history == plain.history and np.array_equal(job.result.best_theta, plain.best_theta)
    assert job.robustness is None and result_of(job, spec).robustness is None


@pytest.mark.parametrize(
    "args, message",
    [
        (("--jig-tolerance", "-1,0,0"), "--jig-tolerance: must be XY_MM,Z_MM,YAW_DEG with XY and Z from 0 to 20 mm"),
        (("--jig-tolerance", "21,0,0"), "from 0 to 20 mm and YAW from 0 to 10 deg"),
        (("--jig-tolerance", "1,1,11"), "YAW from 0 to 10 deg"),
        (("--jig-tolerance", "a,b,c"), "--jig-tolerance expects comma-separated numbers like 2,1,0.5"),
        (("--jig-tolerance", "1,2"), "XY and Z from 0 to 20 mm"),
        (("--friction-tolerance", "abc"), "--friction-tolerance must be a number between 0 and 0.9; got 'abc'"),
        (("--friction-tolerance", "0.95"), "--friction-tolerance must be between 0 and 0.9"),
        (("--mass-tolerance", "-0.1"), "--mass-tolerance must be between 0 and 0.9"),
        (("--mass-tolerance", "nan"), "--mass-tolerance must be a number between 0 and 0.9"),
        (("--worlds", "0"), "--worlds must be between 1 and 1024; got '0'"),
        (("--worlds", "2000"), "--worlds must be between 1 and 1024"),
        (("--worlds", "two"), "--worlds must be an integer between 1 and 1024"),
        (("--risk", "cvar:1.5"), "--risk: must be mean or cvar:A with 0 < A <= 1"),
        (("--risk", "worst"), "--risk: must be mean or cvar:A with 0 < A <= 1"),
        (("--placed-share", "0"), "--placed-share must be more than 0 and at most 1"),
        (("--validation-worlds", "-1"), "--validation-worlds must be between 0 and 10000"),
        (("--force-limit", "0"), "--force-limit must be more than 0 and at most 1000"),
    ],
)
def test_bad_robust_options_are_refused_in_one_line(
    args: tuple[str, ...], message: str, capsys: pytest.CaptureFixture
) -> None:
    code = main(["learn", str(DEMO), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == ExitCode.BAD_INPUT and len(err) == 1 and message in err[0], err


@pytest.mark.parametrize(
    "args, message",
    [
        ((), "simulate takes a DEMO file or --result PATH (one of the two)"),
        (("--result", "no/such/dir"), "no such result file"),
        (("--result", "{demo}", "--worlds", "0", "--jig-tolerance", "1,0,0"), "--worlds must be between 1 and 10000"),
        (("--result", "{demo}", "--friction-tolerance", "2"), "--friction-tolerance must be between 0 and 0.9"),
        (("{demo}", "--result", "{demo}"), "one of the two"),
    ],
)
def test_simulate_refuses_bad_replays_in_one_line(args, message, capsys: pytest.CaptureFixture) -> None:
    code = main(["simulate", *(a.format(demo=DEMO) for a in args)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == ExitCode.BAD_INPUT and len(err) == 1 and message in err[0], err
