"""Linux network namespaces as separate machines for tests (tests/test_multihost.py).

:class:`Hosts` makes one network namespace per machine, named ``plc-<pid>-<label>`` (unique per test
run), with ``lo`` up. Every machine but the hub gets one veth pair to the hub in its own
``10.231.<n>.0/24`` (the hub ``.1`` on ``to-<label>``, the machine ``.2`` on ``eth0``), and no route
beyond it. Nothing is added to the namespace the tests run in: no interface, address or route, so
all traffic stays between the namespaces made here (the test process reaches the hub's router through
a unix socket, see test_multihost.py).

Processes run as ``ip netns exec NS unshare --uts sh -c 'hostname H && exec "$@"' H python ...``:
each machine also has its own host name (a UTS namespace per process), so a sim worker's
``WorkerInfo.host`` tells the machines apart. No step forks: ``ip netns exec`` execs the command
(outside batch mode), so does ``unshare`` without ``--fork``, and ``sh`` execs python; the Popen pid
is therefore the python process itself, which :meth:`Hosts.check_python` verifies (its
``/proc/<pid>/exe`` and its network namespace). Processes are started as in tests/zenoh_helpers.py
(own session, stderr to ``proc.stderr_path``, no inherited PLACE_* / ZENOH_* variables), so its
``wait_for_line`` and ``stop_process`` work on them.

:meth:`Hosts.close` (call it from a fixture finalizer) stops every process started here by its PID
(SIGTERM, then SIGKILL), kills by PID whatever is still inside the namespaces (``ip netns pids``:
only processes started here can be there), then deletes the namespaces, which deletes their veths.

:func:`learner_with_stats_main` runs ``place-learner`` unchanged except that after every
``Dispatcher.evaluate`` it prints the dispatcher's counters (``DispatchStats``: requests, redispatched,
timeouts, no_reply, items taken per worker, ...) as one JSON line to stderr (:data:`STATS_PREFIX`),
the only way to see from outside how many rollouts were re-dispatched. Nothing at module level
imports numpy or zenoh (the learner sets its BLAS thread limits before numpy is imported).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

NETNS_DIR = Path("/run/netns")
SUBNET = "10.231.{n}"  # 10.231.<n>.0/24 per link: the hub .1, the machine .2
IP_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 10.0
STATS_PREFIX = "netns-learner dispatch stats:"
TESTS_DIR = Path(__file__).resolve().parent


def run_cmd(argv: Sequence[str], timeout_s: float = IP_TIMEOUT_S) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=timeout_s, check=False)


def ip(*args: str) -> str:
    """Run ``ip *args``; its stdout; RuntimeError with its stderr if it fails."""
    done = run_cmd(["ip", *args])
    if done.returncode != 0:
        raise RuntimeError(f"`ip {' '.join(args)}` failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout


def netns_unavailable() -> str | None:
    """Why network namespaces (with a UTS namespace per process) cannot be used here; None if they can.
    Tries the real thing: ``ip netns add``, ``unshare --uts`` inside it, ``ip netns del``."""
    if not sys.platform.startswith("linux"):
        return f"not Linux ({sys.platform})"
    for tool in ("ip", "unshare", "hostname"):
        if shutil.which(tool) is None:
            return f"`{tool}` not found on PATH"
    name = f"plc-{os.getpid()}-probe"
    done = run_cmd(["ip", "netns", "add", name])
    if done.returncode != 0:
        why = done.stderr.strip() or done.returncode
        return f"`ip netns add` failed: {why} (needs root or CAP_NET_ADMIN and CAP_SYS_ADMIN)"
    try:
        done = run_cmd(["ip", "netns", "exec", name, "unshare", "--uts", "true"])
        if done.returncode != 0:
            return f"`unshare --uts` inside a network namespace failed: {done.stderr.strip() or done.returncode}"
    finally:
        run_cmd(["ip", "netns", "del", name])
    return None


@dataclass
class Host:
    """One machine: its namespace, host name and (but for the hub) its link to the hub."""

    label: str
    ns: str
    hostname: str
    address: str | None = None  # this machine's address on its link to the hub
    hub_address: str | None = None  # the hub's address on that link
    ifname: str | None = None  # this machine's end of the link
    hub_ifname: str | None = None  # the hub's end

    def netns_inode(self) -> int:
        return os.stat(NETNS_DIR / self.ns).st_ino


@dataclass
class Hosts:
    """Machines as network namespaces, their processes, and their clean-up (:meth:`close`)."""

    tag: str = field(default_factory=lambda: f"plc-{os.getpid()}")
    hub: Host | None = None
    machines: dict[str, Host] = field(default_factory=dict)
    procs: list[subprocess.Popen] = field(default_factory=list)

    def _new_ns(self, label: str) -> Host:
        host = Host(label, f"{self.tag}-{label}", f"{label}.placectl-test")
        ip("netns", "add", host.ns)
        self.machines[label] = host  # registered before anything else can fail: close() deletes it
        ip("-n", host.ns, "link", "set", "lo", "up")
        return host

    def add_hub(self, label: str = "hub") -> Host:
        assert self.hub is None, "one hub"
        self.hub = self._new_ns(label)
        return self.hub

    def add_machine(self, label: str) -> Host:
        """A machine with a veth link to the hub in the next free 10.231.<n>.0/24."""
        assert self.hub is not None, "add the hub first"
        host = self._new_ns(label)
        n = len(self.machines) - 1  # 1, 2, ... (the hub is machines[hub])
        net = SUBNET.format(n=n)
        host.address, host.hub_address = f"{net}.2", f"{net}.1"
        host.ifname, host.hub_ifname = "eth0", f"to-{label}"[:15]
        # Both ends are created directly in their namespaces (nothing appears in ours, not even briefly).
        ip(
            "link",
            "add",
            host.hub_ifname,
            "netns",
            self.hub.ns,
            "type",
            "veth",
            "peer",
            "name",
            host.ifname,
            "netns",
            host.ns,
        )
        ip("-n", self.hub.ns, "addr", "add", f"{host.hub_address}/24", "dev", host.hub_ifname)
        ip("-n", host.ns, "addr", "add", f"{host.address}/24", "dev", host.ifname)
        ip("-n", self.hub.ns, "link", "set", host.hub_ifname, "up")
        ip("-n", host.ns, "link", "set", host.ifname, "up")
        return host

    def set_link(self, host: Host, up: bool) -> None:
        """``ip -n <ns> link set eth0 up|down``: the machine's end of its link to the hub."""
        assert host.ifname is not None, f"{host.label} has no link"
        ip("-n", host.ns, "link", "set", host.ifname, "up" if up else "down")

    def argv(self, host: Host, args: Sequence[str]) -> list[str]:
        """The command line running ``python *args`` on ``host`` (its namespace and host name)."""
        script = 'hostname "$0" && exec "$@"'
        return [
            "ip",
            "netns",
            "exec",
            host.ns,
            "unshare",
            "--uts",
            "sh",
            "-c",
            script,
            host.hostname,
            sys.executable,
            *args,
        ]

    def start(self, host: Host, args: Sequence[str], env: Mapping[str, str] | None = None) -> subprocess.Popen:
        """Start ``python *args`` on ``host`` like zenoh_helpers.start_service (stderr in ``proc.stderr_path``)."""
        from zenoh_helpers import service_env

        fd, stderr_path = tempfile.mkstemp(prefix=f"placectl-{host.label}-", suffix=".stderr")
        with os.fdopen(fd, "wb") as stderr_file:
            proc = subprocess.Popen(
                self.argv(host, args),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=stderr_file,
                env=service_env(env),
                start_new_session=True,
            )
        proc.stderr_path = stderr_path  # type: ignore[attr-defined]
        proc.host = host  # type: ignore[attr-defined]
        self.procs.append(proc)
        return proc

    def run(
        self, host: Host, args: Sequence[str], timeout_s: float, env: Mapping[str, str] | None = None
    ) -> subprocess.CompletedProcess:
        """Run ``python *args`` on ``host`` to completion (stdout and stderr captured)."""
        from zenoh_helpers import service_env

        return subprocess.run(
            self.argv(host, args),
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=service_env(env),
            stdin=subprocess.DEVNULL,
            check=False,
        )

    def check_python(self, proc: subprocess.Popen) -> None:
        """The Popen pid is the python process, in its host's network namespace, not ip / unshare / sh."""
        host: Host = proc.host  # type: ignore[attr-defined]
        exe = os.path.realpath(f"/proc/{proc.pid}/exe")
        assert exe == os.path.realpath(sys.executable), f"pid {proc.pid} runs {exe}, not python ({proc.args})"
        assert os.stat(f"/proc/{proc.pid}/ns/net").st_ino == host.netns_inode(), f"pid {proc.pid} is not in {host.ns}"
        assert os.stat(f"/proc/{proc.pid}/ns/uts").st_ino != os.stat("/proc/self/ns/uts").st_ino, (
            "no UTS namespace of its own"
        )

    def pids_inside(self) -> list[int]:
        pids: list[int] = []
        for host in self.machines.values():
            if (NETNS_DIR / host.ns).exists():
                done = run_cmd(["ip", "netns", "pids", host.ns])
                pids += [int(p) for p in done.stdout.split() if p.strip().isdigit()]
        return pids

    def stop(self, proc: subprocess.Popen, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        """SIGTERM, SIGKILL after ``timeout_s`` (zenoh_helpers.stop_process); its exit code (None if already reaped)."""
        from zenoh_helpers import stop_process

        if proc in self.procs:
            self.procs.remove(proc)
        return stop_process(proc, timeout_s)

    def close(self) -> list[str]:
        """Stop every process (last started first), kill leftovers inside the namespaces, delete the
        namespaces. Returns what went wrong (for the caller to report); never raises."""
        problems: list[str] = []
        for proc in reversed(list(self.procs)):
            try:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGCONT)
                self.stop(proc)
            except Exception as err:  # noqa: BLE001 - clean up the rest anyway
                problems.append(f"stopping {proc.args}: {err}")
        for pid in self.pids_inside():
            problems.append(f"pid {pid} was still inside a test namespace: killed")
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while self.pids_inside() and time.monotonic() < deadline:
            time.sleep(0.05)
        for host in reversed(list(self.machines.values())):
            done = run_cmd(["ip", "netns", "del", host.ns])
            if done.returncode != 0 and (NETNS_DIR / host.ns).exists():
                problems.append(f"`ip netns del {host.ns}` failed: {done.stderr.strip()}")
        self.machines.clear()
        self.hub = None
        return problems


