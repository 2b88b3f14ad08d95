"""``placectl encode`` as a user runs it: output, plots, exit codes, one-line errors, bounded memory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from placectl.cli.app import main
from placectl.dmp.pipeline import encode_demo
from placectl.dmp.plan import Planner
from placectl.dmp.synthetic import human_like_pose, write_demo
from placectl.errors import DemoError, ExitCode
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.encode import EncodeOptions

EXAMPLE = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"


def run_cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MPLBACKEND": "Agg", **(env or {})},
    )


def planned(data: bytes, **opts) -> np.ndarray:
    result = encode_demo(data, EncodeOptions(**opts))
    return Planner.for_sequence(sequence_from_model(result.sequence)).plan(with_acc=False).pos[0]


def test_encode_json_has_segments_dofs_and_rms(tmp_path):
    proc = run_cli(
        "encode", str(EXAMPLE), "--json", "--plot", str(tmp_path / "p.png"), "--out", str(tmp_path / "e.json")
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["dofs"] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert len(out["segments"]) >= 2
    for seg in out["segments"]:
        assert {"start_s", "end_s", "x0", "goal", "tau_s"} <= seg.keys()
        assert seg["end_s"] > seg["start_s"] and len(seg["goal"]) == 6
    for a, b in zip(out["segments"], out["segments"][1:]):
        assert b["start_s"] == pytest.approx(a["end_s"]) and b["x0"] == pytest.approx(a["goal"])
    assert set(out["rms"]) == set(out["dofs"]) and max(out["rms"].values()) < 1e-3
    png = (tmp_path / "p.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    full = json.loads((tmp_path / "e.json").read_text())
    assert len(full["sequence"]["segments"]) == len(out["segments"])


def test_human_output_names_what_reading_did():
    proc = run_cli("encode", str(EXAMPLE))
    assert proc.returncode == 0
    assert "segment 1:" in proc.stdout and "reproduction RMS" in proc.stdout
    assert "rotation-vector sign flips" in proc.stderr and "trimmed" in proc.stderr


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"", "empty"),
        (b"timestamp,x,y,z,rx,ry,rz\n", "no data"),
        (bytes(range(256)) * 40, "not a text"),
        (b"timestamp,x,y,z,rx,ry,rz\n0,0.4,0.1,0.3,3.1,0,0\n0.008,0.4,abc,0.3,3.1,0,0\n", ".csv:3: column 'y'"),
    ],
)
def test_bad_files_exit_3_with_one_line_and_no_traceback(tmp_path, content, expected):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    proc = run_cli("encode", str(path))
    assert proc.returncode == ExitCode.BAD_INPUT
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("placectl: error: ") and str(path) in lines[0]
    assert expected in lines[0].lower()


def test_usage_errors_exit_2_and_missing_file_exits_3(tmp_path):
    assert run_cli("encode", str(EXAMPLE), "--no-such-flag").returncode == ExitCode.USAGE
    missing = run_cli("encode", str(tmp_path / "nope.csv"))
    assert missing.returncode == ExitCode.BAD_INPUT and "no such file" in missing.stderr


def test_file_over_the_size_limit_is_refused_before_reading(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PLACE_MAX_DEMO_BYTES", "1000")
    code = main(["encode", str(EXAMPLE)])
    assert code == ExitCode.BAD_INPUT
    assert "over the limit of 1000 bytes" in capsys.readouterr().err


def test_option_values_out_of_range_are_refused_with_what_is_valid(capsys):
    assert main(["encode", str(EXAMPLE), "--fit", "magic"]) == ExitCode.BAD_INPUT
    assert "'lwr', 'lsq' or 'traj'" in capsys.readouterr().err
    assert main(["encode", str(EXAMPLE), "--split", "3,2"]) == ExitCode.BAD_INPUT
    assert "increasing" in capsys.readouterr().err
    assert main(["encode", str(EXAMPLE), "--split", "400"]) == ExitCode.BAD_INPUT
    assert "outside" in capsys.readouterr().err


def test_manual_split_gives_the_segments_asked_for(capsys):
    assert main(["encode", str(EXAMPLE), "--split", "2.1,4.5,7.0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ends = [s["end_s"] for s in out["segments"]]
    assert len(ends) == 4
    np.testing.assert_allclose(ends[:3], [2.1, 4.5, 7.0], atol=0.004 + 1e-9)  # snapped to the 8 ms grid


def test_a_file_and_its_rotation_vector_flipped_twin_encode_to_the_same_trajectory():
    t, pose = human_like_pose(np.random.default_rng(11))
    plain = write_demo(t, pose, fmt="ur", rng=np.random.default_rng(1), quirks=set())
    flipped = write_demo(t, pose, fmt="ur", rng=np.random.default_rng(1), quirks={"flip"})
    assert plain != flipped
    np.testing.assert_allclose(planned(flipped), planned(plain), atol=1e-9)


@pytest.mark.parametrize("fmt", ["rtde", "rpy", "quat"])
def test_every_format_encodes_to_the_same_trajectory_as_the_ur_file(fmt):
    t, pose = human_like_pose(np.random.default_rng(12))
    ref = planned(write_demo(t, pose, fmt="ur", rng=np.random.default_rng(2), quirks=set()))
    other = planned(write_demo(t, pose, fmt=fmt, rng=np.random.default_rng(2), quirks=set()))
    np.testing.assert_allclose(other, ref, atol=1e-6)


def test_quirky_recording_still_reproduces_the_clean_motion():
    t, pose = human_like_pose(np.random.default_rng(13))
    quirks = {"crlf", "bom", "no_final_newline", "duplicates", "jitter", "flip", "rtde_extra_columns"}
    data = write_demo(t, pose, fmt="rtde", rng=np.random.default_rng(3), quirks=quirks)
    result = encode_demo(data, EncodeOptions())
    assert result.read.duplicates_dropped > 0 and result.read.rotvec_flips > 0
    assert max(result.rms.values()) < 1e-3


@pytest.mark.parametrize("kind", ["one_enormous_line", "binary"])
def test_memory_stays_bounded_on_hostile_files(kind):
    size = 20 * 1024 * 1024
    if kind == "one_enormous_line":
        data = b"timestamp,x,y,z,rx,ry,rz\n" + b"1" * size
    else:
        data = np.random.default_rng(0).integers(0, 256, size, dtype=np.uint8).tobytes()
    tracemalloc.start()
    try:
        with pytest.raises(DemoError):
            encode_demo(data, EncodeOptions())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2 * size, f"peak {peak / 2**20:.1f} MiB for a {size / 2**20:.0f} MiB file"
