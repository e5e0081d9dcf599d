"""Rerun recordings of trajectories and studies, for scrubbing through them on a timeline.

rerun-sdk is imported only when a recording is made. A recording (``.rrd``) holds, on
one timeline ``time`` [s]:

- ``robot/``: static geometry: base anchors, the base frame, and the URDF where rerun's
  loader takes it;
- per trajectory, under its own entity path (``<root>``, e.g. ``paper/dlcc/rest/K20``):

  - ``<root>/platform``: the platform pose (a transform) with its outline (a loop through
    its anchors; none for a point mass, whose one anchor is drawn as a ball) and anchors as
    children, in the platform frame;
  - ``<root>/cables``: the n cables as line strips whose colour shows the tension
    (blue slack-free low, red at the highest tension of the path); a slack cable
    (T < 0) is drawn magenta and thin;
  - ``<root>/torque/motor_i/{tau,upper,lower}``: motor torque [N m] and its
    speed-dependent bounds U+ and max(U-, 0), at the solver's mesh nodes;
  - ``<root>/tension/cable_i`` [N], ``<root>/motor_speed/motor_i`` [rad/s],
    ``<root>/cable_length/cable_i`` [m] and, for flexible drives,
    ``<root>/spring_twist/motor_i`` = beta' - beta(X) [rad] (positive when the spring
    pulls: T = (K twist - j betadd) / r, docs/model.md section 2);
  - ``<root>/info``: a markdown summary (payload, status, accuracy, message) and the same
    as properties (``AnyValues``).

The 3D entities are logged at up to ``frames`` uniformly spaced instants (interpolated);
the time series at every mesh node. The file is written to a temporary name and moved
into place when the recording is closed, so a failed run never leaves a truncated
``.rrd``. Read a recording back with :func:`read_recording`.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import MissingDependencyError, RecordingError

APPLICATION_ID = "cable_robot"


def _rr():
    try:
        import rerun as rr
    except ImportError as exc:  # pragma: no cover - rerun-sdk is a dependency
        raise MissingDependencyError("rerun-sdk is needed for recordings: pip install rerun-sdk (or pass --no-rerun)", value="rerun-sdk",
                                     name="rerun") from exc
    return rr


def entity_name(text: str) -> str:
    """A safe entity-path component: ``"K=20"`` -> ``"K20"``, ``"23.5 kg"`` -> ``"23_5kg"``."""
    s = re.sub(r"[=\s]+", "", str(text)).replace(".", "_")
    return re.sub(r"[^A-Za-z0-9_\-]", "_", s)


def platform_outline(anchors: np.ndarray) -> np.ndarray | None:
    """A closed loop through the platform's distinct anchors [m], in the order of their angle
    about the platform's z axis; None when they are one point (a point mass, drawn as a ball)."""
    pts = np.unique(np.round(np.asarray(anchors, float), 12), axis=0)
    if len(pts) < 2:
        return None
    centre = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]), kind="stable")
    return np.vstack([pts[order], pts[order][:1]])


def tension_colours(T: np.ndarray, t_max: float) -> np.ndarray:
    """RGB colours (uint8, (..., 3)) of tensions: blue (0 N) to red (``t_max``), magenta if T < 0."""
    T = np.asarray(T, float)
    s = np.clip(T / max(t_max, 1e-9), 0.0, 1.0)[..., None]
    low, high = np.array([40.0, 90.0, 255.0]), np.array([230.0, 30.0, 30.0])
    rgb = (1 - s) * low + s * high
    rgb = np.where((T < 0)[..., None], np.array([255.0, 0.0, 255.0]), rgb)
    return rgb.astype(np.uint8)


