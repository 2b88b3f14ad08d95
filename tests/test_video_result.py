"""``placectl result JOB --video FILE`` against real processes: a router, a place-gateway (temp database) and a
place-encoder. A stand-in learner in this process (the gateway's claim / finish protocol, no search) finishes a job
with a result document whose learned sequence is the clean demonstration's encoding; the CLI fetches it from the
gateway and films its rollout."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import encoder_args, running, running_router, service_env

from placectl.clients import gateway as gw
from placectl.errors import ExitCode
from placectl.transport.config import connect_session

pytestmark = pytest.mark.zenoh

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
CLIENT = "t-video"


@pytest.fixture(scope="module")
def endpoint(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    tmp = tmp_path_factory.mktemp("video-result")
    with running_router(zenoh_config_file) as endpoint:
        gateway = ["-m", "placectl.gateway.service", "--connect", endpoint, "--config", str(zenoh_config_file)]
        with (
            running([*gateway, "--db", str(tmp / "jobs.sqlite3")], "place-gateway serving"),
            running(encoder_args(endpoint, zenoh_config_file), "place-encoder serving"),
        ):
            yield endpoint


@pytest.fixture(scope="module")
def session(endpoint: str, zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    s = connect_session([endpoint], config_path=zenoh_config_file)
    try:
        deadline = time.monotonic() + 10
        while not gw.gateways_alive(s, timeout_s=1.0):
            assert time.monotonic() < deadline, "the gateway's token never became visible"
            time.sleep(0.02)
        yield s
    finally:
        s.close()


def cli(endpoint: str, config: Path, *args: str) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "placectl", *args, "--connect", endpoint, "--config", str(config)]
    env = service_env({"PLACE_CLIENT_ID": CLIENT, "MPLBACKEND": "Agg"})
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)


def finished_job(session: zenoh.Session, result: bytes) -> str:
    """A job submitted, claimed and finished placed by a stand-in learner with ``result`` as its document."""
    job_id = gw.submit_job(session, DEMO.read_bytes(), client=CLIENT, filename="demo_clean.csv").job_id
    claimed = gw.claim_job(session, "stand-in")
    assert claimed is not None and claimed.job_id == job_id
    summary = {"placed": True, "best_cost": 0.0, "iterations": 1, "rollouts": 2}
    gw.finish_job(session, job_id, "stand-in", "placed", result=result, summary=summary)
    return job_id


def test_result_video_films_the_learned_rollout(
    endpoint: str, session: zenoh.Session, zenoh_config_file: Path, tmp_path: Path
) -> None:
    import av

    from placectl.dmp.pipeline import encode_demo
    from placectl.schemas.encode import EncodeOptions

    seq = json.loads(encode_demo(DEMO.read_bytes(), EncodeOptions()).sequence.model_dump_json())
    job_id = finished_job(session, json.dumps({"learned": seq, "initial": seq}).encode())
    video = tmp_path / "learned.mp4"
    got = cli(endpoint, zenoh_config_file, "result", job_id, "--video", str(video))
    assert got.returncode == 0, got.stderr
    assert f"wrote {video}: 234 frames" in got.stderr and "placed yes" in got.stderr, got.stderr
    data = video.read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")  # +faststart: the index first, a browser plays as it loads
    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.width, stream.height) == ("h264", 640, 480)
        assert sum(1 for _ in container.decode(video=0)) == 234


def test_result_video_refusals(endpoint: str, session: zenoh.Session, zenoh_config_file: Path, tmp_path: Path) -> None:
    bad = cli(endpoint, zenoh_config_file, "result", "job-0123", "--video", str(tmp_path / "x.gif"))
    assert bad.returncode == ExitCode.BAD_INPUT and "must end in .mp4 or .webm" in bad.stderr, bad.stderr
    job_id = finished_job(session, b"")  # placed, but with no result document
    none = cli(endpoint, zenoh_config_file, "result", job_id, "--video", str(tmp_path / "x.webm"))
    assert none.returncode == ExitCode.NOT_FOUND and "no result document: no video" in none.stderr, none.stderr
    assert not (tmp_path / "x.webm").exists()
