"""``place-encoder``: serves ``encode_demo`` on the queryable ``place/encoder/encode``.

A thin shell: decode an EncodeRequest, call ``pipeline.encode_demo``, encode the EncodeResult (or
the error) as the reply. The zenoh callback only hands the query to a queue (a blocking callback
stalls the whole session, docs/design.md, Zenoh); worker threads encode, reply and drop the query.
A full queue is answered at once with ``refused``. Every failure becomes an error reply; unexpected
exceptions are also logged to stderr with their traceback, and the service keeps serving.
A liveliness token ``place/alive/encoder/<zid>`` says an encoder is up. SIGINT/SIGTERM: stop taking
queries, finish the queued ones, close the session, exit 0.
"""

from __future__ import annotations

import queue
import sys
import threading
import traceback
from collections.abc import Callable, Sequence

import zenoh

from placectl.dmp import pipeline
from placectl.encoder.settings import PROG, EncoderSettings, parse_settings
from placectl.errors import PlaceError, RefusedError, UnavailableError
from placectl.schemas.keys import encoder_key, encoder_token_key
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.wire import MessageTooLargeError, decode_request, encode_error, encode_message
from placectl.settings_util import run_main
from placectl.transport.runner import serve

ENVELOPE_OVERHEAD_BYTES = 1024 * 1024  # options, filename and framing around the demo bytes
SHUTDOWN_GRACE_S = 30.0

EncodeFn = Callable[..., object]


def handle_request(payload: bytes, settings: EncoderSettings, encode: EncodeFn) -> tuple[bool, bytes]:
    """One request -> (ok, reply bytes). Never raises."""
    try:
        limit_bytes = settings.max_demo_bytes + ENVELOPE_OVERHEAD_BYTES
        if len(payload) > limit_bytes:
            raise MessageTooLargeError(
                f"request of {len(payload)} bytes is larger than this encoder accepts: demo files up to "
                f"{settings.max_demo_bytes} bytes (PLACE_MAX_DEMO_BYTES on the encoder)"
            )
        req = decode_request(payload, EncodeRequest, max_bytes=limit_bytes)
        result = encode(req.demo, req.options, source=req.filename, max_bytes=settings.max_demo_bytes)
        return True, encode_message(result)
    except Exception as err:  # noqa: BLE001 - every failure is answered, never raised into zenoh
        if not isinstance(err, PlaceError):
            print(f"{PROG}: unexpected error while encoding:", file=sys.stderr)
            traceback.print_exc(file=sys.stderr)
            sys.stderr.flush()
        return False, encode_error(err)


class EncoderService:
    """The queryable, its worker threads and the liveliness token on one open session."""

    def __init__(
        self, session: zenoh.Session, settings: EncoderSettings, encode: EncodeFn = pipeline.encode_demo
    ) -> None:
        self._session, self._settings, self._encode = session, settings, encode
        self._queue: queue.Queue[zenoh.Query | None] = queue.Queue()
        self._slots = threading.BoundedSemaphore(settings.workers + settings.max_queued)  # queued + in progress
        self._closing = threading.Event()
        self._threads = [
            threading.Thread(target=self._work, name=f"encoder-{i}", daemon=True) for i in range(settings.workers)
        ]
        self._queryable: zenoh.Queryable | None = None
        self._token: zenoh.LivelinessToken | None = None

    def start(self) -> None:
        for thread in self._threads:
            thread.start()
        self._queryable = self._session.declare_queryable(encoder_key(), self._on_query)
        self._token = self._session.liveliness().declare_token(encoder_token_key(str(self._session.zid())))

    def _on_query(self, query: zenoh.Query) -> None:
        """Runs on a zenoh thread: never block here."""
        if self._closing.is_set():
            self._reply_now(query, UnavailableError("the encoder is shutting down; retry on another encoder"))
        elif not self._slots.acquire(blocking=False):
            busy = self._settings.workers + self._settings.max_queued
            self._reply_now(
                query,
                RefusedError(
                    f"the encoder is busy ({busy} requests in progress or waiting); retry later or start more encoders"
                ),
            )
        else:
            self._queue.put(query)

    @staticmethod
    def _reply_now(query: zenoh.Query, err: PlaceError) -> None:
        try:
            query.reply_err(encode_error(err))
        finally:
            query.drop()

    def _work(self) -> None:
        while (query := self._queue.get()) is not None:
            try:
                payload = b"" if query.payload is None else query.payload.to_bytes()
                ok, reply = handle_request(payload, self._settings, self._encode)
                if ok:
                    query.reply(encoder_key(), reply)
                else:
                    query.reply_err(reply)
            except Exception:  # noqa: BLE001 - a failed reply (querier gone) must not kill the worker
                traceback.print_exc(file=sys.stderr)
            finally:
                query.drop()
                self._slots.release()

    def stop(self, grace_s: float = SHUTDOWN_GRACE_S) -> None:
        """Stop taking queries, let the workers finish what is queued (bounded), undeclare."""
        self._closing.set()
        for entity in (self._token, self._queryable):
            if entity is not None:
                entity.undeclare()
        for _ in self._threads:
            self._queue.put(None)
        for thread in self._threads:
            thread.join(timeout=grace_s)


def run(settings: EncoderSettings) -> int:
    """Connect, serve until SIGINT/SIGTERM, shut down cleanly."""
    return serve(
        PROG,
        settings,
        lambda session: EncoderService(session, settings),
        lambda service: f"serving {encoder_key()} (max demo {settings.max_demo_bytes} bytes)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
