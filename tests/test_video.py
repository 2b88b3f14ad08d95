"""Videos of a rollout (placectl/video.py, video_render.py, ``placectl simulate --video``): real MuJoCo offscreen
rendering, real PyAV encoding, decoded back with PyAV. The bundled clean demonstration (7.8 s of simulated time)
at a low size and frame rate in process; the CLI at its defaults (640x480, 30 fps)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest

from placectl.errors import ExitCode
from placectl.video import VideoError, VideoSpec, frame_count, frame_indices, framing, video_format

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
SMALL = VideoSpec(width_px=160, height_px=120, fps=5)


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "placectl", *args], capture_output=True, text=True, timeout=timeout)


def decoded(source) -> tuple[str, str, list[np.ndarray]]:
    """(codec name, pixel format, the frames as (h, w, 3) uint8) of a video file or file object."""
    with av.open(source) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        return stream.codec_context.name, stream.codec_context.pix_fmt, frames


def test_frames_every_one_over_fps_of_sim_time() -> None:
    times = np.arange(1, 1001) * 0.002  # 2 ms physics steps after t = 0: 0.002 .. 2.0 s
    idx = frame_indices(times, 10)
    assert len(idx) == frame_count(times[-1] - times[0], 10) == 20  # 0.002, 0.102, ... 1.902 s
    assert idx[0] == 0 and np.allclose(times[idx] - times[0], np.arange(20) * 0.1)
    assert frame_count(2.0, 30) == 61 and frame_count(0.0, 30) == 1
    assert list(frame_indices(np.array([0.0, 0.05, 0.5]), 4)) == [0, 1, 2]  # the last state at or before each


def test_the_camera_frames_every_point() -> None:
    points = np.array([[0.3, -0.2, 0.1], [0.6, 0.1, 0.4], [0.45, 0.0, 0.2]])
    cam = framing(points, aspect=4 / 3)
    centre = np.asarray(cam.lookat_m)
    assert np.allclose(centre, [0.45, -0.05, 0.25])
    half_fov = np.radians(45.0) / 2  # the narrower (vertical) view must hold the bounding sphere
    assert np.max(np.linalg.norm(points - centre, axis=1)) <= cam.distance_m * np.sin(half_fov)
    assert framing(points[:1], aspect=1.0).distance_m == 0.3  # a single point: the nearest distance


def test_formats_and_sizes_are_checked() -> None:
    assert video_format("a/B.MP4") == ".mp4" and video_format("x.webm") == ".webm"
    for bad in ("x.avi", "x", "x.mp4.gz"):
        with pytest.raises(VideoError, match="must end in .mp4 or .webm"):
            video_format(bad)
    with pytest.raises(VideoError, match="even number"):
        VideoSpec(width_px=161)
    with pytest.raises(VideoError, match="fps"):
        VideoSpec(fps=0)


def test_mp4_and_webm_of_the_clean_demo_decode_back(tmp_path: Path) -> None:
    from placectl.cli.sim_cmd import _replay
    from placectl.cli.sim_replay import run_in_worlds
    from placectl.schemas.read_options import ReadOptions
    from placectl.sim.samples import SampleEvaluator
    from placectl.video_render import record, write_video

    replay = _replay([DEMO], None, None, None, ReadOptions())
    recording = record(replay)
    plain = run_in_worlds(SampleEvaluator(replay.scene()), replay, None)[0]  # without recording
    assert recording.result.placed and plain.placed
    assert recording.result.cost == plain.cost and np.array_equal(recording.result.pose_error, plain.pose_error)
    expected = frame_count(recording.duration_s, SMALL.fps)
    assert 7.0 < recording.duration_s < 9.0 and expected == 39

    mp4 = tmp_path / "clean.mp4"
    webm = io.BytesIO()
    for out, ext, codec in ((mp4, ".mp4", "h264"), (webm, ".webm", "vp9")):
        info = write_video(recording, out, ext, SMALL)
        assert info.frames == expected
        if isinstance(out, io.BytesIO):
            out.seek(0)
        name, pix_fmt, frames = decoded(out)
        assert (name, pix_fmt, len(frames)) == (codec, "yuv420p", expected)
        assert frames[0].shape == (120, 160, 3)
        assert all(f.mean() > 20 for f in frames)  # lit, not black
        first, last = frames[0].astype(int), frames[-1].astype(int)
        assert np.abs(last - first).mean() > 5  # the arm moved the part into the fixture
        changes = [np.abs(frames[i + 1].astype(int) - frames[i]).mean() for i in range(len(frames) - 1)]
        assert sum(c > 0.5 for c in changes) >= expected // 3  # it moves over time, not in one jump


def test_simulate_with_a_video_places_as_without(tmp_path: Path) -> None:
    plain = cli("simulate", str(DEMO), "--json")
    video = tmp_path / "clean.webm"
    with_video = cli("simulate", str(DEMO), "--json", "--video", str(video))
    assert plain.returncode == 0 and with_video.returncode == 0, with_video.stderr
    assert json.loads(with_video.stdout) == json.loads(plain.stdout)
    assert f"wrote {video}" in with_video.stderr
    name, pix_fmt, frames = decoded(video)
    assert (name, pix_fmt, frames[0].shape) == ("vp9", "yuv420p", (480, 640, 3))
    assert len(frames) == frame_count(7.792, 30) == 234  # the clean demo's rollout: 7.792 s of physics steps


@pytest.mark.parametrize(
    "path, says",
    [
        ("clip.avi", "must end in .mp4 or .webm"),
        ("no-such-dir/clip.mp4", "no such directory"),
    ],
)
def test_a_bad_video_path_is_one_line_and_exit_3(tmp_path: Path, path: str, says: str) -> None:
    got = cli("simulate", str(DEMO), "--video", str(tmp_path / path))
    assert got.returncode == ExitCode.BAD_INPUT, got.stderr
    assert says in got.stderr and len(got.stderr.strip().splitlines()) == 1, got.stderr
    assert got.stdout == ""  # refused before the simulation ran


def test_video_of_random_worlds_is_refused() -> None:
    got = cli("simulate", str(DEMO), "--video", "x.mp4", "--mass-tolerance", "0.1")
    assert got.returncode == ExitCode.BAD_INPUT and "--video shows the nominal world" in got.stderr, got.stderr


def test_render_video_imports_without_typer() -> None:
    code = "import sys, placectl.video_render; assert 'typer' not in sys.modules, 'typer imported'"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).returncode == 0
