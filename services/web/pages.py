"""place-web's pages: static HTML, JavaScript and CSS (services/web/static/, no build step), and the API routes
only the pages need: a job's trajectories and its video. The pages call the REST routes of app.py from the
browser."""

from __future__ import annotations

import hmac
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from placectl.errors import NotFoundError
from placectl.schemas.keys import validate_id

STATIC = Path(__file__).resolve().parent / "static"
PAGES = {"/": "index.html", "/workers": "workers.html"}
MAX_LOGIN_BYTES = 4096


def add_pages(app: FastAPI, result_doc, video_dir: Path, token: str | None = None) -> None:
    """The pages, ``GET /api/jobs/{id}/trajectories`` and ``GET /api/jobs/{id}/video``; ``result_doc(job_id)``: the
    job's JobResult (a PlaceError when there is none); videos are kept in ``video_dir``."""
    from placectl.web.trajectories import trajectories_of
    from placectl.web.videos import VideoCache

    videos = VideoCache(video_dir, result_doc)
    add_login(app, token)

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


LOGIN_FORM = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>placectl: token</title>
<link rel="stylesheet" href="/static/style.css"></head><body><header><strong>placectl</strong></header><main><section>
<h1>This place-web needs its token</h1><p class="error">{error}</p><form method="post" action="/login">
<label>token (the content of PLACE_WEB_TOKEN_FILE) <input name="token" type="password" autofocus></label>
<p><button type="submit">Open the dashboard</button></p></form></section></main></body></html>"""


def add_login(app: FastAPI, token: str | None) -> None:
    """``/login``: a form that trades the token for the ``place_web_token`` cookie (HttpOnly, SameSite Strict)
    the pages then send (guard.py). Without a token (loopback) it sends the browser to the dashboard."""
    from placectl.web.guard import COOKIE

    @app.get("/login", include_in_schema=False)
    def login_page() -> HTMLResponse:
        if token is None:
            return RedirectResponse("/", status_code=303)
        return HTMLResponse(LOGIN_FORM.format(error=""))

    @app.post("/login", include_in_schema=False)
    async def login(request: Request) -> HTMLResponse:
        if token is None:
            return RedirectResponse("/", status_code=303)
        size = request.headers.get("content-length", "")
        if not size.isdigit() or int(size) > MAX_LOGIN_BYTES:  # a token is short: never read a large body
            return HTMLResponse(LOGIN_FORM.format(error="A login is a short form."), status_code=413)
        form = await request.form(max_files=0, max_fields=4, max_part_size=MAX_LOGIN_BYTES)
        given = str(form.get("token", "")).strip()
        if not hmac.compare_digest(given.encode(), token.encode()):
            return HTMLResponse(LOGIN_FORM.format(error="That is not this place-web's token."), status_code=401)
        done = RedirectResponse("/", status_code=303)
        done.set_cookie(COOKIE, token, httponly=True, samesite="strict", path="/")
        return done
