"""The videos play in a real browser: Debian's headless Chromium (skipped, saying so, where it is not installed)
loads an MP4 and a WebM of the clean demonstration's rollout from a local HTTP server, plays each for 1.5 s and
draws the frame it reached onto a canvas. The page's result is read with ``--dump-dom``: an image that never
arrives (the server holds it back 3 s) keeps the page's load event, and so the dump, waiting while it plays."""

from __future__ import annotations

import functools
import http.server
import re
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
CHROMIUM = shutil.which("chromium")
PAGE = """<html><body><div id=out>pending</div><video id=v src="{src}" muted preload=auto></video>
<canvas id=c width=160 height=120></canvas><script>
const v = document.getElementById('v'), o = document.getElementById('out');
v.addEventListener('error', () => {{ o.textContent = 'error ' + (v.error && v.error.code); }});
v.addEventListener('loadeddata', () => {{ v.play().then(() => setTimeout(() => {{
  v.pause();
  const g = document.getElementById('c').getContext('2d'); g.drawImage(v, 0, 0);
  const d = g.getImageData(0, 0, 160, 120).data; let s = 0;
  for (let i = 0; i < d.length; i += 4) s += d[i] + d[i + 1] + d[i + 2];
  o.textContent = 'played ' + v.currentTime.toFixed(2) + ' size ' + v.videoWidth + 'x' + v.videoHeight +
    ' duration ' + v.duration.toFixed(2) + ' mean ' + (s / (d.length / 4 * 3)).toFixed(1);
}}, 1500), e => {{ o.textContent = 'play refused ' + e; }}); }});
</script><img src="/held-back"></body></html>"""


class Handler(http.server.SimpleHTTPRequestHandler):
    def do_GET(self) -> None:
        if self.path == "/held-back":
            time.sleep(3.0)
            self.send_error(404)
            return
        super().do_GET()

    def log_message(self, *args) -> None:
        pass


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_mp4_and_webm_play_in_chromium(tmp_path: Path) -> None:
    from placectl.cli.sim_cmd import _replay
    from placectl.schemas.read_options import ReadOptions
    from placectl.video import VideoSpec
    from placectl.video_render import record, write_video

    recording = record(_replay([DEMO], None, None, None, ReadOptions()))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Handler, directory=str(tmp_path)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        for ext in (".mp4", ".webm"):
            write_video(recording, tmp_path / f"clip{ext}", ext, VideoSpec(160, 120, 10))
            (tmp_path / f"page{ext}.html").write_text(PAGE.format(src=f"clip{ext}"))
            url = f"http://127.0.0.1:{server.server_address[1]}/page{ext}.html"
            argv = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom", url]
            argv.insert(1, "--autoplay-policy=no-user-gesture-required")
            dom = subprocess.run(argv, capture_output=True, text=True, timeout=60).stdout
            got = re.search(r'<div id="out">([^<]*)', dom)
            assert got is not None, dom[-500:]
            m = re.fullmatch(r"played ([\d.]+) size 160x120 duration ([\d.]+) mean ([\d.]+)", got.group(1))
            assert m is not None, f"{ext}: {got.group(1)}"
            assert float(m.group(1)) > 0.5 and abs(float(m.group(2)) - 7.8) < 0.15 and float(m.group(3)) > 20
    finally:
        server.shutdown()
        server.server_close()
