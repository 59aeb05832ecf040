"""A screenshot of a run in Rerun's viewer, for docs/missions.md: ``python docs/viewer_screenshot.py``.

Runs ``missions/mujoco_kick_to_goal.yaml`` with ``--log rerun``, serves the recording with
Rerun's own web viewer (``rerun --serve-web --renderer webgl``), opens it in headless
Chromium (Debian's ``chromium``, WebGL on its SwiftShader software renderer) through the
DevTools protocol, waits for the viewer to load and draw, and writes
docs/figures/rerun_viewer.png.

Why the web viewer: on a machine without a GPU, Rerun's native viewer under Xvfb finds
Mesa's OpenGL unable to render to R32Float textures and exits, and on Mesa's Vulkan
(lavapipe) it opens a window that stays black. Needs the [logs], [mujoco] and [docs]
extras and ``apt-get install chromium``.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

import websockets

DOCS = Path(__file__).resolve().parent
#: seconds the viewer gets to load its WebAssembly and the recording, and to draw (SwiftShader is slow)
SETTLE = 60.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(url: str, seconds: float = 30.0) -> bytes:
    end = time.monotonic() + seconds
    while True:
        try:
            return urllib.request.urlopen(url, timeout=2).read()
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.3)


async def capture(ws_url: str, page: str, out: Path) -> None:
    """Navigate the tab at ``ws_url`` to ``page``, let it settle, and write its PNG to ``out``."""
    async with websockets.connect(ws_url, max_size=None) as ws:
        counter = 0

        async def call(method: str, **params) -> dict:
            nonlocal counter
            counter += 1
            await ws.send(json.dumps({"id": counter, "method": method, "params": params}))
            while True:
                message = json.loads(await ws.recv())
                if message.get("id") == counter:
                    return message.get("result", {})

        await call("Page.enable")
        await call("Page.navigate", url=page)
        await asyncio.sleep(SETTLE)
        shot = await call("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(shot["data"]))


def main() -> int:
    work = Path(tempfile.mkdtemp())
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    mission = DOCS.parent / "missions" / "mujoco_kick_to_goal.yaml"
    run = [sys.executable, "-m", "hqp", "run", str(mission), "--out", str(work), "--log", "rerun", "--quiet"]
    subprocess.run(run, check=True, env=env)
    grpc, web, debug = free_port(), free_port(), free_port()
    viewer = subprocess.Popen(
        [
            "rerun",
            "--serve-web",
            "--renderer",
            "webgl",
            "--port",
            str(grpc),
            "--web-viewer-port",
            str(web),
            str(work / "run.rrd"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    browser = subprocess.Popen(
        [
            "chromium",
            "--headless=new",
            "--no-sandbox",
            "--use-gl=angle",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--window-size=1400,860",
            f"--remote-debugging-port={debug}",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(f"http://127.0.0.1:{web}")
        tabs = json.loads(wait_for(f"http://127.0.0.1:{debug}/json"))
        ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")
        source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
        out = DOCS / "figures" / "rerun_viewer.png"
        asyncio.run(capture(ws_url, f"http://127.0.0.1:{web}/?url={source}&renderer=webgl", out))
        print(f"wrote {out}")
    finally:
        browser.terminate()
        viewer.terminate()
    return 0


if __name__ == "__main__":
    sys.exit(main())