class Recording:
    """A rerun recording written to ``path`` when closed (use as a context manager).

    Args:
        path: The ``.rrd`` file to write.
        name: Recording name shown in the viewer.
    """

    def __init__(self, path: str | Path, name: str = "cable_robot") -> None:
        rr = _rr()
        self.rr = rr
        self.path = Path(path)
        self._commit = atomic_path(self.path)
        self._tmp = self._commit.__enter__()
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=None, make_default=False)
        self.rec.send_recording_name(name)
        self.rec.save(str(self._tmp))
        self._robot_logged = False
        self.entities: list[str] = []

    # ------------------------------------------------------------------ context
    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(keep=exc_type is None)

    def close(self, keep: bool = True) -> Path | None:
        """Flush and move the file into place (``keep``), or delete it.

        Returns:
            The path written, or None.
        """
        if self.rec is None:
            return self.path if keep else None
        self.rec.flush()
        self.rec.disconnect()
        self.rec = None
        if keep:
            self._commit.__exit__(None, None, None)
            return self.path
        self._commit.__exit__(RuntimeError, RuntimeError("recording discarded"), None)
        return None

    # ------------------------------------------------------------------ robot
    def log_robot(self, robot, root: str = "robot") -> None:
        """Static geometry: base anchors, the base frame and (if rerun loads it) the URDF."""
        rr, rec = self.rr, self.rec
        a = robot.structure.base_anchor_positions
        rec.log(f"{root}/base_anchors", rr.Points3D(a, radii=0.015, colors=[[90, 90, 90]],
                                                    labels=[f"a{i + 1}" for i in range(len(a))]), static=True)
        rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(f"{root}/info", rr.TextDocument(
            f"# {robot.name}\n\n- URDF: `{robot.config.urdf}`\n- cables: {robot.n}\n"
            f"- platform mass: {robot.structure.platform_mass:.3f} kg\n"
            f"- task: X0 = {list(robot.task.x0)} -> Xf = {list(robot.task.xf)} in {robot.task.tf} s\n",
            media_type=rr.MediaType.MARKDOWN), static=True)
        try:  # rerun's built-in URDF loader, where this build has it
            rec.log_file_from_path(str(robot.config.urdf), entity_path_prefix=f"{root}/urdf", static=True)
        except Exception:  # noqa: BLE001 - optional extra; the geometry above is complete
            pass
        self._robot_logged = True

    # ------------------------------------------------------------------ trajectory
    def log_trajectory(self, robot, result, root: str, *, frames: int = 201, label: str | None = None) -> None:
        """Log one trajectory (a :class:`~cable_robot.solvers.result.TrajectoryResult`) under ``root``."""
        with warnings.catch_warnings():  # rerun casts to float32; a diverged solve overflows it
            warnings.filterwarnings("ignore", "overflow encountered in cast", RuntimeWarning)
            self._log_trajectory(robot, result, root, frames=frames, label=label)

    def _log_trajectory(self, robot, result, root: str, *, frames: int, label: str | None) -> None:
        rr, rec = self.rr, self.rec
        if not self._robot_logged:
            self.log_robot(robot)
        m = robot.kinematics.nx
        n = robot.n
        t = np.asarray(result.t, float)
        times = rr.TimeColumn("time", duration=t)

        def series(path: str, values: np.ndarray, name: str, colour=None, width: float = 1.5) -> None:
            rec.log(path, rr.SeriesLines(names=name, widths=width, **({"colors": [colour]} if colour else {})),
                    static=True)
            rec.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=np.asarray(values, float)))

        for i in range(n):
            base = f"{root}/torque/motor_{i + 1}"
            series(f"{base}/tau", result.tau[i], f"tau{i + 1} [N m]", [31, 119, 180], 2.0)
            series(f"{base}/upper", result.upper[i], f"U+{i + 1} [N m]", [120, 120, 120], 1.0)
            series(f"{base}/lower", result.lower[i], f"lower{i + 1} [N m]", [170, 170, 170], 1.0)
            series(f"{root}/tension/cable_{i + 1}", result.tension[i], f"T{i + 1} [N]")
            series(f"{root}/motor_speed/motor_{i + 1}", result.motor_speed[i], f"w{i + 1} [rad/s]")
            series(f"{root}/cable_length/cable_{i + 1}", result.cable_lengths[i], f"q{i + 1} [m]")
        if result.model == "flexible":
            K = result.stiffness
            params = robot.flexible_parameters(result.payload, K)
            beta = np.asarray(robot.kinematics.drum_angles.map(t.size)(result.x[:m], params["beta0"],
                                                                      params["q0"]))
            twist = result.x[2 * m:2 * m + n] - beta  # > 0 when the spring pulls the cable
            for i in range(n):
                series(f"{root}/spring_twist/motor_{i + 1}", twist[i], f"twist{i + 1} [rad]")

        # 3D: platform pose, outline and cables at uniformly spaced instants
        tf = np.linspace(t[0], t[-1], min(frames, t.size))
        X = np.vstack([np.interp(tf, t, row) for row in result.x[:m]])
        T = np.vstack([np.interp(tf, t, row) for row in result.tension])
        t_max = float(np.max(result.tension))
        c_local = robot.structure.platform_anchor_positions
        ring = platform_outline(c_local)
        if ring is not None:
            rec.log(f"{root}/platform/outline", rr.LineStrips3D([ring], radii=0.006, colors=[[40, 40, 40]]),
                    static=True)
        rec.log(f"{root}/platform/anchors", rr.Points3D(c_local, radii=0.012 if ring is not None else 0.04,
                                                        colors=[[40, 40, 40]]), static=True)
        pose = robot.kinematics.platform_pose
        anchors = robot.kinematics.anchors
        trail = np.empty((tf.size, 3))  # the platform origin in B [m] (X[:3] only for a spatial chain)
        for k, tk in enumerate(tf):
            rec.set_time("time", duration=float(tk))
            p, R = pose(X[:, k])
            trail[k] = np.asarray(p).ravel()
            rec.log(f"{root}/platform", rr.Transform3D(translation=np.asarray(p).ravel(), mat3x3=np.asarray(R)))
            a, c = anchors(X[:, k])
            a, c = np.asarray(a).T, np.asarray(c).T
            slack = T[:, k] < 0
            rec.log(f"{root}/cables", rr.LineStrips3D(
                np.stack([a, c], axis=1), colors=tension_colours(T[:, k], t_max),
                radii=np.where(slack, 0.002, 0.005), labels=[f"T{i + 1} {T[i, k]:.1f} N" for i in range(n)]))
            rec.log(f"{root}/path", rr.Points3D(trail[:k + 1], radii=0.003, colors=[[31, 119, 180]]))
        rec.reset_time()

        s = result.summary()
        title = label or root
        rec.log(f"{root}/info", rr.TextDocument(
            f"## {title}\n\n| field | value |\n|---|---|\n"
            + "".join(f"| {k} | {s[k]} |\n" for k in ("model", "stiffness", "payload_kg", "boundary", "status",
                                                      "success", "accuracy", "max_residual", "cost",
                                                      "peak_torque_ratio", "min_tension_N", "solve_time_s"))
            + f"\n{s['message']}\n", media_type=rr.MediaType.MARKDOWN), static=True)
        rec.log(f"{root}/info", rr.AnyValues(model=s["model"], payload_kg=float(s["payload_kg"]),
                                             status=s["status"], success=bool(s["success"]),
                                             accuracy=float(s["accuracy"]), boundary=s["boundary"]), static=True)
        self.entities.append(root)

    def log_text(self, entity: str, markdown: str) -> None:
        """A static markdown document (e.g. a study's table)."""
        self.rec.log(entity, self.rr.TextDocument(markdown, media_type=self.rr.MediaType.MARKDOWN), static=True)