# ---------------------------------------------------------------- the learner, with its dispatcher's counters


def learner_command(args: Sequence[str]) -> list[str]:
    """``python`` arguments running :func:`learner_with_stats_main` with place-learner's flags ``args``."""
    code = (
        f"import sys; sys.path.insert(0, {str(TESTS_DIR)!r}); import netns; sys.exit(netns.learner_with_stats_main())"
    )
    return ["-c", code, *args]


def learner_with_stats_main() -> int:
    """``place-learner``'s main, its Dispatcher printing its counters after every evaluate."""
    from dataclasses import asdict

    from placectl.learner import service  # first: it sets the BLAS thread limits before numpy is imported

    class CountingDispatcher(service.Dispatcher):
        def evaluate(self, job_id, iteration, *args, **kwargs):
            try:
                return super().evaluate(job_id, iteration, *args, **kwargs)
            finally:
                line = json.dumps({"job_id": job_id, "iteration": iteration, "at": time.time(), **asdict(self.stats)})
                print(f"{STATS_PREFIX} {line}", file=sys.stderr, flush=True)

    service.Dispatcher = CountingDispatcher
    return int(service.main() or 0)


def dispatch_stats(stderr: str) -> list[dict]:
    """The counters printed by :func:`learner_with_stats_main`, in order (cumulative since the learner started)."""
    return [json.loads(line.split(STATS_PREFIX, 1)[1]) for line in stderr.splitlines() if STATS_PREFIX in line]
