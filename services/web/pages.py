"""place-web's pages: static HTML, JavaScript and CSS (services/web/static/, no build step), and the API routes
only the pages need: a job's trajectories and its video. The pages call the REST routes of app.py from the
browser."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from placectl.errors import NotFoundError
from placectl.schemas.keys import validate_id

STATIC = Path(__file__).resolve().parent / "static"
PAGES = {"/": "index.html", "/workers": "workers.html"}
MAX_LOGIN_BYTES = 4096


def add_pages(app: FastAPI, link, video_dir: Path, tokens: dict[str, str] | None = None) -> None:
    """The pages, ``GET /api/jobs/{id}/trajectories`` and ``GET /api/jobs/{id}/video``, each asked of ``link``
    (a GatewayLink) as the visitor; videos are kept in ``video_dir``; ``tokens``: the visitors' (visitors.py)."""
    from placectl.cli.export_cmd import result_of_reply
    from placectl.web.guard import visitor
    from placectl.web.trajectories import trajectories_of
    from placectl.web.videos import VideoCache

    def result_doc(user: str, job_id: str):
        return result_of_reply(link.result(user, job_id), job_id)

    videos = VideoCache(video_dir)
    add_login(app, tokens)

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
    def trajectories(job_id: str, request: Request) -> dict:
        doc = result_doc(visitor(request), validate_id(job_id, what="job id"))
        try:
            return trajectories_of(doc)
        except ValueError as err:
            raise NotFoundError(f"job {job_id}: {err}") from None

    @app.get(
        "/api/jobs/{job_id}/video",
        summary="The learned rollout as an MP4 (H.264), rendered on the first request",
        response_class=FileResponse,
    )
    def video(job_id: str, request: Request) -> FileResponse:
        user, job_id = visitor(request), validate_id(job_id, what="job id")
        link.show(user, job_id)  # the visitor's job (else not_found), before a kept file is served
        path = videos.path(job_id, lambda: result_doc(user, job_id))
        return FileResponse(path, media_type="video/mp4", filename=f"{job_id}.mp4", content_disposition_type="inline")


LOGIN_FORM = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>placectl: token</title>
<link rel="stylesheet" href="/static/style.css"></head><body><header><strong>placectl</strong></header><main><section>
<h1>This place-web needs its token</h1><p class="error">{error}</p><form method="post" action="/login">
<label>your token (from PLACE_WEB_TOKEN_FILE) <input name="token" type="password" autofocus></label>
<p><button type="submit">Open the dashboard</button></p></form></section></main></body></html>"""


def add_login(app: FastAPI, tokens: dict[str, str] | None) -> None:
    """``/login``: a form that trades a visitor's token for the ``place_web_token`` cookie (HttpOnly, SameSite
    Strict) the pages then send (guard.py). Without tokens (loopback) it sends the browser to the dashboard."""
    from placectl.web.guard import COOKIE
    from placectl.web.visitors import visitor_of

    known = None if tokens is None else {t.encode(): u for t, u in tokens.items()}

    @app.get("/login", include_in_schema=False)
    def login_page() -> HTMLResponse:
        if known is None:
            return RedirectResponse("/", status_code=303)
        return HTMLResponse(LOGIN_FORM.format(error=""))

    @app.post("/login", include_in_schema=False)
    async def login(request: Request) -> HTMLResponse:
        if known is None:
            return RedirectResponse("/", status_code=303)
        size = request.headers.get("content-length", "")
        if not size.isdigit() or int(size) > MAX_LOGIN_BYTES:  # a token is short: never read a large body
            return HTMLResponse(LOGIN_FORM.format(error="A login is a short form."), status_code=413)
        form = await request.form(max_files=0, max_fields=4, max_part_size=MAX_LOGIN_BYTES)
        given = str(form.get("token", "")).strip()
        if visitor_of(given.encode(), known) is None:
            return HTMLResponse(LOGIN_FORM.format(error="That is not a token of this place-web."), status_code=401)
        done = RedirectResponse("/", status_code=303)
        done.set_cookie(COOKIE, given, httponly=True, samesite="strict", path="/")
        return done