def record_trajectory(robot, result, path: str | Path, root: str | None = None) -> Path:
    """Write one trajectory to ``path`` (``.rrd``); returns the path."""
    root = root or f"{result.boundary}/{entity_name(_model_label(result))}/{entity_name(f'{result.payload:.2f}kg')}"
    with Recording(path, name=f"cable_robot {root}") as rec:
        rec.log_robot(robot)
        rec.log_trajectory(robot, result, root)
    return Path(path)


def _model_label(result) -> str:
    return "rigid" if result.model == "rigid" else f"K={result.stiffness:g}"


def record_study(robot, study, path: str | Path) -> Path:
    """Write a :class:`cable_robot.app.study.result.StudyResult` to ``path``: every path under ``paper/...``.

    Entity paths: ``paper/paths_<payload>kg/<model>``, ``paper/dlcc/<boundary>/<model>``
    (the optimum at the indirect DLCC) and ``paper/verification/<model>_<payload>kg``.
    """
    with Recording(path, name=f"cable_robot paper study on {study.robot}") as rec:
        rec.log_robot(robot)
        rec.log_text("paper/table", "```\n" + study.table() + "\n```")
        for label, res in study.paths.items():
            rec.log_trajectory(robot, res, f"paper/paths_{entity_name(f'{res.payload:.2f}kg')}/{entity_name(label)}",
                               label=f"{label}, {res.payload:g} kg")
        for row in study.rows:
            if row.indirect.best is not None:
                rec.log_trajectory(robot, row.indirect.best, f"paper/dlcc/{row.boundary}/{entity_name(row.model)}",
                                   label=f"{row.model} at its {row.boundary} DLCC, {row.indirect.dlcc:.3f} kg")
        v = study.verification_path
        if v is not None:
            rec.log_trajectory(robot, v, f"paper/verification/{entity_name(_model_label(v))}_"
                                         f"{entity_name(f'{v.payload:.2f}kg')}", label="verification")
    return Path(path)


