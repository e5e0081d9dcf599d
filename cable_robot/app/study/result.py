"""What the paper's study returns (:mod:`.study`): one row per model and boundary, the
paths, the verification, the physical checks, the table and the JSON summary."""

from __future__ import annotations

import dataclasses

from ...errors import NotFoundError
from ...solvers.dlcc_result import DLCCResult
from ...solvers.result import TrajectoryResult
from ...solvers.verify import Verification
from .config import PAPER_DLCC_KG, StudyConfig


@dataclasses.dataclass(frozen=True)
class CapacityRow:
    """The DLCC of one model under one boundary definition, by both methods, each the
    :class:`~cable_robot.solvers.dlcc_result.DLCCResult` of its ``max_payload``.

    Attributes:
        model: Label (``rigid``, ``K=20``, ...).
        boundary: ``rest`` or ``hold``.
        indirect: The TPBVP bisection (tension bounds required if ``tension``).
        direct: The max-payload NLP with the torque bounds only (the paper's definition).
        direct_tension: The NLP with the tension bounds imposed as well (None if not computed).
        tension: Whether the indirect search required the tension bounds (the study's
            definition); its cross-check is then ``direct_tension``.
        static_capacity: The largest payload held at rest at both ends [kg].
        paper: The paper's value [kg] (rest only; None otherwise).
    """

    model: str
    boundary: str
    indirect: DLCCResult
    direct: DLCCResult
    direct_tension: DLCCResult | None
    static_capacity: float
    paper: float | None
    tension: bool = False

    @property
    def same_direct(self) -> DLCCResult:
        """The direct result of the indirect search's own definition."""
        return self.direct_tension if (self.tension and self.direct_tension is not None) else self.direct

    @property
    def relative_difference(self) -> float:
        """(direct - indirect) / indirect, the direct value of the same definition (nan if
        either failed)."""
        return (self.same_direct.dlcc - self.indirect.dlcc) / self.indirect.dlcc

    @property
    def taut_at_dlcc(self) -> bool:
        """The paper's check (Figs. 7-8): every cable tension within its bounds on the path at the
        indirect DLCC (mesh and replay) and on the direct path of the same definition."""
        b, d = self.indirect.best, self.same_direct.best
        if b is None or d is None:
            return False
        ten = b.stats.get("tension") or {}
        slacks = [ten.get(k) for k in ("min_slack_mesh_N", "min_slack_replay_N")]
        slack = min([s for s in slacks if s is not None] or [b.min_tension])
        return bool(slack >= -1e-6 and d.min_tension >= -1e-6)

    def summary(self) -> dict:
        """JSON-serialisable. The ``direct_*`` fields are the direct result of the search's own
        definition; ``direct_torque_only_kg`` is the torque-only NLP's value beside it. The
        values of a path (tension, replay) are None where the NLP failed and left none."""
        d = self.same_direct
        out = {"model": self.model, "boundary": self.boundary, "indirect_kg": self.indirect.dlcc,
               "indirect_upper_kg": self.indirect.upper, "indirect_success": self.indirect.success,
               "indirect_status": self.indirect.status.name,
               "indirect_message": self.indirect.message, "indirect_tries": len(self.indirect.tries),
               "indirect_wall_s": self.indirect.wall_time_s,
               **_direct_fields("direct", d),
               "direct_N": d.details.get("intervals"), "direct_last_change": d.details.get("last_change"),
               "direct_refinement": d.details.get("refinement"),
               "relative_difference": self.relative_difference, "static_capacity_kg": self.static_capacity,
               "paper_kg": self.paper, "search": self.indirect.summary(),
               "tension_definition": "tension" if self.tension else "torque-only",
               "direct_torque_only_kg": self.direct.dlcc, "direct_torque_only_success": self.direct.success,
               "taut_at_dlcc": self.taut_at_dlcc}
        if self.indirect.best is not None:
            b = self.indirect.best
            out.update({"indirect_min_tension_N": b.min_tension, "indirect_peak_torque_ratio": b.peak_torque_ratio,
                        "indirect_accuracy": b.accuracy, "indirect_epsilon": b.stats.get("epsilon"),
                        "indirect_nodes": b.t.size, "indirect_clip_torque_gap_Nm": b.stats.get("clip_torque_gap_Nm")})
        if self.direct_tension is not None:
            out.update(_direct_fields("direct_tension", self.direct_tension))
        return out


