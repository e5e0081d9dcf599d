"""``cable-robot view --web`` (cable_robot/app/view.py): rerun's web viewer and a recording,
served from this machine; checked over HTTP, and in headless Chromium where it is installed
(``.ci/run`` installs Debian's ``chromium``)."""

from __future__ import annotations

import base64
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np
import pytest

#: The colour the test recording's series is drawn in: seen in a screenshot, it can only come from the data.
MAGENTA = (255, 0, 255)


def _recording(path: Path) -> Path:
    """A complete recording of one sine series, drawn thick in :data:`MAGENTA`."""
    import rerun as rr

    rec = rr.RecordingStream("view_test")
    rec.save(str(path))
    rec.log("signal", rr.SeriesLines(colors=[list(MAGENTA)], widths=[8.0]), static=True)
    for i in range(200):
        rec.set_time("time", duration=0.01 * i)
        rec.log("signal", rr.Scalars(math.sin(i / 20)))
    rec.disconnect()
    return path


@pytest.fixture
def served(tmp_path):
    """``cable-robot view --web`` running on a test recording: (process, viewer URL)."""
    from cable_robot.app.view import free_port

    rrd = _recording(tmp_path / "signal.rrd")
    exe = Path(sys.executable).with_name("cable-robot")
    proc = subprocess.Popen([str(exe), "view", "--web", str(rrd), "--port", str(free_port())], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if "open http://" in line:
                url = line.split("open ", 1)[1].split()[0]
        assert url is not None, proc.stderr.read() if proc.poll() is not None else "no address printed"
        yield proc, url
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)


def test_web_serves_the_viewer_and_the_recording_until_ctrl_c(served):
    proc, url = served
    with urllib.request.urlopen(url, timeout=30) as r:
        page = r.read().decode()
    assert r.status == 200 and "re_viewer" in page  # rerun's web viewer
    base = url.split("/?", 1)[0]
    with urllib.request.urlopen(f"{base}/re_viewer_bg.wasm", timeout=60) as r:
        assert r.status == 200 and len(r.read()) > 1_000_000  # the viewer itself
    grpc = urllib.parse.unquote(url.split("url=", 1)[1])  # rerun+http://127.0.0.1:PORT/proxy
    port = int(grpc.rsplit(":", 1)[1].split("/")[0])
    with socket.create_connection(("127.0.0.1", port), timeout=10):  # the recording's server listens
        pass
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C ends it: status 130, as for any interrupted command
    assert proc.wait(timeout=30) == 130
    err = proc.stderr.read()
    assert "stopped serving" in err and "Traceback" not in err, err


def _screenshots(url: str, until, timeout: float = 150.0) -> np.ndarray:
    """Open ``url`` in headless Chromium (DevTools protocol) and take screenshots until
    ``until(image)`` or ``timeout`` [s]; the last one, as an (h, w, 3) uint8 array."""
    import matplotlib.image as mpimg
    import websocket  # websocket-client

    from cable_robot.app.view import free_port

    port = free_port()
    profile = tempfile.mkdtemp(prefix="chromium-")
    browser = subprocess.Popen([shutil.which("chromium"), "--headless=new", "--no-sandbox", f"--user-data-dir={profile}",
                                f"--remote-debugging-port={port}", "--remote-allow-origins=*",
                                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1280,800",
                                "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        tabs = None
        while tabs is None and time.monotonic() < deadline:
            try:
                tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=5))
            except OSError:
                time.sleep(0.2)
        tab = next(t for t in tabs if t["type"] == "page")
        ws = websocket.create_connection(tab["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
        calls = iter(range(1, 10**6))

        def call(method, **params):
            n = next(calls)
            ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                msg = json.loads(ws.recv())
                if msg.get("id") == n:
                    return msg.get("result", {})

        call("Page.enable")
        call("Page.navigate", url=url)
        image = None
        while time.monotonic() < deadline:
            time.sleep(2.0)
            png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
            with tempfile.NamedTemporaryFile(suffix=".png") as f:
                f.write(png)
                f.flush()
                image = (mpimg.imread(f.name)[:, :, :3] * 255).round().astype(np.uint8)
            if until(image):
                break
        assert call("Runtime.evaluate", expression="document.title")["result"]["value"] == "Rerun Viewer"
        ws.close()
        return image
    finally:
        os.killpg(browser.pid, signal.SIGKILL)
        browser.wait(timeout=30)
        shutil.rmtree(profile, ignore_errors=True)


def _magenta(image: np.ndarray) -> int:
    r, g, b = (image[:, :, i].astype(int) for i in range(3))
    return int(np.sum((r > 200) & (g < 80) & (b > 200)))


@pytest.mark.skipif(shutil.which("chromium") is None, reason="no headless Chromium (Debian's chromium package)")
def test_headless_chromium_shows_the_served_recording(served, tmp_path):
    """The page is the viewer, and its screenshot shows the recording's magenta sine curve:
    the data went from the file through the server into the browser's plot."""
    pytest.importorskip("websocket", reason="the DevTools client websocket-client (test extra)")
    _, url = served
    image = _screenshots(url, until=lambda im: _magenta(im) > 3000)
    import matplotlib.image as mpimg

    mpimg.imsave(tmp_path / "viewer.png", image)  # kept with the test's files, to look at
    assert _magenta(image) > 3000, f"no plotted series in the screenshot {tmp_path / 'viewer.png'}"