def read_recording(path: str | Path) -> dict:
    """Read an ``.rrd`` back with rerun's reader: ``{entity_path: [arrow RecordBatch, ...]}``.

    Uses ``rerun.chunk.RrdReader(path).stream().collect()`` (rerun-sdk 0.46). Only a
    complete recording is read: rerun writes a footer when a recording is closed, and a
    file without one (a writer that stopped, a copy cut short) is refused, not read up to
    its last whole message as rerun would. Rerun's own warnings (Python warnings and the
    log lines of its Rust core on stderr) are caught and put into the error's message.

    Raises:
        RecordingError: ``path`` is no regular file, is no rerun recording, or is
            incomplete (no footer); the message says which, with rerun's words.
    """
    from ..files import describe, is_regular_file

    path = Path(path)
    if not is_regular_file(path):
        raise RecordingError(f"{path} {describe(path)}: a recording is an .rrd file (write one with "
                             "`cable-robot paper` or `cable-robot solve`)", value=str(path), name="path")
    import rerun.chunk as rc

    with warnings.catch_warnings(record=True) as caught, _stderr_lines() as logged:
        warnings.simplefilter("always")
        try:
            store = rc.RrdReader(str(path)).stream().collect()
            out: dict = {}
            for chunk in store.stream().to_chunks():
                out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
        except Exception as exc:  # noqa: BLE001 - rerun's reader raises several types
            problem, error = f"not a readable rerun recording ({type(exc).__name__}: {exc})", exc
        else:
            problem, error = None, None
    said = [_first_sentence(str(w.message)) for w in caught] + [_first_sentence(_plain(ln)) for ln in logged]
    fix = "pass an .rrd file that cable-robot wrote"
    if problem is None and any("no footer" in m for m in said):
        problem = "incomplete: it has no footer (the writer stopped before closing it, or the copy was cut short)"
        fix = "write it again (the command that wrote it, or a full copy)"
    if problem is not None:
        rerun_said = f" (rerun: {'; '.join(dict.fromkeys(said))})" if said else ""
        raise RecordingError(f"{path} is {problem}{rerun_said}; {fix}", value=str(path), name="path") from error
    return out


class _stderr_lines:
    """Capture what is written to file descriptor 2 (rerun's Rust log) as lines."""

    def __enter__(self) -> list[str]:
        import os
        import sys
        import tempfile

        sys.stderr.flush()
        self.lines: list[str] = []
        self._tmp = tempfile.TemporaryFile(mode="w+b")
        self._saved = os.dup(2)
        os.dup2(self._tmp.fileno(), 2)
        return self.lines

    def __exit__(self, *exc) -> None:
        import os
        import sys

        sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._tmp.seek(0)
        text = self._tmp.read().decode(errors="replace")
        self._tmp.close()
        self.lines.extend(line for line in text.splitlines() if line.strip())


def _first_sentence(text: str) -> str:
    """The first line of ``text`` up to its first full stop."""
    line = text.strip().splitlines()[0] if text.strip() else ""
    return line.split(". ")[0].rstrip(".")


def _plain(line: str) -> str:
    """A log line without its ANSI colours, timestamp and level."""
    line = re.sub(r"\x1b\[[0-9;]*m", "", line).strip()
    return re.sub(r"^\S+Z\s+(WARN|INFO|ERROR|DEBUG)\s+", "", line)


def scalar_series(batches, column: str = "Scalars:scalars", index: str = "time") -> tuple[np.ndarray, np.ndarray]:
    """(time [s], values) of a scalar entity read by :func:`read_recording`, sorted by time."""
    ts, vs = [], []
    for rb in batches:
        if column not in rb.schema.names or index not in rb.schema.names:
            continue
        tcol = rb.column(index)
        tv = np.asarray(tcol.cast("int64").to_numpy(zero_copy_only=False), float) * 1e-9  # duration [ns]
        vals = rb.column(column).to_pylist()
        ts.append(tv)
        vs.append(np.array([v[0] if isinstance(v, list) else v for v in vals], float))
    if not ts:
        return np.array([]), np.array([])
    t, v = np.concatenate(ts), np.concatenate(vs)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]