def _direct_fields(prefix: str, d: DLCCResult) -> dict:
    """The summary fields of one direct DLCC, under ``prefix``."""
    b = d.best
    return {f"{prefix}_kg": d.dlcc, f"{prefix}_success": d.success, f"{prefix}_status": d.status.name,
            f"{prefix}_nlp_status": d.details.get("nlp_status"), f"{prefix}_message": d.message,
            f"{prefix}_wall_s": d.wall_time_s,
            f"{prefix}_min_tension_N": None if b is None else b.min_tension,
            f"{prefix}_verified": None if b is None else b.verified,
            f"{prefix}_accuracy": None if b is None else b.accuracy,
            f"{prefix}_tension_inactive": bool(d.details.get("tension_inactive", False))}


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """Everything :func:`run_study` computed.

    Attributes:
        robot: The robot's name.
        config: The study's configuration.
        paths: ``{label: TrajectoryResult}`` at ``config.payload`` (`rest`).
        rows: One :class:`CapacityRow` per boundary and model.
        verification: The verification at ``config.verify_payload`` (None if not run).
        verification_path: The trajectory it verified (None if not run).
        wall_time_s: Total time [s].
        timings: Wall time per stage [s].
    """

    robot: str
    config: StudyConfig
    paths: dict
    rows: tuple[CapacityRow, ...]
    verification: Verification | None
    verification_path: TrajectoryResult | None
    wall_time_s: float
    timings: dict

    def row(self, model: str, boundary: str) -> CapacityRow:
        """The row of ``model`` (label) and ``boundary``."""
        for r in self.rows:
            if r.model == model and r.boundary == boundary:
                return r
        raise NotFoundError(f"no row for model {model!r} and boundary {boundary!r}", value=(model, boundary))

    @property
    def checks(self) -> dict:
        """Physical relations, each True/False (None where it cannot be evaluated)."""
        out = {}
        labels = [m[0] for m in self.config.models]
        bnds = self.config.boundaries
        if "rest" in bnds and "hold" in bnds:
            out["hold_le_rest_indirect"] = all(self.row(m, "hold").indirect.dlcc <= self.row(m, "rest").indirect.dlcc
                                               + self.config.tol for m in labels)
            out["hold_le_rest_direct"] = all(self.row(m, "hold").same_direct.dlcc
                                             <= self.row(m, "rest").same_direct.dlcc + 1e-6 for m in labels)
        if "hold" in bnds:
            out["hold_le_static_capacity"] = all(
                self.row(m, "hold").indirect.dlcc <= self.row(m, "hold").static_capacity + 1e-9
                and self.row(m, "hold").same_direct.dlcc <= self.row(m, "hold").static_capacity + 1e-6
                for m in labels)
        for b in bnds:  # the paper's trend rigid >= K = 20 >= K = 5, as found (within the tolerance)
            ind = [self.row(m, b).indirect.dlcc for m in labels]
            dire = [self.row(m, b).same_direct.dlcc for m in labels]
            out[f"stiffer_carries_more_{b}_indirect"] = bool(all(a >= c - self.config.tol
                                                                 for a, c in zip(ind, ind[1:])))
            out[f"stiffer_carries_more_{b}_direct"] = bool(all(a >= c - 1e-6 for a, c in zip(dire, dire[1:])))
        for r in self.rows:
            out[f"indirect_direct_within_1pct_{r.model}_{r.boundary}"] = bool(abs(r.relative_difference) <= 0.01)
        if self.config.tension:  # the paper's own check: "the tension of whole cables ... is positive"
            out["tensions_positive_at_dlcc"] = all(r.taut_at_dlcc for r in self.rows)
        out["all_converged"] = (all(r.indirect.success and r.same_direct.success for r in self.rows)
                                and all(p.success for p in self.paths.values())
                                and (self.verification_path is None or self.verification_path.success))
        return out

    def table(self) -> str:
        """The DLCC table beside the paper's numbers, as text."""
        definition = ("cables taut (T within its bounds, mesh and replay)" if self.config.tension
                      else "torque bounds only (the paper's definition)")
        lines = [f"DLCC on {self.robot}: indirect (TPBVP bisection, tol {self.config.tol:g} kg) vs direct "
                 f"(Hermite-Simpson NLP, N = {self.config.intervals}); definition: {definition}",
                 f"{'model':<7} {'boundary':<8} {'indirect [kg]':>13} {'direct [kg]':>11} {'diff':>7} "
                 f"{'torque-only direct' if self.config.tension else 'tension direct':>18} {'static':>7} "
                 f"{'paper':>6}  min T [N]"]
        for r in self.rows:
            flag = "" if (r.indirect.success and r.same_direct.success) else "  (not converged: see summary.json)"
            tmin = r.indirect.best.min_tension if r.indirect.best is not None else float("nan")
            other = r.direct if self.config.tension else r.direct_tension
            other_txt = "-" if other is None else f"{other.dlcc:.3f}"
            paper = "-" if r.paper is None else f"{r.paper:g}"
            lines.append(f"{r.model:<7} {r.boundary:<8} {r.indirect.dlcc:>13.3f} {r.same_direct.dlcc:>11.3f} "
                         f"{100 * r.relative_difference:>6.2f}% {other_txt:>18} {r.static_capacity:>7.3f} "
                         f"{paper:>6}  {tmin:9.2f}{flag}")
        v = self.verification
        if v is not None:
            lines.append(f"verification at {self.config.verify_payload:g} kg, K = {self.config.verify_stiffness:g} "
                         f"N m/rad: max |tau_oc - tau_id| = {v.max_diff:.2e} N m, RMS {v.rms_diff:.2e} N m, "
                         f"open-loop terminal pose error {v.terminal_pose_error:.2e}")
        lines.append("checks:")
        lines += [f"  {k}: {'yes' if v_ else 'NO'}" for k, v_ in self.checks.items()]
        lines.append(f"study wall time {self.wall_time_s:.1f} s")
        return "\n".join(lines)

    def summary(self) -> dict:
        """JSON-serialisable summary (no arrays)."""
        return {"robot": self.robot, "config": dataclasses.asdict(self.config),
                "paper_dlcc_kg": PAPER_DLCC_KG,
                "paths": {k: v.summary() for k, v in self.paths.items()},
                "dlcc": [r.summary() for r in self.rows],
                "verification": None if self.verification is None else {
                    "payload_kg": self.config.verify_payload, "stiffness": self.config.verify_stiffness,
                    **self.verification.summary(), "path": self.verification_path.summary()},
                "checks": self.checks, "wall_time_s": self.wall_time_s, "timings_s": self.timings}
