"""place-web's pages: static HTML, JavaScript and CSS (services/web/static/, no build step), and the API routes
only the pages need: a job's trajectories and its video. The pages call the REST routes of app.py from the
browser."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from placectl.errors import NotFoundError
from placectl.schemas.keys import validate_id

STATIC = Path(__file__).resolve().parent / "static"
PAGES = {"/": "index.html", "/workers": "workers.html"}


def add_pages(app: FastAPI, result_doc, video_dir: Path) -> None:
    """The pages, ``GET /api/jobs/{id}/trajectories`` and ``GET /api/jobs/{id}/video``; ``result_doc(job_id)``: the
    job's JobResult (a PlaceError when there is none); videos are kept in ``video_dir``."""
    from placectl.web.trajectories import trajectories_of
    from placectl.web.videos import VideoCache

    videos = VideoCache(video_dir, result_doc)

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    for path, name in PAGES.items():

        def page(name: str = name) -> FileResponse:
            return FileResponse(STATIC / name, media_type="text/html")

        app.add_api_route(path, page, methods=["GET"], include_in_schema=False)

    @app.get("/jobs/{job_id}", include_in_schema=False)
    def job_page(job_id: str) -> FileResponse:
        validate_id(job_id, what="job id")
        return FileResponse(STATIC / "job.html", media_type="text/html")

    @app.get("/api/jobs/{job_id}/trajectories", summary="The demonstration, initial and learned trajectories per DoF")
    def trajectories(job_id: str) -> dict:
        doc = result_doc(validate_id(job_id, what="job id"))
        try:
            return trajectories_of(doc)
        except ValueError as err:
            raise NotFoundError(f"job {job_id}: {err}") from None

    @app.get(
        "/api/jobs/{job_id}/video",
        summary="The learned rollout as an MP4 (H.264), rendered on the first request",
        response_class=FileResponse,
    )
    def video(job_id: str) -> FileResponse:
        path = videos.path(validate_id(job_id, what="job id"))
        return FileResponse(path, media_type="video/mp4", filename=f"{job_id}.mp4", content_disposition_type="inline")
