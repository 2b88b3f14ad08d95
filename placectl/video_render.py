"""A video of a rollout in its scene: the replay run once as ``placectl simulate`` runs it (the same evaluator,
the same physics: one ``mujoco.rollout`` call), its recorded states drawn by MuJoCo's offscreen renderer every
1/fps s of simulated time (video.py) and encoded by PyAV (video_encode.py).

The physics is untouched: :class:`RecordingSimulator` only keeps the states that rollout.py's rollout returns
anyway, and the frames are drawn afterwards on a separate MjData, so the rollout's placed and cost are those of
``placectl simulate`` without a video. Importable without typer (the web service calls :func:`render_video`);
importing it first sets MUJOCO_GL=egl unless set (as placectl/cli/app.py does): a process that imported mujoco
before must have set MUJOCO_GL itself.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede importing mujoco

from collections.abc import Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import BinaryIO  # noqa: E402

import numpy as np  # noqa: E402

from placectl.cli.sim_replay import Replay, run_in_worlds  # noqa: E402
from placectl.sim.rollout import STATE_SPEC, Simulator  # noqa: E402
from placectl.sim.sample_result import SampleResult  # noqa: E402
from placectl.sim.samples import SampleEvaluator  # noqa: E402
from placectl.sim.scene import PART  # noqa: E402
from placectl.video import (  # noqa: E402
    Camera,
    VideoError,
    VideoSpec,
    check_video_path,
    frame_indices,
    framing,
    video_format,
)
from placectl.video_encode import write_frames  # noqa: E402


class RecordingSimulator(Simulator):
    """A Simulator that keeps its last run's physics states: ``states`` (n_steps, n_state) (mjSTATE_FULLPHYSICS,
    the sim time [s] first), after every physics step; None before a run."""

    states: np.ndarray | None = None

    def _simulate(self, q_plan: np.ndarray, dt_s: float):
        state, sensordata, r = super()._simulate(q_plan, dt_s)
        self.states = state
        return state, sensordata, r


@dataclass(frozen=True)
class Recording:
    """One nominal rollout: its result, the simulator that ran it and the states it recorded (n_steps, n_state)."""

    result: SampleResult
    simulator: RecordingSimulator
    states: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.states[-1, 0] - self.states[0, 0])


@dataclass(frozen=True)
class VideoInfo:
    """What was written: frames, duration_s of simulated time [s], the format's extension, the camera, and the
    rollout's result (placed, cost: those of ``placectl simulate``)."""

    frames: int
    duration_s: float
    ext: str
    spec: VideoSpec
    camera: Camera
    result: SampleResult


def record(replay: Replay, evaluator: SampleEvaluator | None = None) -> Recording:
    """Run ``replay`` in its nominal world on ``evaluator`` (one built on a RecordingSimulator: recording_evaluator;
    None: a new one for the replay's scene) and keep its states; VideoError when the rollout did not run (the
    pre-check refused its end point: there is nothing to show)."""
    evaluator = evaluator or recording_evaluator(replay)
    result = run_in_worlds(evaluator, replay, None)[0]
    return recording_of(evaluator, result)


def recording_evaluator(replay: Replay) -> SampleEvaluator:
    """The evaluator ``placectl simulate`` builds for ``replay`` (default options), on a RecordingSimulator."""
    scene = replay.scene()
    return SampleEvaluator(scene, simulator=RecordingSimulator(scene))


def recording_of(evaluator: SampleEvaluator, result: SampleResult) -> Recording:
    sim = evaluator.simulator
    if not isinstance(sim, RecordingSimulator) or sim.states is None or not result.executed:
        raise VideoError(f"no video: the rollout was not simulated ({result.reason or 'no recording'})")
    return Recording(result, sim, sim.states)


def write_video(recording: Recording, out: Path | BinaryIO, ext: str, spec: VideoSpec | None = None) -> VideoInfo:
    """Draw ``recording`` and encode it into ``out`` (a path, or a seekable binary file) as ``ext`` (.mp4, .webm)."""
    spec = spec or VideoSpec()
    indices = frame_indices(recording.states[:, 0], spec.fps)
    camera = camera_of(recording, indices, spec)
    frames = write_frames(out, ext, spec, _images(recording, indices, camera, spec))
    return VideoInfo(frames, recording.duration_s, ext, spec, camera, recording.result)


def render_video(
    replay: Replay, out: Path | BinaryIO, ext: str | None = None, spec: VideoSpec | None = None
) -> VideoInfo:
    """The video of ``replay``'s nominal rollout into ``out``: a path (its extension gives the format unless
    ``ext``) or a seekable binary file (``ext`` required: '.mp4' or '.webm')."""
    if ext is None:
        if not isinstance(out, Path):
            raise VideoError("a video written to a file object needs its format: ext='.mp4' or '.webm'")
        ext = check_video_path(out)
    else:
        ext = video_format(f"video{ext}")
    return write_video(record(replay), out, ext, spec)


def camera_of(recording: Recording, indices: np.ndarray, spec: VideoSpec) -> Camera:
    """The fixed camera framing the part at every frame and the fixture."""
    import mujoco

    m = recording.simulator.model
    d = mujoco.MjData(m)
    part = m.body(PART).id
    points = []
    for i in indices:
        mujoco.mj_setState(m, d, recording.states[i], STATE_SPEC)
        mujoco.mj_kinematics(m, d)
        points.append(d.xpos[part].copy())
    points.append(np.asarray(recording.simulator.config.jig_pose.pos_m, dtype=float))
    return framing(np.array(points), spec.width_px / spec.height_px)


def _images(recording: Recording, indices: np.ndarray, camera: Camera, spec: VideoSpec) -> Iterator[np.ndarray]:
    import mujoco

    from placectl.render import open_renderer

    m = recording.simulator.model
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, spec.width_px)  # visual only: the physics is done
    m.vis.global_.offheight = max(m.vis.global_.offheight, spec.height_px)
    d = mujoco.MjData(m)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = camera.lookat_m
    cam.distance, cam.azimuth, cam.elevation = camera.distance_m, camera.azimuth_deg, camera.elevation_deg
    renderer = open_renderer(m, spec.height_px, spec.width_px)
    try:
        for i in indices:
            mujoco.mj_setState(m, d, recording.states[i], STATE_SPEC)
            mujoco.mj_forward(m, d)
            renderer.update_scene(d, cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = spec.shadows
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = spec.shadows
            yield renderer.render()
    finally:
        renderer.close()


def note_video(info: VideoInfo, path: Path) -> None:
    """One line on stderr: what was written."""
    import sys

    print(
        f"wrote {path}: {info.frames} frames, {info.duration_s:.2f} s of simulated time at {info.spec.fps} fps, "
        f"{info.spec.width_px}x{info.spec.height_px}",
        file=sys.stderr,
    )
