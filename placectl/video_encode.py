"""Frames to a video file with PyAV (FFmpeg's libraries, bundled in its wheels): MP4 H.264 or WebM VP9, yuv420p.

The format is chosen by the file's extension (video.py FORMATS); ``out`` may be a path or a seekable binary
file object (a web service writing to memory).
"""

from __future__ import annotations

from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path
from typing import BinaryIO

import numpy as np

from placectl.video import FORMATS, VideoError, VideoSpec


class VideoWriter:
    """Encode (height, width, 3) uint8 RGB frames at ``spec.fps`` into ``out`` in the format of ``ext``."""

    def __init__(self, out: Path | BinaryIO, ext: str, spec: VideoSpec) -> None:
        import av

        container_format, codec, pix_fmt = FORMATS[ext]
        self.spec = spec
        self.frames = 0
        try:
            self._container = av.open(
                str(out) if isinstance(out, Path) else out,
                "w",
                format=container_format,
                container_options=_container_options(out, container_format),
            )
        except (OSError, av.FFmpegError) as exc:
            raise VideoError(f"{out}: cannot write the video there: {_first_line(exc)}") from None
        self._stream = self._container.add_stream(codec, rate=Fraction(spec.fps, 1))
        self._stream.width, self._stream.height, self._stream.pix_fmt = spec.width_px, spec.height_px, pix_fmt
        if codec == "libx264":
            self._stream.options = {"crf": "23", "preset": "veryfast"}
            self._stream.profile = "high"
        else:
            self._stream.options = {"crf": "32", "b": "0", "deadline": "realtime", "cpu-used": "8", "row-mt": "1"}

    def write(self, image: np.ndarray) -> None:
        import av

        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self._stream.encode(None):
            self._container.mux(packet)
        self._container.close()


def write_frames(out: Path | BinaryIO, ext: str, spec: VideoSpec, images: Iterable[np.ndarray]) -> int:
    """Encode every image of ``images`` (each (height, width, 3) uint8 RGB); the number of frames written."""
    import av

    writer = VideoWriter(out, ext, spec)
    try:
        try:
            for image in images:
                writer.write(image)
        finally:
            writer.close()
    except (OSError, av.FFmpegError) as exc:
        raise VideoError(f"{out}: cannot write the video: {_first_line(exc)}") from None
    return writer.frames


def _container_options(out: Path | BinaryIO, container_format: str) -> dict[str, str]:
    """MP4 to a file: the index (moov) first, so a browser starts playing before the whole file is in (FFmpeg
    rewrites the file by name for it: not possible for a file object)."""
    return {"movflags": "+faststart"} if container_format == "mp4" and isinstance(out, Path) else {}


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
