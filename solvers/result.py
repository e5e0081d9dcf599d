"""Result objects of the optimal-control solvers, with atomic save and load.

A :class:`TrajectoryResult` carries the time grid, states, costates, torques (at the
nodes and at the interval midpoints), their bounds, tensions, cable lengths and motor
speeds, and the outcome (``success``, ``status`` (:class:`SolveStatus`) and ``message``),
plus statistics. Both methods return it: the indirect TPBVP (:mod:`.tpbvp`) and the
direct NLP (:mod:`.direct`; ``stats["method"]`` says which). :meth:`TrajectoryResult.save` writes ``<stem>.npz`` then
``<stem>.json``, each to a temporary file renamed into place, so an interrupted run
never leaves a half-written result; :func:`load_result` requires both.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
from pathlib import Path

import numpy as np

from ..atomic import atomic_set, dumps
from ..errors import ResultFileError
from .replay import TorqueInterpolant, midpoint_linear


class SolveStatus(enum.Enum):
    """Outcome of a solve (the first four mirror ``solve_bvp``'s status codes).

    ``WORK_LIMIT`` is the deterministic work cap (``TPBVPOptions.max_evaluations``);
    ``TIME_LIMIT`` the optional CPU-time safety net (``TPBVPOptions.time_limit``), the only
    outcome that can depend on the machine's speed. ``INFEASIBLE`` and ``NLP_FAILED`` are
    the direct method's: IPOPT found the constraints locally infeasible, or stopped for
    another reason (its own status is in ``stats["ipopt_status"]``); it reports its
    iteration cap as ``WORK_LIMIT``. ``TENSION_VIOLATED``: converged and accurate, but a cable
    tension leaves its bounds [T_min, T_max] on the mesh or on the replayed path while the
    tension bounds are required (docs/model.md section 3).
    """

    SUCCESS = 0
    MAX_NODES = 1
    SINGULAR_JACOBIAN = 2
    TOLERANCE_NOT_MET = 3
    ACCURACY_NOT_MET = 4
    BOUNDS_VIOLATED = 5
    TIME_LIMIT = 6
    OUT_OF_MEMORY = 7
    WORK_LIMIT = 8
    INFEASIBLE = 9
    NLP_FAILED = 10
    TENSION_VIOLATED = 11


#: The statuses of a solve that converged to a path (:attr:`TrajectoryResult.converged`).
CONVERGED = frozenset({SolveStatus.SUCCESS, SolveStatus.ACCURACY_NOT_MET, SolveStatus.BOUNDS_VIOLATED,
                       SolveStatus.TENSION_VIOLATED})

ARRAYS = ("t", "x", "psi", "tau", "tau_mid", "upper", "lower", "tension", "cable_lengths", "motor_speed")
#: The prefix of the saved arrays of a solve that did not succeed (:meth:`TrajectoryResult.save`).
LAST_ITERATE = "last_iterate_"


@dataclasses.dataclass(frozen=True)
class TrajectoryResult:
    """An optimal trajectory for one payload (docs/model.md sections 4-5).

    Attributes:
        model: ``"rigid"`` or ``"flexible"``.
        payload: m_p [kg].
        stiffness: K [N m/rad] (None for rigid).
        boundary: ``"rest"`` or ``"hold"``.
        t: Time grid [s], (N,).
        x: States, (nx, N); for the indirect ``hold`` (nx + n, N), the last n rows the
            commanded torque.
        psi: Costates, same shape as x (the direct method's are estimates from the
            multipliers of its collocation defects).
        tau: Motor torques at the nodes [N m], (n, N).
        tau_mid: Motor torques at the interval midpoints [N m], (n, N - 1); with ``tau``
            they define the one torque interpolant (:meth:`torque`).
        upper: Upper torque bound U+ [N m], (n, N).
        lower: Lower torque bound max(U-, 0) (pull-only) or U- [N m], (n, N).
        tension: Cable tensions T [N], (n, N).
        cable_lengths: q [m], (n, N).
        motor_speed: w [rad/s], (n, N).
        success: Converged, with accuracy and bounds satisfied.
        status: A :class:`SolveStatus`.
        message: Human-readable outcome.
        accuracy: Eq. 18, 1/2 |x(tf) - xf|^2 after replaying the torques open loop through
            the state equation from x0.
        max_residual: Largest relative collocation residual (indirect), or the NLP's
            largest constraint violation (direct).
        cost: J0 [N^2 m^2 s] (integral of the running cost).
        stats: ``method`` (``"indirect"`` or ``"direct"``), wall time, and per method:
            Newton iterations, nodes, continuation steps, back end (indirect); N,
            IPOPT iterations and status (direct).
        torque_state: For a rigid ``rest`` solve with the tension bounds that took the torque
            as a state (:meth:`cable_robot.solvers.tension_stages.TensionStages._torque_state_stage`):
            the commanded torques and their costates [c; psi_c], (2 n, N), from which the next
            solve of the same system warm-starts; None otherwise.
    """

    model: str
    payload: float
    stiffness: float | None
    boundary: str
    t: np.ndarray
    x: np.ndarray
    psi: np.ndarray
    tau: np.ndarray
    tau_mid: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    tension: np.ndarray
    cable_lengths: np.ndarray
    motor_speed: np.ndarray
    success: bool
    status: SolveStatus
    message: str
    accuracy: float
    max_residual: float
    cost: float
    stats: dict
    torque_state: np.ndarray | None = None

    @property
    def peak_torque_ratio(self) -> float:
        """max over cables and nodes of tau / U+."""
        return float(np.max(self.tau / self.upper))

    @property
    def method(self) -> str:
        """``"indirect"`` (TPBVP) or ``"direct"`` (NLP)."""
        return str(self.stats.get("method", "indirect"))

    def torque(self) -> TorqueInterpolant:
        """The torque as a function of time: quadratic through node, midpoint, node."""
        return TorqueInterpolant(self.t, self.tau, self.tau_mid)

    @property
    def verified(self) -> bool:
        """Whether the torques, replayed open loop from x0, reach the goal: the Eq. 18 accuracy
        within ``stats["accuracy_threshold"]`` (default 1e-6, the TPBVP's epsilon). An indirect
        result that succeeded always is; a direct one says here whether its torques do."""
        return bool(np.isfinite(self.accuracy) and self.accuracy <= float(self.stats.get("accuracy_threshold", 1e-6)))

    @property
    def converged(self) -> bool:
        """Whether the solver converged to a path, whatever the checks after it said: ``success``,
        or a path refused only by its accuracy, torque or tension check (a good warm start or
        seed all the same)."""
        return self.status in CONVERGED

    @property
    def tension_definition(self) -> str:
        """``"tension"`` (every cable tension required within its bounds) or ``"torque-only"``."""
        required = (self.stats.get("tension") or {}).get("required", False)
        return "tension" if required else "torque-only"

    @property
    def min_tension(self) -> float:
        """Smallest cable tension along the path [N]."""
        return float(np.min(self.tension))

    def summary(self) -> dict:
        """The scalar fields, JSON-serialisable.

        The numbers of the path (``cost``, ``max_residual``, ``peak_torque_ratio``,
        ``min_tension_N``) are results only if the solve succeeded. Otherwise they are the
        last iterate's, which may have diverged (a tension of -2e10 N): they are None at the
        top level and kept under ``last_iterate``, so that no reader takes them for results.
        """
        path = {"max_residual": self.max_residual, "cost": self.cost, "peak_torque_ratio": self.peak_torque_ratio,
                "min_tension_N": self.min_tension}
        out = {"method": self.method, "model": self.model, "stiffness": self.stiffness, "payload_kg": self.payload,
               "boundary": self.boundary, "success": self.success, "status": self.status.name,
               "message": self.message, "accuracy": self.accuracy, **path, "verified": self.verified,
               "tension_definition": self.tension_definition, "solve_time_s": self.stats.get("wall_time_s"),
               "stats": self.stats}
        if not self.success:
            out.update({k: None for k in path}, last_iterate=path)
        return out

    def save(self, directory: str | Path, stem: str = "result", extra: dict | None = None) -> Path:
        """Write ``<stem>.npz`` and ``<stem>.json`` into ``directory`` as one set: both or
        neither replace the files there (the JSON, committed last, names the arrays'
        sha256).

        The arrays of a solve that did not succeed are the last iterate's, which may have
        diverged (tensions of -3e12 N): as the summary keeps its numbers under
        ``last_iterate``, the .npz keeps them under ``last_iterate_<name>``
        (:data:`LAST_ITERATE`), so that no reader of the arrays alone takes them for a path.

        Args:
            directory: Where to write [path].
            stem: The files' name without suffix.
            extra: More keys for the JSON (e.g. the command's hint), next to :meth:`summary`'s.

        Returns:
            The JSON path.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in ARRAYS}
        if self.torque_state is not None:
            arrays["torque_state"] = self.torque_state
        if not self.success:
            arrays = {LAST_ITERATE + k: v for k, v in arrays.items()}
        meta = dict(self.summary(), **(extra or {}))
        dumps(meta)  # fail before writing anything: strict JSON (no NaN)
        _atomic_write_pair(directory, stem, lambda f: np.savez(f, **arrays), meta)
        return directory / f"{stem}.json"


def _atomic_write_pair(directory: Path, stem: str, write_npz, meta: dict) -> None:
    """Write both files as one set (:func:`cable_robot.atomic.atomic_set`): the arrays, then
    the JSON, which names the arrays' sha256 (the pair's manifest, committed last)."""
    with atomic_set([directory / f"{stem}.npz", directory / f"{stem}.json"]) as (tmp_npz, tmp_json):
        with open(tmp_npz, "wb") as f:
            write_npz(f)
        tmp_json.write_text(dumps(dict(meta, npz_sha256=_sha256(tmp_npz)), indent=2))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_result(path: str | Path) -> TrajectoryResult:
    """Load a result saved by :meth:`TrajectoryResult.save` (give the .json or .npz path).

    Raises:
        ResultFileError: The .npz is not the one the .json was saved with.
    """
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    meta = json.loads(stem.with_name(stem.name + ".json").read_text())
    npz = stem.with_name(stem.name + ".npz")
    if meta.get("npz_sha256") is not None and _sha256(npz) != meta["npz_sha256"]:
        raise ResultFileError(f"{npz} is not the array file {stem.name}.json was saved with (its sha256 differs): "
                              "the two files come from different saves; save the result again", value=str(npz),
                              name="path")
    with np.load(npz) as data:
        arrays = {k: np.array(data[k if k in data else LAST_ITERATE + k]) for k in (*ARRAYS, "torque_state")
                  if k in data or LAST_ITERATE + k in data}
    if "tau_mid" not in arrays:  # saved before midpoint torques were kept
        arrays["tau_mid"] = midpoint_linear(arrays["tau"])
    return TrajectoryResult(model=meta["model"], payload=meta["payload_kg"], stiffness=meta["stiffness"],
                            boundary=meta["boundary"], success=meta["success"],
                            status=SolveStatus[meta["status"]], message=meta["message"],
                            accuracy=_number(meta["accuracy"], float("inf")),
                            max_residual=_number(_path_value(meta, "max_residual"), float("nan")),
                            cost=_number(_path_value(meta, "cost"), float("nan")), stats=meta["stats"], **arrays)


def _path_value(meta: dict, key: str):
    """A path number of a saved summary: top level, or the last iterate's for a failed solve."""
    value = meta.get(key)
    return value if value is not None else (meta.get("last_iterate") or {}).get(key)


def _number(value, missing: float) -> float:
    """A float field of a saved result; null (a non-finite value, which JSON cannot hold) -> ``missing``."""
    return missing if value is None else float(value)
