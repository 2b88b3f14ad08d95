"""``placectl up``: the embedded local default - every placectl service as a separate process on this machine.

    placectl up [--workers N] [--listen tcp/127.0.0.1:7447] [--db .placectl/jobs.sqlite3] [--run-dir .placectl/run]

Starts, each as ``sys.executable -m <module>`` in a new session with stdout and stderr going to
``<run-dir>/<name>.log``:

    router      placectl.router              listens on --listen (127.0.0.1 by default)
    gateway     placectl.gateway.service     --db
    encoder     placectl.encoder.service
    worker-<i>  placectl.sim_worker.service  N of them (default: one per core)
    learner     placectl.learner.service     only if that module is installed; otherwise up says so

Every service connects to the router (``--connect``, and PLACE_ZENOH_CONNECT for the learner); multicast
scouting stays off (placectl's config builder). Ready means: the router printed its listening line; the
gateway's, the encoder's and each worker's liveliness token is visible on the router; the learner printed
a ready line or declared a token under ``place/alive/learner/``. Then one line per service with its PID,
and ``up`` stays in the foreground. SIGINT (Ctrl-C) or SIGTERM stops the services by PID in the reverse
order of their start (learner, workers, encoder, gateway, router): SIGTERM, then SIGKILL after
``stop_timeout_s``; exit 0. The children also get SIGTERM if ``up`` itself is killed (Linux
PR_SET_PDEATHSIG). A busy router port: :class:`~placectl.errors.UnavailableError` (exit 4) before anything
starts.

Only the children's PIDs are ever signalled (never a process group or a name).
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from placectl.errors import InputError, OptionError, PlaceError, UnavailableError
from placectl.local_processes import Service, check_port_free, connect_endpoint, pdeathsig

DEFAULT_RUN_DIR = Path(".placectl/run")
DEFAULT_DB = Path(".placectl/jobs.sqlite3")
MAX_WORKERS = 256
READY_TIMEOUT_S = 90.0
OPTIONAL_GRACE_S = 15.0  # the learner: alive this long without a ready signal counts as started
STOP_TIMEOUT_S = 10.0
POLL_S = 0.05
LEARNER_MODULE = "placectl.learner.service"
ROUTER_READY = "place-router listening on"
GATEWAY_READY = "place-gateway serving"
LEARNER_READY_WORDS = ("ready", "serving", "waiting", "claiming", "listening", "started", "polling")
LEARNER_TOKENS = "place/alive/learner/*"
# Settings of the user's shell that must not reach the children: up chooses these itself.
CHILD_ENV_DROP = (
    "PLACE_ZENOH_CONNECT",
    "PLACE_ZENOH_LISTEN",
    "PLACE_ZENOH_CONFIG",
    "PLACE_ZENOH_USER",
    "PLACE_ZENOH_PASSWORD_FILE",
    "PLACE_WORKER_ID",
    "PLACE_GATEWAY_DB",
)


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def learner_available() -> bool:
    """Whether ``placectl.learner.service`` is installed (found, not imported)."""
    try:
        return importlib.util.find_spec(LEARNER_MODULE) is not None
    except (ImportError, ValueError):
        return False


@dataclass
class UpConfig:
    workers: int = field(default_factory=default_workers)
    listen: str = "tcp/127.0.0.1:7447"
    db: Path = DEFAULT_DB
    run_dir: Path = DEFAULT_RUN_DIR
    learner: bool | None = None  # None: if installed
    ready_timeout_s: float = READY_TIMEOUT_S
    stop_timeout_s: float = STOP_TIMEOUT_S

    def check(self) -> None:
        if not 0 <= self.workers <= MAX_WORKERS:
            raise OptionError(f"--workers must be between 0 and {MAX_WORKERS}; got {self.workers}")
        connect_endpoint(self.listen)


class LocalStack:
    """The services of ``placectl up``: :meth:`start`, then :meth:`serve_until` a stop event, :meth:`stop`."""

    def __init__(
        self, config: UpConfig, *, say: Callable[[str], None] | None = None, environ: Mapping[str, str] | None = None
    ) -> None:
        config.check()
        self.config = config
        self.endpoint = connect_endpoint(config.listen)
        self.services: list[Service] = []
        self._say = say or (lambda text: print(f"placectl up: {text}", file=sys.stderr, flush=True))
        base = dict(os.environ if environ is None else environ)
        for name in CHILD_ENV_DROP:
            base.pop(name, None)
        base.update({"PYTHONUNBUFFERED": "1", "PLACE_ZENOH_CONNECT": self.endpoint, "MPLBACKEND": "Agg"})
        self._env = base
        self._preexec = pdeathsig()
        self.want_learner = learner_available() if config.learner is None else config.learner
        self.ready_s: float | None = None

    def _plan(self) -> list[Service]:
        run, ep = self.config.run_dir, self.endpoint
        plan = [
            Service("router", "placectl.router", ["--listen", self.config.listen], run / "router.log", "router"),
            Service(
                "gateway",
                "placectl.gateway.service",
                ["--connect", ep, "--db", str(self.config.db)],
                run / "gateway.log",
                "gateway",
            ),
            Service("encoder", "placectl.encoder.service", ["--connect", ep], run / "encoder.log", "encoder"),
        ]
        for i in range(1, self.config.workers + 1):
            plan.append(
                Service(
                    f"worker-{i}", "placectl.sim_worker.service", ["--connect", ep], run / f"worker-{i}.log", "worker"
                )
            )
        if self.want_learner:
            # The learner gets the router from PLACE_ZENOH_CONNECT (every service reads it).
            plan.append(Service("learner", LEARNER_MODULE, [], run / "learner.log", "learner", optional=True))
        return plan

    def _spawn(self, svc: Service) -> None:
        svc.log.parent.mkdir(parents=True, exist_ok=True)
        with open(svc.log, "wb") as log:
            svc.proc = subprocess.Popen(
                [sys.executable, "-m", svc.module, *svc.args],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                env=self._env,
                start_new_session=True,
                preexec_fn=self._preexec,
                close_fds=True,
            )
        svc.started_at = time.monotonic()
        if svc.kind == "worker":
            from placectl.settings_util import default_worker_id

            svc.token = f"place/alive/worker/{default_worker_id(pid=svc.proc.pid)}"  # the child's default id
        elif svc.kind == "gateway":
            svc.token = "place/alive/gateway/*"
        elif svc.kind == "encoder":
            svc.token = "place/alive/encoder/*"
        self.services.append(svc)

    def _failed(self, svc: Service) -> PlaceError:
        code = svc.proc.returncode if svc.proc is not None else None
        return UnavailableError(
            f"{svc.name} ({svc.module}) exited with code {code} while starting: {svc.last_line()} (log {svc.log})"
        )

    def _wait_line(self, svc: Service, text: str, deadline: float, stop: threading.Event) -> bool:
        """True once ``text`` is in the log; False on stop; PlaceError if it exits or the time runs out."""
        while not stop.is_set():
            if text in svc.log_text():
                return True
            if not svc.alive():
                raise self._failed(svc)
            if time.monotonic() > deadline:
                raise UnavailableError(
                    f"{svc.name} did not start within {self.config.ready_timeout_s:g} s: {svc.last_line()} (log {svc.log})"
                )
            time.sleep(POLL_S)
        return False

    def start(self, stop: threading.Event) -> bool:
        """Start every service and wait until all are ready. False if ``stop`` was set meanwhile (then
        everything started is stopped). On a failure everything started is stopped and the PlaceError raised."""
        try:
            return self._start(stop)
        except BaseException:
            self.stop()
            raise

    def _start(self, stop: threading.Event) -> bool:
        t0 = time.monotonic()
        deadline = t0 + self.config.ready_timeout_s
        check_port_free(self.config.listen)
        for flag, directory in (("--db", self.config.db.parent), ("--run-dir", self.config.run_dir)):
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(f"{flag}: cannot create the directory {str(directory)!r}: {exc.strerror}") from None
        plan = self._plan()
        router, rest = plan[0], plan[1:]
        self._spawn(router)
        try:
            if not self._wait_line(router, f"{ROUTER_READY} {self.config.listen}", deadline, stop):
                return self._interrupted()
        except UnavailableError:
            text = router.log_text()
            if "Address already in use" in text or "cannot listen" in text:
                raise UnavailableError(
                    f"cannot listen on {self.config.listen}: the port is already in use (another `placectl up` or "
                    "place-router?); stop it, or choose a free port with --listen tcp/127.0.0.1:<port>"
                ) from None
            raise
        self._mark_ready(router)
        learner = [s for s in rest if s.kind == "learner"]
        for svc in rest:
            if svc.kind != "learner":
                self._spawn(svc)
        gateway = next(s for s in self.services if s.kind == "gateway")
        # The learner claims jobs from the gateway: start it once the gateway serves (its line follows its token).
        if not self._wait_line(gateway, GATEWAY_READY, deadline, stop):
            return self._interrupted()
        for svc in learner:
            self._spawn(svc)
        if not learner and not self.want_learner:
            self._say(
                f"no learner: {LEARNER_MODULE} is not installed; running without one (submitted jobs stay queued)"
            )
        # Every fork is done: only now open a zenoh session (its threads must not exist at fork time).
        if not self._wait_ready(deadline, stop):
            return self._interrupted()
        self.ready_s = time.monotonic() - t0
        return True

    def _interrupted(self) -> bool:
        self._say("interrupted while starting; stopping what was started")
        self.stop()
        return False

    def _mark_ready(self, svc: Service) -> None:
        svc.ready = True
        svc.ready_after_s = time.monotonic() - svc.started_at

    def _wait_ready(self, deadline: float, stop: threading.Event) -> bool:
        from placectl.transport.config import connect_session

        session = connect_session([self.endpoint], connect_timeout_s=5.0)
        try:
            while not stop.is_set():
                tokens = self._tokens(session)
                for svc in self.services:
                    if svc.ready:
                        continue
                    if not svc.alive():
                        if svc.optional:
                            self._say(
                                f"{svc.name} exited with code {svc.proc.returncode} while starting: {svc.last_line()} "
                                f"(log {svc.log}); running without it"
                            )
                            svc.exit_reported = svc.ready = True
                            svc.note = "exited"
                            continue
                        raise self._failed(svc)
                    if self._is_ready(svc, tokens):
                        self._mark_ready(svc)
                    elif svc.optional and time.monotonic() - svc.started_at > OPTIONAL_GRACE_S:
                        self._mark_ready(svc)  # alive, but it says nothing we recognise: do not hold up the rest
                        svc.note = "running, no ready line seen"
                        self._say(
                            f"{svc.name} (PID {svc.pid}) runs but printed no ready line within {OPTIONAL_GRACE_S:g} s "
                            f"(last: {svc.last_line()}); going on"
                        )
                if all(s.ready for s in self.services):
                    return True
                if time.monotonic() > deadline:
                    late = [s for s in self.services if not s.ready]
                    names = ", ".join(f"{s.name} ({s.last_line()})" for s in late)
                    raise UnavailableError(
                        f"not ready within {self.config.ready_timeout_s:g} s: {names}; logs in {self.config.run_dir}"
                    )
                time.sleep(POLL_S)
            return False
        finally:
            session.close()

    @staticmethod
    def _tokens(session) -> set[str]:
        replies = session.liveliness().get("place/alive/**", timeout=2.0)
        return {str(r.ok.key_expr) for r in replies if r.ok is not None}

    def _is_ready(self, svc: Service, tokens: set[str]) -> bool:
        if svc.kind == "learner":
            if any(t.startswith(LEARNER_TOKENS[:-1]) for t in tokens):
                return True
            return any(
                "place-learner" in line and any(w in line.lower() for w in LEARNER_READY_WORDS)
                for line in svc.log_text().splitlines()
            )
        if svc.token is None:
            return True
        if svc.token.endswith("/*"):
            return any(t.startswith(svc.token[:-1]) for t in tokens)
        return svc.token in tokens

    def check_children(self) -> Service | None:
        """Report services that exited on their own; the router or gateway if one of them did (fatal)."""
        fatal = None
        for svc in self.services:
            if svc.proc is None or svc.exit_reported or svc.alive():
                continue
            svc.exit_reported = True
            self._say(
                f"{svc.name} (PID {svc.pid}) exited with code {svc.proc.returncode}: {svc.last_line()} (log {svc.log})"
            )
            if svc.kind in ("router", "gateway"):
                fatal = svc
        return fatal

    def serve_until(self, stop: threading.Event) -> Service | None:
        """Block until ``stop`` is set (None) or the router / gateway exits (that service)."""
        while not stop.wait(0.5):
            fatal = self.check_children()
            if fatal is not None:
                return fatal
        return None

    def stop(self) -> list[tuple[Service, int | None]]:
        """Stop every child by PID, in the reverse order of the start, by kind: SIGTERM, SIGKILL after the timeout."""
        order = ["learner", "worker", "encoder", "gateway", "router"]
        stopped: list[tuple[Service, int | None]] = []
        for kind in order:
            group = [s for s in self.services if s.kind == kind and s.proc is not None]
            for svc in group:
                if svc.proc.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(svc.proc.pid, signal.SIGTERM)
            deadline = time.monotonic() + self.config.stop_timeout_s
            for svc in group:
                try:
                    svc.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self._say(
                        f"{svc.name} (PID {svc.pid}) did not stop within {self.config.stop_timeout_s:g} s of SIGTERM; killing it"
                    )
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(svc.proc.pid, signal.SIGKILL)
                    svc.proc.wait()
                stopped.append((svc, svc.proc.returncode))
        return stopped

    def describe(self) -> list[dict]:
        """One entry per service, for the ready lines and --json."""
        return [
            {
                "name": s.name,
                "module": s.module,
                "pid": s.pid,
                "log": str(s.log),
                "ready_after_s": s.ready_after_s,
                "status": s.note or ("ready" if s.ready else "starting"),
            }
            for s in self.services
        ]


@contextlib.contextmanager
def stop_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (the previous handlers are restored)."""
    stop = threading.Event()
    previous = {signum: signal.signal(signum, lambda *_: stop.set()) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def ready_lines(stack: LocalStack) -> list[str]:
    width = max(len(s.name) for s in stack.services)
    lines = []
    for s in stack.services:
        what = stack.config.listen if s.kind == "router" else (f"db {stack.config.db}" if s.kind == "gateway" else "")
        status = f"  ({s.note})" if s.note else ""
        lines.append(f"{s.name:<{width}}  PID {s.pid:<7d}  {s.module:<28}  {what:<24}  log {s.log}{status}".rstrip())
    return lines


def run_up(config: UpConfig, *, as_json: bool = False) -> int:
    """``placectl up``: start everything, print it, stay until SIGINT/SIGTERM, stop everything; the exit code."""
    stack = LocalStack(config)
    say = stack._say
    check_port_free(config.listen)  # before any message: a busy port is one line, exit 4
    with stop_signals() as stop:
        say(
            f"starting the router on {config.listen}, gateway (db {config.db}), encoder, {config.workers} sim worker(s)"
            f"{', learner' if stack.want_learner else ''}; logs in {config.run_dir}"
        )
        if not stack.start(stop):
            return 0
        info = {
            "endpoint": stack.endpoint,
            "listen": config.listen,
            "db": str(config.db),
            "run_dir": str(config.run_dir),
            "ready_s": round(stack.ready_s or 0.0, 3),
            "learner": stack.want_learner,
            "services": stack.describe(),
        }
        _write_state(config.run_dir, info)
        if as_json:
            json.dump(info, sys.stdout)
            sys.stdout.write("\n")
        else:
            for line in ready_lines(stack):
                print(line)
        sys.stdout.flush()
        say(
            f"ready in {stack.ready_s:.1f} s; clients connect to {stack.endpoint} (--connect / PLACE_ZENOH_CONNECT); "
            "Ctrl-C or SIGTERM stops everything"
        )
        fatal = stack.serve_until(stop)
        say("stopping" if fatal is None else f"{fatal.name} is gone; stopping everything")
        for svc, code in stack.stop():
            if code not in (0, None) and not svc.exit_reported:
                say(f"{svc.name} (PID {svc.pid}) exited with code {code} on stop (log {svc.log})")
        _clear_state(config.run_dir)
    say("stopped")
    if fatal is not None:
        raise UnavailableError(
            f"{fatal.name} (PID {fatal.pid}) exited with code {fatal.proc.returncode}: {fatal.last_line()}; "
            f"everything was stopped (log {fatal.log})"
        )
    return 0


def _write_state(run_dir: Path, info: dict) -> None:
    with contextlib.suppress(OSError):
        (run_dir / "up.json").write_text(json.dumps({**info, "up_pid": os.getpid()}, indent=1))


def _clear_state(run_dir: Path) -> None:
    with contextlib.suppress(OSError):
        (run_dir / "up.json").unlink()
