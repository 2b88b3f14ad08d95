"""The FastAPI app of place-web: the REST routes (described by ``/openapi.json``) and the SSE route.

Each route asks the gateway through a GatewayLink (blocking Zenoh queries, run on worker threads) as the
visitor's gateway user (guard.py: whose token the request carries; without tokens, place-web's own user). A
PlaceError becomes its HTTP status with ``{"error", "message"}`` (errors.py); a request that fails validation is
422 with one line. The HTML pages (pages.py) are served by this same app.
"""

from __future__ import annotations

import sys
import traceback
from typing import Annotated, Literal

from fastapi import FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, PlainTextResponse
from starlette.concurrency import run_in_threadpool

from placectl.errors import InputError, PlaceError
from placectl.schemas.jobs import MAX_LIST_JOBS, CancelReply, JobState, JobSummary
from placectl.schemas.keys import validate_id
from placectl.web.errors import error_body, http_status
from placectl.web.feed import resume_seq
from placectl.web.guard import visitor
from placectl.web.link import GatewayLink
from placectl.web.pages import add_pages
from placectl.web.settings import WebSettings
from placectl.web.stream import EventStream, SSEResponse
from placectl.web.upload import read_upload

EXPORT_FORMATS = {
    "urscript": ("text/plain", "script"),
    "joints-csv": ("text/csv", "csv"),
    "json": ("application/json", "json"),
}
ERROR_SCHEMA = {"type": "object", "properties": {"error": {"type": "string"}, "message": {"type": "string"}}}
SUBMIT_BODY = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["demo"],
                "properties": {
                    "demo": {"type": "string", "format": "binary", "description": "the demonstration CSV"},
                    "options": {
                        "type": "string",
                        "description": "JSON object of JobOptions fields (schemas/options.py)",
                    },
                    "key": {"type": "string", "description": "idempotency key: the same key re-attaches"},
                },
            }
        }
    },
}


def _errors(*codes: int) -> dict:
    return {code: {"description": "error", "content": {"application/json": {"schema": ERROR_SCHEMA}}} for code in codes}


def _job_id(job_id: str) -> str:
    return validate_id(job_id, what="job id")


def create_app(link: GatewayLink, settings: WebSettings) -> FastAPI:
    app = FastAPI(title="place-web", version="1", summary="placectl's job system over HTTP")

    @app.exception_handler(PlaceError)
    async def place_error(request: Request, err: PlaceError) -> JSONResponse:
        return JSONResponse(error_body(err), status_code=http_status(err))

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, err: RequestValidationError) -> JSONResponse:
        first = (err.errors() or [{}])[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "request"
        return JSONResponse({"error": "bad_input", "message": f"{where}: {first.get('msg', 'invalid')}"}, 422)

    @app.exception_handler(Exception)
    async def internal(request: Request, err: Exception) -> JSONResponse:
        traceback.print_exc(file=sys.stderr)
        return JSONResponse(error_body(err), status_code=500)

    @app.post(
        "/api/jobs",
        status_code=201,
        openapi_extra={"requestBody": SUBMIT_BODY},
        responses=_errors(400, 413, 422, 429, 503, 504),
        summary="Submit a job: the CSV as `demo`, JobOptions as JSON in `options`",
    )
    async def submit(request: Request) -> JSONResponse:
        upload = await read_upload(request, settings.max_demo_bytes)
        user = visitor(request)
        reply = await run_in_threadpool(link.submit, user, upload.demo, upload.filename, upload.options, upload.key)
        return JSONResponse(reply.model_dump(mode="json"), status_code=201 if reply.created else 200)

    @app.get("/api/jobs", response_model=list[JobSummary], responses=_errors(400, 503, 504))
    def list_jobs(
        request: Request, state: JobState | None = None, limit: Annotated[int, Query(ge=1, le=MAX_LIST_JOBS)] = 100
    ):
        return link.list(visitor(request), None if state is None else state.value, limit)

    @app.get("/api/jobs/{job_id}", responses=_errors(400, 404, 503, 504))
    def show_job(job_id: str, request: Request) -> dict:
        from placectl.cli.jobs_cmd import scene_summary

        shown = link.show(visitor(request), _job_id(job_id))
        out = shown.model_dump(mode="json", exclude={"options": {"scene"}})
        out["options"]["scene"] = scene_summary(shown.options.scene)
        return out

    @app.post("/api/jobs/{job_id}/cancel", response_model=CancelReply, responses=_errors(400, 404, 503, 504))
    def cancel_job(job_id: str, request: Request):
        return link.cancel(visitor(request), _job_id(job_id))

    @app.get(
        "/api/jobs/{job_id}/events",
        responses={200: {"content": {"text/event-stream": {}}}, **_errors(400, 404, 503, 504)},
        summary="Server-Sent Events: replay from 0 (or after Last-Event-ID, or ?from=), then live, until the job ends",
    )
    async def job_events(
        job_id: str, request: Request, from_seq: Annotated[int | None, Query(alias="from", ge=0)] = None
    ) -> SSEResponse:
        try:
            start = resume_seq(request.headers.get("last-event-id"), from_seq)
        except ValueError as err:
            raise InputError(str(err)) from None
        stream = EventStream(
            link,
            visitor(request),
            _job_id(job_id),
            start,
            max_buffered=settings.sse_buffer_events,
            poll_s=settings.sse_poll_s,
        )
        await stream.open()
        return SSEResponse(stream, settings.sse_send_timeout_s)

    @app.get("/api/jobs/{job_id}/result", responses=_errors(400, 404, 503, 504))
    def job_result(job_id: str, request: Request) -> dict:
        from placectl.cli.result_files import parse_json

        reply = link.result(visitor(request), _job_id(job_id))
        value = parse_json(reply.result)
        return {
            "job_id": reply.job_id,
            "state": reply.state.value,
            "summary": reply.summary,
            "error": reply.error,
            "result": value if isinstance(value, dict) else None,
        }

    @app.get(
        "/api/jobs/{job_id}/export",
        response_class=PlainTextResponse,
        responses=_errors(400, 404, 422, 503, 504),
        summary="The learned trajectory for the UR5 (as `placectl export`): URScript, joints CSV or JSON",
    )
    def export(
        job_id: str,
        request: Request,
        format: Literal["urscript", "joints-csv", "json"],
        motion: Literal["servoj", "movel"] = "servoj",
    ) -> PlainTextResponse:
        from placectl.cli.export_cmd import _check_options, export_text, result_of_reply

        _check_options(format, motion, 1.0, 0.1, 300, 0.005, 0.001)
        doc = result_of_reply(link.result(visitor(request), _job_id(job_id)), job_id)
        text, _, _ = export_text(doc, job_id, f"job {job_id}", format, motion)
        media, ext = EXPORT_FORMATS[format]
        disposition = f'attachment; filename="{job_id}.{ext}"'
        return PlainTextResponse(text, media_type=media, headers={"Content-Disposition": disposition})

    add_pages(app, link, settings.video_path(), settings.tokens())

    @app.get("/api/workers", responses=_errors(503))
    def workers() -> list[dict]:
        return link.workers()

    @app.get("/healthz", responses=_errors(503))
    def healthz() -> JSONResponse:
        try:
            link.healthy()
        except PlaceError as err:
            return JSONResponse({"ok": False, "message": str(err)}, status_code=503)
        return JSONResponse({"ok": True, "user": link.user})

    @app.get("/api/me", summary="Who this visitor is towards the gateway (the user of their token)")
    def me(request: Request) -> dict:
        return {"user": visitor(request)}

    return app
