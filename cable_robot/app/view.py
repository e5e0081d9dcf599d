"""``cable-robot view``: open a rerun recording, on this screen or in a browser.

The recording is read in full first (:func:`cable_robot.app.recording.read_recording`): an
incomplete or foreign file is refused in one line (exit 2). Then, by what the machine has:

- ``--print``: only list the recording's trajectories;
- ``--web``: serve rerun's web viewer and the recording from this machine (a gRPC server
  holding the recording and an HTTP server of the viewer), print the URL to open here or
  to forward over SSH (``ssh -L PORT:localhost:PORT -L GRPC:localhost:GRPC host``), and
  serve until Ctrl-C (exit status 130, as for any interrupted command);
- with a display and the ``rerun`` viewer: start it, and report it started only once it
  has run for :data:`VIEWER_GRACE_S` (without an X server it dies at once, with its reason);
- otherwise: say how to open the file elsewhere.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from pathlib import Path
from urllib.parse import quote

from . import exitcodes

#: How long a started viewer must stay up to count as started [s] (it fails within it without a display).
VIEWER_GRACE_S = 2.0


def cmd_view(args) -> int:
    import shutil

    from ..errors import RecordingError
    from .recording import read_recording

    path = args.file
    try:
        entities = read_recording(path)
    except RecordingError as exc:
        print(f"cable-robot view: error: {exc}", file=sys.stderr)
        return exitcodes.USAGE
    roots = sorted({e.split("/torque/")[0] for e in entities if "/torque/" in e})
    print(f"{path}: {len(entities)} entities; trajectories:")
    for r in roots:
        print(f"  {r}")
    sys.stdout.flush()
    if args.print_only:
        return exitcodes.OK
    if args.web:
        return serve_web(path, port=args.port)
    viewer = shutil.which("rerun")
    if viewer and _has_display():
        return _start_viewer(viewer, path)
    why = "no display here" if viewer else "the rerun viewer is not on PATH"
    print(f"cannot open a viewer ({why}). `cable-robot view --web {path}` serves it to a browser (over SSH too); "
          f"on a machine with a screen: `pip install rerun-sdk` and run `rerun {path}`.")
    return exitcodes.OK


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _start_viewer(viewer: str, path) -> int:
    """Start the rerun viewer on ``path``; it counts as started once it has run for
    :data:`VIEWER_GRACE_S`. One that exits sooner (no X server behind ``DISPLAY``, no GPU)
    is an error with the viewer's own last words."""
    import subprocess
    import tempfile

    log = tempfile.TemporaryFile(mode="w+b")
    proc = subprocess.Popen([viewer, str(path)], stdout=subprocess.DEVNULL, stderr=log, start_new_session=True)
    try:
        rc = proc.wait(timeout=VIEWER_GRACE_S)
    except subprocess.TimeoutExpired:
        print(f"started the rerun viewer on {path} (pid {proc.pid})")
        return exitcodes.OK
    log.seek(0)
    lines = [ln.strip() for ln in log.read().decode(errors="replace").splitlines() if ln.strip()]
    said = f": {lines[-1][:300]}" if lines else ""
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    print(f"cable-robot view: error: the rerun viewer exited at once (status {rc}){said}; is the display "
          f"{display!r} reachable? Without one, `cable-robot view --web {path}` serves it to a browser, and "
          f"`cable-robot view --print {path}` lists it", file=sys.stderr)
    return exitcodes.FAILED


def free_port() -> int:
    """A TCP port free on this machine now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def web_url(web_port: int, grpc_uri: str) -> str:
    """The address that opens the web viewer on the recording's gRPC server."""
    return f"http://localhost:{web_port}/?url={quote(grpc_uri, safe='')}"


def serve_web(path: Path, *, port: int | None = None, until=None) -> int:
    """Serve rerun's web viewer and the recording ``path`` until Ctrl-C (or ``until()`` is True).

    Args:
        path: A complete recording (checked before).
        port: HTTP port of the viewer (None or 0: a free one); the gRPC server holding the
            recording takes another free port.
        until: Called about every 0.2 s; True stops the server (for tests). None: Ctrl-C only.

    Returns:
        0 once ``until()`` stopped it; 2 if a port is taken. Ctrl-C raises
        :class:`KeyboardInterrupt` after the server stops (the CLI's exit status 130).
    """
    import rerun as rr

    web_port = port or free_port()
    grpc_port = free_port()
    rec = rr.RecordingStream("cable_robot_view", recording_id=f"view-{os.getpid()}")
    try:
        grpc_uri = rr.serve_grpc(grpc_port=grpc_port, recording=rec, server_memory_limit="2GiB")
        rec.log_file_from_path(str(path))
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_uri)
    except Exception as exc:  # noqa: BLE001 - rerun raises several types for a port in use
        print(f"cable-robot view: error: cannot serve the web viewer on port {web_port} ({exc}); pass a free "
              "--port", file=sys.stderr)
        return exitcodes.USAGE
    print(f"serving {path} to a browser: open {web_url(web_port, grpc_uri)}\n"
          f"  (from another machine: ssh -L {web_port}:localhost:{web_port} -L {grpc_port}:localhost:{grpc_port} "
          f"{socket.gethostname()}, then the same address there). Ctrl-C stops it.", flush=True)
    try:
        while until is None or not until():
            time.sleep(0.2)
    finally:  # Ctrl-C goes on to the CLI: exit status 130, as for every interrupted command
        rec.disconnect()
        print("cable-robot view: stopped serving", file=sys.stderr)
    return exitcodes.OK
