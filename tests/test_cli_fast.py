"""A fast CLI: ``placectl --help`` imports none of the heavy libraries, and a command facing a port where
nothing listens says so at once instead of after Zenoh's connect retries. No router, no services."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import pytest

from placectl.errors import ExitCode, UnavailableError
from placectl.transport.probe import check_listening, refuses

HEAVY = ("numpy", "scipy", "zenoh", "mujoco", "matplotlib", "pinocchio", "rich", "msgpack", "cma")


def closed_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.parametrize("argv", [["--help"], ["list", "--help"], ["submit", "--help"], ["demo", "--help"]])
def test_help_imports_no_heavy_library(argv: list[str]) -> None:
    code = (
        "import sys\nfrom placectl.cli.app import main\n"
        f"rc = main({argv!r})\n"
        f"print(rc, sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.splitlines()[-1] == "0 []", out


def test_a_refusing_endpoint_is_told_apart_from_a_listening_one() -> None:
    port = closed_port()
    assert refuses(f"tcp/127.0.0.1:{port}")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        listening = f"tcp/127.0.0.1:{server.getsockname()[1]}"
        assert not refuses(listening)
        check_listening([f"tcp/127.0.0.1:{port}", listening])  # one listens: left to zenoh
    for other in ("tls/127.0.0.1:1", "udp/127.0.0.1:1", "tcp/127.0.0.1", "quic/h:1"):
        assert not refuses(other)  # not plain tcp: zenoh's own attempt tells
    check_listening([])
    with pytest.raises(UnavailableError, match=rf"^cannot reach the Zenoh router at tcp/127.0.0.1:{port}: is"):
        check_listening([f"tcp/127.0.0.1:{port}"])


def test_list_with_no_router_says_so_within_the_connect_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    import placectl.transport.config as config
    from placectl.cli.connection import connected

    def not_reached(*args, **kwargs):
        raise AssertionError("zenoh's open was reached: the command waited for its connect retries")

    monkeypatch.setattr(config, "open_session", not_reached)  # the probe must answer before any session
    t0 = time.monotonic()
    with (
        pytest.raises(UnavailableError, match="cannot reach the Zenoh router"),
        connected(f"tcp/127.0.0.1:{closed_port()}", None),
    ):
        pass
    took_s = time.monotonic() - t0
    assert took_s < config.DEFAULT_CONNECT_TIMEOUT_S, f"took {took_s:.2f} s, the CLI's connect timeout or more"
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "from placectl.cli.app import main; main()",
            "list",
            "--connect",
            f"tcp/127.0.0.1:{closed_port()}",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == ExitCode.UNAVAILABLE and "cannot reach the Zenoh router" in proc.stderr


def test_the_cli_needs_no_package_it_does_not_declare() -> None:
    """click comes with the test extras (check-jsonschema), not with placectl: the commands and their option
    flags (a flag left out takes the model's default) work with it unimportable, as after ``setup.sh``."""
    demo = "placectl/examples/demo_clean.csv"
    code = (
        "import sys\nsys.modules['click'] = None\nfrom placectl.cli.app import main\n"
        f"rc = main(['encode', {demo!r}, '--format', 'ur', '--json'])\n"
        "print('rc', rc)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.splitlines()[-1] == "rc 0", done.stderr[-2000:]
    report = json.loads(done.stdout.rsplit("rc 0", 1)[0])
    assert report["read"]["format"] == "ur" and len(report["segments"]) >= 1
