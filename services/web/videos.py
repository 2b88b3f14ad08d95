"""A finished job's video for its page: the learned program's nominal rollout (placectl.video_render, the video
``placectl result JOB --video`` writes), rendered on the first request and kept as ``<dir>/<job_id>.mp4``.

One render per job at a time (a per-job lock: a second request waits for the first's file); the file is written
under a temporary name and renamed, so a reader never sees half a video. At most ``max_files`` videos are kept,
the least recently served removed first. The cache does not check who asks: the route asks the gateway, as the
visitor, for the job before it asks for the file (pages.py)."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, before anything in this process imports mujoco


class VideoCache:
    def __init__(self, directory: Path, max_files: int = 32) -> None:
        self.directory, self.max_files = Path(directory), max_files
        self.directory.mkdir(parents=True, exist_ok=True)
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()

    def _lock(self, job_id: str) -> threading.Lock:
        with self._guard:
            return self._locks.setdefault(job_id, threading.Lock())

    def path(self, job_id: str, result_doc: Callable[[], object]) -> Path:
        """The job's MP4, rendered from ``result_doc()`` (its JobResult) if it is not kept (PlaceError: no result
        yet)."""
        target = self.directory / f"{job_id}.mp4"
        with self._lock(job_id):
            if not target.exists():
                from placectl.cli.sim_replay import replay_of_doc
                from placectl.video_render import render_video

                doc = result_doc()
                partial = self.directory / f".{job_id}.{threading.get_ident()}.mp4"
                render_video(replay_of_doc(doc, f"job {job_id}"), partial)
                partial.replace(target)
                self._trim()
            os.utime(target)  # recently served
        return target

    def _trim(self) -> None:
        kept = sorted(self.directory.glob("job-*.mp4"), key=lambda p: p.stat().st_mtime, reverse=True)
        for old in kept[self.max_files :]:
            old.unlink(missing_ok=True)
