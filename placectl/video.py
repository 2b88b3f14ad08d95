"""Which frames a rollout video shows, where its camera stands and how its file is encoded: pure logic, no
MuJoCo and no encoder (the rendering: video_render.py; the encoding: video_encode.py).

A video samples the rollout's recorded physics states every 1/fps s of simulated time (the state at or just
before each frame time), from the first recorded step to the last (the release and the settling included),
seen by one fixed camera that frames everything the part and the fixture pass through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placectl.errors import InputError

# extension: (PyAV container format, codec, pixel format). yuv420p: the pixel format browsers decode.
FORMATS = {".mp4": ("mp4", "libx264", "yuv420p"), ".webm": ("webm", "libvpx-vp9", "yuv420p")}
MAX_SIDE_PX = 1920
MAX_FPS = 120
FOVY_DEG = 45.0  # MuJoCo's free camera's vertical field of view (the model's vis.global.fovy default)
AZIMUTH_DEG, ELEVATION_DEG = 135.0, -30.0  # the view of render.py's pictures


class VideoError(InputError):
    """A video that cannot be made as asked (format, size, path): exit 3 (BAD_INPUT)."""


@dataclass(frozen=True)
class VideoSpec:
    """width_px, height_px: even (yuv420p halves the chroma); fps: frames per second of simulated time;
    shadows: MuJoCo's shadows and floor reflection (software GL draws a frame ~9x slower with them: 0.15 s
    against 0.016 s at 640x480 here, docs/video.md)."""

    width_px: int = 640
    height_px: int = 480
    fps: int = 30
    shadows: bool = False

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            side = getattr(self, name)
            if not (16 <= side <= MAX_SIDE_PX and side % 2 == 0):
                raise VideoError(f"video {name} must be an even number from 16 to {MAX_SIDE_PX}; got {side}")
        if not 1 <= self.fps <= MAX_FPS:
            raise VideoError(f"video fps must be from 1 to {MAX_FPS}; got {self.fps}")


@dataclass(frozen=True)
class Camera:
    """A fixed free camera: lookat_m (3,) in the world frame [m], distance_m [m], azimuth and elevation [deg]."""

    lookat_m: tuple[float, float, float]
    distance_m: float
    azimuth_deg: float = AZIMUTH_DEG
    elevation_deg: float = ELEVATION_DEG


def video_format(path: Path | str) -> str:
    """The file's extension, lower case, when it names a format we write (.mp4, .webm); else VideoError."""
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise VideoError(
            f"{path}: a video file must end in {' or '.join(FORMATS)} (MP4 H.264 or WebM VP9); got {ext or 'none'!r}"
        )
    return ext


def check_video_path(path: Path) -> str:
    """The format's extension of a video file to be written at ``path``; VideoError (one line) when the
    extension is not .mp4/.webm or the file cannot be written there (no such directory, not writable, a directory)."""
    ext = video_format(path)
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise VideoError(f"{path}: is a directory; give a file name ending in {ext}")
    if not parent.is_dir():
        raise VideoError(f"{path}: cannot write the video: no such directory {parent}")
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise VideoError(f"{path}: cannot write the video: {exc.strerror or type(exc).__name__}") from None
    if not existed:
        path.unlink(missing_ok=True)
    return ext


def frame_count(duration_s: float, fps: int) -> int:
    """Frames at 0, 1/fps, ... up to ``duration_s`` [s] inclusive (a millionth of a frame's tolerance: float steps)."""
    return int(math.floor(max(duration_s, 0.0) * fps + 1e-6)) + 1


def frame_indices(times_s: np.ndarray, fps: int) -> np.ndarray:
    """(k,) indices into ``times_s`` (n,) (increasing sim times of recorded states [s]): for frame j the last
    state at or before times_s[0] + j / fps; k = frame_count(times_s[-1] - times_s[0], fps)."""
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"times_s must be a non-empty (n,) array; got shape {t.shape}")
    k = frame_count(float(t[-1] - t[0]), fps)
    frame_t = t[0] + np.arange(k) / fps
    return np.clip(np.searchsorted(t, frame_t + 1e-9, side="right") - 1, 0, t.size - 1)


def framing(points_m: np.ndarray, aspect: float, margin: float = 1.3, min_distance_m: float = 0.3) -> Camera:
    """A camera at render.py's angle whose view holds every point of ``points_m`` (n, 3) [m] (the part's path and
    the fixture): looking at the centre of their bounding box, from far enough that a sphere around the box
    (grown by ``margin``) fits the narrower field of view (``aspect`` = width / height)."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = (lo + hi) / 2
    radius_m = float(np.linalg.norm(hi - lo)) / 2 * margin
    half_fov = math.radians(FOVY_DEG) / 2
    if aspect < 1.0:
        half_fov = math.atan(math.tan(half_fov) * aspect)
    distance_m = max(min_distance_m, radius_m / math.sin(half_fov))
    return Camera((float(centre[0]), float(centre[1]), float(centre[2])), distance_m)
