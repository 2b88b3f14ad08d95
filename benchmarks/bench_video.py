#!/usr/bin/env python
"""How long a video of a rollout takes: the bundled clean demonstration's nominal rollout, in process.

Measured in one run, each case --repeats times (median, after one warm-up), the garbage collector off:
1. simulate: the rollout as ``placectl simulate`` runs it (SampleEvaluator, no recording);
2. record: the same rollout on the RecordingSimulator (the states kept);
3. draw: the offscreen frames alone (MuJoCo's renderer, no encoding), with and without shadows;
4. mp4 / webm: the whole video (record, draw, encode with PyAV) into memory;
5. the command line, once each: ``placectl simulate DEMO --json`` with and without ``--video FILE.mp4``
   (wall time of the process: start-up and imports included).
Prints each time, the frames, the video's bytes, the ratio of each to simulate, and the simulated time per
wall second. Usage: python benchmarks/bench_video.py [--repeats 3] [--width 640 --height 480 --fps 30]
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from bench_util import median_s  # noqa: E402

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--fps", type=int, default=30)
    args = parser.parse_args()

    from placectl.cli.sim_cmd import _replay
    from placectl.cli.sim_replay import run_in_worlds
    from placectl.schemas.read_options import ReadOptions
    from placectl.sim.samples import SampleEvaluator
    from placectl.video import VideoSpec, frame_indices
    from placectl.video_render import _images, camera_of, record, recording_evaluator, write_video

    replay = _replay([DEMO], None, None, None, ReadOptions())
    spec = VideoSpec(args.width, args.height, args.fps)
    plain = SampleEvaluator(replay.scene())
    recorder = recording_evaluator(replay)
    rec = record(replay, recorder)
    idx = frame_indices(rec.states[:, 0], spec.fps)
    cam = camera_of(rec, idx, spec)

    def draw(shadows: bool) -> None:
        for _ in _images(rec, idx, cam, VideoSpec(spec.width_px, spec.height_px, spec.fps, shadows)):
            pass

    sizes: dict[str, int] = {}

    def video(ext: str) -> None:
        out = io.BytesIO()
        write_video(record(replay, recorder), out, ext, spec)
        sizes[ext] = len(out.getvalue())

    cases = {
        "simulate": lambda: run_in_worlds(plain, replay, None),
        "record": lambda: record(replay, recorder),
        "draw": lambda: draw(False),
        "draw, shadows": lambda: draw(True),
        "mp4": lambda: video(".mp4"),
        "webm": lambda: video(".webm"),
    }
    print(
        f"clean demo: {rec.duration_s:.3f} s simulated, {len(idx)} frames at {spec.fps} fps, "
        f"{spec.width_px}x{spec.height_px}, MUJOCO_GL={os.environ['MUJOCO_GL']}, {os.cpu_count()} cores"
    )
    times = {}
    for name, fn in cases.items():
        fn()  # warm-up
        times[name] = median_s(fn, args.repeats)
    base = times["simulate"]
    for name, t in times.items():
        extra = f"   {sizes['.' + name] / 1e3:.0f} kB" if "." + name in sizes else ""
        per_frame = f"   {t / len(idx) * 1e3:.1f} ms/frame" if name.startswith("draw") else ""
        print(
            f"{name:14s} {t:7.3f} s   x{t / base:6.1f} simulate   "
            f"{rec.duration_s / t:5.2f} sim s per wall s{per_frame}{extra}"
        )
    cli = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in (("simulate --json", []), ("... --video x.mp4", ["--video", f"{tmp}/x.mp4"])):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "placectl", "simulate", str(DEMO), "--json", *extra],
                check=True,
                capture_output=True,
            )
            cli[name] = time.perf_counter() - t0
    base_cli = cli["simulate --json"]
    for name, t in cli.items():
        print(f"placectl {name:18s} {t:6.2f} s   x{t / base_cli:5.2f}")
    print(f"at {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")


if __name__ == "__main__":
    main()
