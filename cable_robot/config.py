"""Robot and task configuration: frozen dataclasses read from a TOML file.

The TOML file sits beside the URDF (``urdf/default_robot.toml``) and holds what a URDF
cannot: the drives (docs/model.md section 2-3, paper Table 2) and the task (section 7).
It is read with the standard library's :mod:`tomllib`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import ParameterError, RobotDescriptionError
from .files import MISSING, describe, is_regular_file, path_kind
from .toml_schema import DRIVE_KEYS, TENSION_KEYS, TEXT_KEYS, check_layout, unknown_keys_error

BUNDLED_DIR = Path(__file__).resolve().parent.parent / "urdf"
#: Entries of a pose of the usual 6-DOF platform, X = [x, y, z, psi, theta, phi] (docs/model.md
#: section 1); a platform of k chain joints has poses of k entries (:attr:`Task.dof`).
POSE_SIZE = 6


def _bundled_dir() -> Path:
    """Directory of the bundled robots: the installed ``cable_robot/robots`` (a copy of
    the repository's ``urdf/``), else the repository's ``urdf/`` itself."""
    installed = Path(__file__).resolve().parent / "robots"
    if (installed / "default_robot.toml").is_file():
        return installed
    return BUNDLED_DIR


def default_robot_path() -> Path:
    """Path of the default robot's TOML file (docs/model.md section 7)."""
    return _bundled_dir() / "default_robot.toml"


def bundled_robot_path(name: str) -> Path:
    """Path of a bundled robot's TOML file, e.g. ``"wide_robot"``."""
    path = _bundled_dir() / f"{name}.toml"
    if not path.exists():
        choices = sorted(p.stem for p in _bundled_dir().glob("*.toml"))
        raise RobotDescriptionError(f"No bundled robot named {name!r}; choose one of {choices}", value=name,
                                    name="robot")
    return path


def _shown(value: Any) -> str:
    """A value for an error message, also when it is ragged or not numeric."""
    try:
        return str(np.asarray(value).tolist())
    except Exception:  # noqa: BLE001 - only for the message
        return repr(value)


def _not_numeric(value: Any) -> bool:
    """True if value is, or contains, a bool (TOML true/false) or text: float() would
    accept True as 1.0 and "0.05" as 0.05, which hides a typo in the file."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "bUS" or (value.dtype.kind == "O"
                                             and any(_not_numeric(v) for v in value.ravel()))
    if isinstance(value, (list, tuple)):
        return any(_not_numeric(v) for v in value)
    return False


def _per_cable(value: Any, n: int, what: str, source: str, unit: str = "") -> np.ndarray:
    """One number or n numbers (one per cable) as an array of shape (n,), or :class:`ParameterError`."""
    need = f"{source}: {what} must be one number or {n} numbers{unit} (one per cable)"
    if _not_numeric(value):
        raise ParameterError(f"{need}, not a boolean or text; got {_shown(value)}", value=value, name=what)
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{need}, got {_shown(value)} ({exc})", value=value, name=what) from exc
    if arr.size == 1 and arr.ndim == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise ParameterError(f"{need}, got {_shown(value)}", value=value, name=what)
    return arr


def _vector(value: Any, n: int, what: str, source: str, *, positive: bool = True) -> tuple[float, ...]:
    arr = _per_cable(value, n, what, source)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{source}: {what} must be finite, got {arr.tolist()}", value=arr.tolist(), name=what)
    if positive and np.any(arr <= 0):
        raise ParameterError(f"{source}: {what} must be > 0 for every cable, got {arr.tolist()}; "
                             "fix the value in the [drives] table", value=arr.tolist(), name=what)
    return tuple(float(a) for a in arr)


def _tension_vector(value: Any, n: int, what: str, source: str = "drives", *,
                    allow_inf: bool = False) -> tuple[float, ...]:
    """A tension bound [N]: one number or n, each >= 0 (``max_tension`` may be ``inf``)."""
    arr = _per_cable(value, n, what, source, " [N]")
    ok = ~np.isnan(arr) & (np.isfinite(arr) | (allow_inf & (arr > 0)))
    if not np.all(ok) or np.any(arr < 0):
        raise ParameterError(f"{source}: {what} must be a tension >= 0 N for every cable"
                             + (" (or inf: no bound)" if allow_inf else "") + f", got {arr.tolist()}; "
                             "fix the value in the [drives] table", value=arr.tolist(), name=what)
    return tuple(float(a) for a in arr)


def _pose_words(dof: int) -> tuple[str, str]:
    """(the coordinates of a pose, its count in words) for the messages."""
    if dof == POSE_SIZE:
        return "[x, y, z, psi, theta, phi] [m, rad]", "six"
    return "(one per chain joint) [m or rad]", str(dof)


def _pose_numbers(value: Any, what: str, dof: int = POSE_SIZE) -> tuple[float, ...]:
    """A task pose as a tuple of finite floats, or :class:`ParameterError`."""
    coords, count = _pose_words(dof)
    msg = f"task: {what} must be a list of finite numbers {coords}"
    fix = f". Fix: write {what} = [...] with {count} finite numbers"
    if _not_numeric(value):
        raise ParameterError(f"{msg}, not a boolean or text; got {_shown(value)}{fix}", value=value, name=what)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{msg}, got {_shown(value)} ({exc}){fix}", value=value, name=what) from exc
    if arr.ndim != 1:
        raise ParameterError(f"{msg}, got {_shown(value)} (shape {arr.shape}){fix}", value=value, name=what)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{msg}, got {arr.tolist()}{fix}", value=arr.tolist(), name=what)
    return tuple(float(v) for v in arr)


def _number(value: Any, what: str) -> float:
    """A task scalar as a float, or :class:`ParameterError` (bools and text rejected)."""
    if _not_numeric(value):
        raise ParameterError(f"task: {what} must be a number, not a boolean or text; got {value!r}. "
                             f"Fix: write {what} = <number> without quotes", value=value, name=what)
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"task: {what} must be a number, got {value!r}. Fix: write {what} = <number>",
                             value=value, name=what) from exc


@dataclasses.dataclass(frozen=True)
class DriveParameters:
    """Per-cable drive parameters (docs/model.md sections 2-3, paper Table 2).

    Attributes:
        pulley_radius: r [m].
        pulley_inertia: j [kg m^2].
        motor_inertia: j' [kg m^2].
        stiffness: K [N m/rad], the default of the flexible model (a runtime parameter).
        stall_torque: tau_s [N m].
        no_load_speed: omega_m [rad/s].
        min_tension: T_min [N], the least tension each cable must keep (a cable only
            pulls; default 0 for every cable). Optional key of ``[drives]``.
        max_tension: T_max [N], the cable's safe working load (default: none, ``inf``).
            Optional key of ``[drives]``; it must exceed ``min_tension``.
    """

    pulley_radius: tuple[float, ...]
    pulley_inertia: tuple[float, ...]
    motor_inertia: tuple[float, ...]
    stiffness: tuple[float, ...]
    stall_torque: tuple[float, ...]
    no_load_speed: tuple[float, ...]
    min_tension: tuple[float, ...] | None = None
    max_tension: tuple[float, ...] | None = None

    FIELDS = DRIVE_KEYS
    OPTIONAL = TENSION_KEYS

    def __post_init__(self) -> None:
        n = len(self.pulley_radius)
        lo = (0.0,) * n if self.min_tension is None else _tension_vector(self.min_tension, n, "min_tension")
        hi = (math.inf,) * n if self.max_tension is None else _tension_vector(self.max_tension, n, "max_tension",
                                                                                 allow_inf=True)
        bad = [i for i in range(n) if not hi[i] > lo[i]]
        if bad:
            raise ParameterError(f"drives: max_tension must exceed min_tension for every cable; cable(s) {bad} have "
                                 f"min {[lo[i] for i in bad]} N >= max {[hi[i] for i in bad]} N. Fix: raise "
                                 "max_tension or lower min_tension in the [drives] table",
                                 value=[hi[i] for i in bad], name="max_tension")
        object.__setattr__(self, "min_tension", lo)
        object.__setattr__(self, "max_tension", hi)

    @classmethod
    def from_mapping(cls, data: dict, n: int, source: str = "drives") -> "DriveParameters":
        """Build from a mapping of scalars or per-cable lists, validating every value.

        Raises:
            RobotDescriptionError: A parameter is unknown or missing.
            ParameterError: A value has the wrong length, is not a number or is not > 0.
        """
        if not isinstance(data, dict):
            raise RobotDescriptionError(f"{source}: the drive parameters must be a table of {list(cls.FIELDS)}, "
                                        f"got {data!r}", value=data, name="drives")
        unknown = set(data) - set(cls.FIELDS) - set(cls.OPTIONAL)
        if unknown:
            raise unknown_keys_error(source, unknown, cls.FIELDS + cls.OPTIONAL, "drives")
        missing = [f for f in cls.FIELDS if f not in data]
        if missing:
            raise RobotDescriptionError(f"{source}: missing drive parameter(s) {missing}; add them to the "
                                        "[drives] table", value=missing, name="drives")
        values = {f: _vector(data[f], n, f, source) for f in cls.FIELDS}
        for f in cls.OPTIONAL:
            if f in data:
                values[f] = _tension_vector(data[f], n, f, source, allow_inf=f == "max_tension")
        return cls(**values)

    @property
    def n(self) -> int:
        """Number of cables."""
        return len(self.pulley_radius)

    def array(self, name: str) -> np.ndarray:
        """One field as a NumPy array of shape (n,)."""
        return np.asarray(getattr(self, name), dtype=float)

    def with_tension_bounds(self, min_tension=None, max_tension=None) -> "DriveParameters":
        """A copy with other tension bounds [N] (scalar or per cable; None keeps the field)."""
        return dataclasses.replace(self, min_tension=self.min_tension if min_tension is None else min_tension,
                                   max_tension=self.max_tension if max_tension is None else max_tension)

    def with_stiffness(self, stiffness: float | Sequence[float]) -> "DriveParameters":
        """A copy with another stiffness K [N m/rad] (scalar or per cable)."""
        return dataclasses.replace(self, stiffness=_vector(stiffness, self.n, "stiffness", "stiffness"))


@dataclasses.dataclass(frozen=True)
class Task:
    """A point-to-point task (docs/model.md sections 5, 7).

    Attributes:
        x0: Initial pose X(0) [m, rad], one value per chain joint: [x, y, z, psi, theta,
            phi] for the usual 6-DOF platform.
        xf: Final pose X(tf) [m, rad].
        tf: Duration [s].
        payload: Payload mass of the nominal study [kg].
        dof: The platform's degrees of freedom k, the number of entries of a pose (the
            URDF's chain joints; :func:`load_config` sets it).
    """

    x0: tuple[float, ...]
    xf: tuple[float, ...]
    tf: float
    payload: float = 0.0
    dof: int = POSE_SIZE

    def __post_init__(self) -> None:
        # Normalize to floats (frozen: object.__setattr__); the Robot checks the poses' workspace.
        object.__setattr__(self, "x0", _pose_numbers(self.x0, "x0", self.dof))
        object.__setattr__(self, "xf", _pose_numbers(self.xf, "xf", self.dof))
        object.__setattr__(self, "tf", _number(self.tf, "tf"))
        object.__setattr__(self, "payload", _number(self.payload, "payload"))
        wrong = {k: len(getattr(self, k)) for k in ("x0", "xf") if len(getattr(self, k)) != self.dof}
        if wrong:
            coords, count = _pose_words(self.dof)
            has = " and ".join(f"{k} has {m} entries {list(getattr(self, k))}" for k, m in wrong.items())
            raise ParameterError(f"task: {has}; {' and '.join(wrong)} must have {self.dof} entries "
                                 f"{coords}, one per chain joint of the URDF. Fix: give each pose {count} numbers",
                                 value=wrong, name=", ".join(wrong))
        if not (math.isfinite(self.tf) and self.tf > 0):
            raise ParameterError(f"task: tf must be a positive duration in seconds, got {self.tf}. "
                                 "Fix: e.g. tf = 1.0", value=self.tf, name="tf")
        if not (math.isfinite(self.payload) and self.payload >= 0):
            raise ParameterError(f"task: payload must be a mass >= 0 kg, got {self.payload}. "
                                 "Fix: e.g. payload = 0.0 (or leave it out)", value=self.payload, name="payload")


@dataclasses.dataclass(frozen=True)
class RobotConfig:
    """Everything that describes one robot: URDF, frame names, drives and task.

    Attributes:
        urdf: Path of the URDF.
        drives: Drive parameters, one entry per cable.
        task: The nominal task.
        base_frame: Name of the base frame (z down, docs/model.md section 1).
        platform_frame: Name of the platform frame.
        payload_frame: Name of the frame holding the point payload.
        source: The TOML file it was read from.
    """

    urdf: Path
    drives: DriveParameters
    task: Task
    base_frame: str = "base"
    platform_frame: str = "platform"
    payload_frame: str = "payload"
    source: Path | None = None


def _toml_files_in(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("*.toml")) if folder.is_dir() else []


def _not_a_file(path: Path, what: str) -> RobotDescriptionError:
    """The error for a robot path that is no regular file: a directory (with the robot files
    in it), missing (with close matches), or anything else (a device, a FIFO: named)."""
    kind = path_kind(path)
    if kind not in (MISSING, "a directory"):
        return RobotDescriptionError(f"{what} {path} {describe(path)}: pass a robot .toml file (or a .urdf with a "
                                     ".toml of the same stem beside it)", value=str(path), name="path")
    if path.is_dir():
        inside = _toml_files_in(path)
        listed = (f"; it holds {', '.join(inside)}, e.g. {path / inside[0]}" if inside
                  else "; it holds no .toml file")
        return RobotDescriptionError(f"{what} {path} is a directory, not a file: pass a robot .toml file (or a "
                                     f".urdf with a .toml of the same stem beside it){listed}", value=str(path),
                                     name="path")
    near = difflib.get_close_matches(path.name, _toml_files_in(path.parent), n=3)
    hint = f"; did you mean {', '.join(str(path.parent / n) for n in near)}?" if near else ""
    return RobotDescriptionError(f"{what} {path} does not exist; pass a robot .toml or .urdf path{hint}",
                                 value=str(path), name="path")


def read_toml(path: Path) -> dict:
    """Read a TOML file, turning a missing file and syntax errors into :class:`RobotDescriptionError`."""
    path = Path(path)
    if not is_regular_file(path):
        raise _not_a_file(path, "Robot file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RobotDescriptionError(f"{path}: invalid TOML ({exc}); fix the syntax", value=str(path),
                                    name="path") from exc
    except UnicodeDecodeError as exc:
        raise RobotDescriptionError(f"{path}: not a text file ({exc}); pass the robot's .toml file",
                                    value=str(path), name="path") from exc


def robot_files(path: str | Path) -> tuple[Path, dict, Path]:
    """Resolve a robot path into (TOML path, its parsed and layout-checked content, URDF path).

    Args:
        path: ``*.toml`` file (its ``urdf`` key names the URDF, default: same stem), or a
            ``*.urdf`` with a ``*.toml`` of the same stem beside it.

    Raises:
        RobotDescriptionError: The path is a directory, of another kind, or missing; the
            TOML is invalid or has unknown keys (:func:`~cable_robot.toml_schema.check_layout`);
            the URDF it names does not exist.
    """
    path = Path(path).resolve()
    if not is_regular_file(path):
        raise _not_a_file(path, "URDF file" if path.suffix.lower() == ".urdf" else "Robot file")
    if path.suffix.lower() not in (".toml", ".urdf"):
        raise RobotDescriptionError(f"Robot file {path}: expected a .toml robot file (or a .urdf with a .toml of "
                                    f"the same stem beside it), got a {path.suffix or 'suffix-less'!s} file",
                                    value=str(path), name="path")
    is_urdf = path.suffix.lower() == ".urdf"
    toml_path = path.with_suffix(".toml") if is_urdf else path
    if is_urdf and not is_regular_file(toml_path):
        raise RobotDescriptionError(f"URDF {path} needs its drive and task file {toml_path} beside it, which "
                                    f"{describe(toml_path)}. Fix: copy urdf/default_robot.toml there and edit it",
                                    value=str(toml_path), name="path")
    data = read_toml(toml_path)
    check_layout(data, toml_path)
    if is_urdf:
        return toml_path, data, path
    urdf = toml_path.parent / data.get("urdf", toml_path.with_suffix(".urdf").name)
    if urdf.resolve() == toml_path:
        raise RobotDescriptionError(f"{toml_path}: urdf = {data['urdf']!r} names this TOML file itself. Fix: "
                                    "name the robot's .urdf file", value=data["urdf"], name="urdf")
    if not is_regular_file(urdf):
        state = describe(urdf)
        if "urdf" in data:
            raise RobotDescriptionError(f"{toml_path}: urdf = {data['urdf']!r} names {urdf}, which {state}. "
                                        f"Fix: correct urdf = \"...\" in {toml_path} (a path relative to its "
                                        "folder)", value=data["urdf"], name="urdf")
        raise RobotDescriptionError(f"{toml_path} has no urdf key, so its URDF is {urdf}, which {state}. "
                                    f"Fix: add urdf = \"<file>.urdf\" at the top of {toml_path}", value=str(urdf),
                                    name="urdf")
    return toml_path, data, urdf


def load_config(path: str | Path, n_cables: int, *, dof: int = POSE_SIZE,
                files: tuple[Path, dict, Path] | None = None) -> RobotConfig:
    """Read a robot's TOML file (or the TOML beside a URDF of the same stem).

    Args:
        path: ``*.toml`` file, or a ``*.urdf`` with a ``*.toml`` of the same stem beside it.
        n_cables: Number of cables the URDF defines (drive lists must match it).
        dof: The URDF's chain joints k (task poses must have k entries).
        files: The result of :func:`robot_files` for ``path``, if already read.

    Raises:
        RobotDescriptionError: Missing file, invalid TOML, unknown or missing table or key.
        ParameterError: A value of the wrong type, a non-positive or mis-sized parameter,
            a pose without k finite numbers.
    """
    toml_path, data, urdf = files if files is not None else robot_files(path)
    t = data["task"]
    missing = [k for k in ("x0", "xf", "tf") if k not in t]
    if missing:
        raise RobotDescriptionError(f"{toml_path}: [task] needs x0, xf and tf; missing {', '.join(missing)}. "
                                    f"Fix: add {missing[0]} = ... to [task] (see urdf/default_robot.toml)",
                                    value=missing, name="task")
    try:
        task = Task(x0=t["x0"], xf=t["xf"], tf=t["tf"], payload=t.get("payload", 0.0), dof=dof)
    except ParameterError as exc:
        raise ParameterError(f"{toml_path} [task]: {str(exc).removeprefix('task: ')}", value=exc.value,
                             name=exc.name) from exc
    drives = DriveParameters.from_mapping(data["drives"], n_cables, f"{toml_path} [drives]")
    frames = {k: data.get(k, TEXT_KEYS[k]) for k in ("base_frame", "platform_frame", "payload_frame")}
    return RobotConfig(urdf=urdf, drives=drives, task=task, **frames, source=toml_path)
