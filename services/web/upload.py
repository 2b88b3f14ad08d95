"""``POST /api/jobs``'s body: multipart with a ``demo`` file, an ``options`` JSON field, an optional ``key``.

The size limit is the one ``placectl submit`` and the gateway apply (PLACE_MAX_DEMO_BYTES), checked before
the body is read: a Content-Length over it is refused at once, and the body is read through a counter that
stops at the limit (a chunked upload has no Content-Length).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass

from pydantic import ValidationError
from starlette.datastructures import UploadFile
from starlette.formparsers import MultiPartException, MultiPartParser
from starlette.requests import Request

from placectl.errors import DemoTooLargeError, InputError, OptionError
from placectl.schemas.jobs import JobOptions
from placectl.settings_util import first_error_line

FORM_OVERHEAD_BYTES = 256 * 1024  # the multipart framing and the options field, over the demonstration
MAX_FIELD_BYTES = 128 * 1024  # the options JSON (a scene rides in it as a bundle only from the CLI)
MAX_FILENAME_CHARS = 200


@dataclass(frozen=True)
class Upload:
    demo: bytes
    filename: str
    options: JobOptions
    key: str | None


def _too_large(size: str, limit_bytes: int) -> DemoTooLargeError:
    return DemoTooLargeError(
        f"upload is {size} bytes, over the limit of {limit_bytes} bytes for the demonstration "
        f"(PLACE_MAX_DEMO_BYTES) and {FORM_OVERHEAD_BYTES} for the rest of the form",
        source="demo",
    )


async def _counted(stream: AsyncIterator[bytes], limit_bytes: int, max_demo_bytes: int) -> AsyncIterator[bytes]:
    seen = 0
    async for chunk in stream:
        seen += len(chunk)
        if seen > limit_bytes:
            raise _too_large(f"over {limit_bytes}", max_demo_bytes)
        yield chunk


def parse_options(text: str | None) -> JobOptions:
    """The ``options`` field as JobOptions (absent or empty: the defaults); OptionError naming the field."""
    if text is None or not text.strip():
        return JobOptions()
    try:
        return JobOptions.model_validate_json(text)
    except ValidationError as exc:
        raise OptionError(f"options: {first_error_line(exc)} (a JSON object of JobOptions fields)") from None


async def read_upload(request: Request, max_demo_bytes: int) -> Upload:
    limit_bytes = max_demo_bytes + FORM_OVERHEAD_BYTES
    length = request.headers.get("content-length", "").strip()
    if length.isdigit() and int(length) > limit_bytes:
        raise _too_large(length, max_demo_bytes)
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise InputError("send multipart/form-data with the CSV as the file field 'demo' (and 'options' as JSON)")
    stream = _counted(request.stream(), limit_bytes, max_demo_bytes)
    parser = MultiPartParser(request.headers, stream, max_files=1, max_fields=2, max_part_size=MAX_FIELD_BYTES)
    try:
        form = await parser.parse()
    except MultiPartException as exc:
        raise InputError(f"malformed multipart body: {exc.message}") from None
    try:
        demo = form.get("demo")
        if not isinstance(demo, UploadFile):
            raise InputError("no file field 'demo': attach the demonstration CSV as demo")
        data = await demo.read(max_demo_bytes + 1)
        if len(data) > max_demo_bytes:
            raise DemoTooLargeError(
                f"file is over the limit of {max_demo_bytes} bytes (PLACE_MAX_DEMO_BYTES)",
                source=demo.filename or "demo",
            )
        options = form.get("options")
        key = form.get("key")
        if isinstance(options, UploadFile) or isinstance(key, UploadFile):
            raise InputError("'options' and 'key' are text fields, not files")
        name = (demo.filename or "upload.csv").replace("\\", "/").rsplit("/", 1)[-1][
            :MAX_FILENAME_CHARS
        ] or "upload.csv"
        return Upload(demo=data, filename=name, options=parse_options(options), key=(key or None))
    finally:
        await form.close()
