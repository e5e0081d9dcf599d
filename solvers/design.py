"""Optimise the anchor geometry for the DLCC: a gradient NLP and a derivative-free check (docs/design.md).

Two optimisers over one :class:`cable_robot.design.DesignSpace`:

- :func:`optimise_gradient`: the direct max-payload NLP with the design's parameters as
  decision variables beside the path and the payload (:func:`.direct.solve_direct` with
  ``design=``), one NLP;
- :func:`optimise_cmaes`: CMA-ES (the ``cma`` package) in the parameters scaled to
  [0, 1], each candidate's objective a fixed-geometry direct DLCC
  (:func:`evaluate_design`), by generations that a caller may evaluate elsewhere
  (``evaluate_batch``, e.g. on Dask).

The objective of a geometry is the DLCC of each move of the space (the direct
``max_payload`` NLP, cable tensions required by default), combined as the space says
(weighted mean or worst). A geometry that breaks a constraint of the space, or whose task
poses leave its static workspace at the task's payload, is infeasible: its objective is
minus the amount of the violation, below every feasible one, so that the search is led back.

Both return a :class:`DesignResult` (``success``, an Enum ``status``, ``message``), whose
DLCC is the fixed-geometry direct DLCC of the optimum, the same function for both.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import Callable

import numpy as np

from ..design.space import summarise
from ..errors import ParameterError, PoseError
from .direct import solve_direct


class DesignStatus(enum.Enum):
    """How a design optimisation ended."""

    #: The optimiser converged to a feasible design.
    SUCCESS = "success"
    #: No design of the space was feasible (constraints, or the task poses outside the static workspace).
    INFEASIBLE = "infeasible"
    #: The optimiser stopped at its evaluation or iteration cap, or its NLP failed; the best design is kept.
    NOT_CONVERGED = "not_converged"


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One geometry's objective.

    Attributes:
        p: The parameters.
        objective_kg: The combined DLCC [kg] (weighted mean or worst of ``move_kg``); for an
            infeasible geometry minus its violation (< 0).
        move_kg: The direct DLCC of each move [kg] (empty when infeasible).
        feasible: The geometry keeps the constraints and the task poses in its static workspace.
        converged: Every move's NLP converged.
        message: Why not, or ``ok``.
        wall_s: Its wall time [s].
    """

    p: tuple[float, ...]
    objective_kg: float
    move_kg: tuple[float, ...]
    feasible: bool
    converged: bool
    message: str
    wall_s: float

    def record(self, space) -> dict:
        """A flat dict for the history (the parameters by name; ``objective_kg`` None when infeasible,
        ``violation`` the score's shortfall then)."""
        return {**space.named(self.p), "objective_kg": self.objective_kg if self.feasible else None,
                "violation": None if self.feasible else -self.objective_kg, "move_kg": list(self.move_kg),
                "feasible": self.feasible, "converged": self.converged, "message": self.message,
                "wall_s": self.wall_s}

    @property
    def shown(self) -> str:
        """The objective for a message: ``24.741 kg``, or ``infeasible`` (a score is no payload)."""
        return f"{self.objective_kg:.3f} kg" if self.feasible else "infeasible"



@dataclasses.dataclass(frozen=True)
class DesignOptions:
    """How each candidate's DLCC is computed.

    Attributes:
        kind: ``rigid`` or ``flexible``.
        stiffness: K [N m/rad] of a flexible model (None: the robot's).
        boundary: ``rest`` or ``hold``.
        intervals: Collocation intervals N of the direct NLP.
        tension: Require the cable tension bounds.
    """

    kind: str = "rigid"
    stiffness: float | None = None
    boundary: str = "rest"
    intervals: int = 40
    tension: bool = True


@dataclasses.dataclass(frozen=True)
class DesignResult:
    """The outcome of a design optimisation.

    Attributes:
        success: A feasible design was found and the optimiser converged.
        status: :class:`DesignStatus`.
        message: What happened, in one line.
        optimiser: ``gradient`` or ``cmaes``.
        p: The best parameters (the start's when nothing feasible was found).
        best: The best :class:`Candidate` (its fixed-geometry DLCC).
        start: The search's start (:attr:`DesignSpace.initial`: the robot's own numbers, clipped into
            the bounds, with the space's fixed values).
        own: The robot's own geometry, unchanged (the "before" of a design; the same as ``start``
            when the space fixes nothing and clips nothing).
        history: One dict per evaluation (CMA-ES), or per stage and NLP iterate (gradient: the
            start, the payload of each IPOPT iterate, the NLP's optimum, its fixed-geometry DLCC).
        evaluations: Candidates evaluated.
        wall_s: Wall time [s].
        nlp_kg: The gradient NLP's own optimum [kg] (None for CMA-ES).
    """

    success: bool
    status: DesignStatus
    message: str
    optimiser: str
    p: np.ndarray
    best: Candidate
    start: Candidate
    history: tuple[dict, ...]
    evaluations: int
    wall_s: float
    nlp_kg: float | None = None
    own: Candidate | None = None


def candidate_robot(robot, space, p, move=None):
    """The robot of design ``p`` doing ``move`` (default: the space's first), or PoseError /
    ParameterError when it breaks the space or its task poses leave the static workspace."""
    move = space.moves[0] if move is None else move
    moved = robot.with_task(x0=move.x0, xf=move.xf, tf=move.tf)
    if p is OWN:
        return moved
    bad = space.violations(p)
    if bad:
        raise ParameterError("the design breaks " + summarise(bad), value=list(np.asarray(p)), name="p")
    cand = moved.with_geometry(*space.anchors(p))
    if space.end_tension > 0:  # the end poses a margin inside the static workspace
        lo = cand.drives.array("min_tension")
        short = max(float(np.max(lo + space.end_tension - cand.static_tensions(X, cand.task.payload)))
                    for X in (move.x0, move.xf))
        if short > 0:
            raise PoseError(f"a static tension at an end pose is {short:.3g} N short of end_tension = "
                            f"{space.end_tension:g} N above T_min at {cand.task.payload:g} kg", value=short,
                            name="end_tension")
    return cand


#: ``p`` of :func:`evaluate_design` for the robot's own geometry, unchanged.
OWN = None


def evaluate_design(robot, space, p, options: DesignOptions = DesignOptions(), guesses: dict | None = None) -> Candidate:
    """The objective of geometry ``p``: each move's direct DLCC, combined (see the module docstring).

    Args:
        robot: The robot the space varies.
        space: The design space.
        p: The parameters (:data:`OWN`, None: the robot's own geometry, as it is).
        options: How each DLCC is computed.
        guesses: ``{move index: TrajectoryResult}`` warm starts (a path of another geometry is a
            fine start: the NLP's unknowns are the path, not the geometry).
    """
    t0 = time.perf_counter()
    own = p is OWN
    p = space.initial if own else space.check(p)
    kg, ok, notes = [], True, []
    for j, move in enumerate(space.moves):
        try:
            cand = candidate_robot(robot, space, OWN if own else p, move)
        except (PoseError, ParameterError) as exc:
            broken = not own and bool(space.violations(p))  # else the task poses left the static workspace
            short = (space.shortfall(p) if broken else 0.0) + (0.0 if broken else 1.0)
            if isinstance(exc.value, float):  # an end tension's shortfall [N]: graded, so the search is led back
                short += exc.value / 100.0
            return Candidate(tuple(p), -short, (), False, False, f"infeasible: {exc}", time.perf_counter() - t0)
        res = solve_direct(cand, options.kind, problem="max_payload", stiffness=options.stiffness,
                           boundary=options.boundary, N=options.intervals, require_tension=options.tension,
                           guess=(guesses or {}).get(j))
        if not res.success:
            ok = False
            notes.append(f"move {j + 1}: {res.message}")
        kg.append(res.payload if res.success else 0.0)
    return Candidate(tuple(p), combined(space, kg), tuple(kg), True, ok, "ok" if ok else "; ".join(notes), time.perf_counter() - t0)


def combined(space, kg) -> float:
    """The moves' DLCC [kg] combined as the space says: the weighted mean, or the worst."""
    if space.combine == "worst":
        return float(min(kg))
    w = np.array([m.weight for m in space.moves])
    return float(np.dot(w, kg) / w.sum())


def _own(robot, space, options, guesses, start: Candidate) -> Candidate:
    """The robot's own geometry's candidate: ``start`` where the space's start is that geometry."""
    a, b = space.anchors(space.initial)
    if (np.allclose(a, robot.structure.base_anchor_positions, atol=1e-12)
            and np.allclose(b, robot.structure.platform_anchor_positions, atol=1e-12)):
        return start
    return evaluate_design(robot, space, OWN, options, guesses)


def _start_guesses(robot, space, options: DesignOptions) -> dict:
    """Warm starts: each move's direct optimum at the robot's own geometry (skipped where it fails)."""
    out = {}
    for j, move in enumerate(space.moves):
        try:
            cand = candidate_robot(robot, space, OWN, move)
        except (PoseError, ParameterError):
            continue
        res = solve_direct(cand, options.kind, problem="max_payload", stiffness=options.stiffness,
                           boundary=options.boundary, N=options.intervals, require_tension=options.tension)
        if res.success:
            out[j] = res
    return out


def gradient_unsupported(robot, space) -> str | None:
    """Why the gradient NLP cannot take this space and robot (None: it can)."""
    if len(space.moves) != 1:
        return (f"the gradient design NLP takes one move, {space.source} has {len(space.moves)}; use --optimiser "
                "cmaes for several")
    if robot.n != robot.kinematics.nx:
        return (f"the gradient design NLP takes n = k cables, {robot.name} has {robot.n} cables for "
                f"{robot.kinematics.nx} coordinates (its static tensions are a distribution, not differentiable "
                "here); use --optimiser cmaes")
    return None


def optimise_gradient(robot, space, options: DesignOptions = DesignOptions(), *, progress=None,
                      ipopt_options: dict | None = None) -> DesignResult:
    """The design by one NLP: geometry, path and payload together (see the module docstring).

    One move only (several moves would need one path each in one NLP); ``cable-robot design
    --optimiser cmaes`` takes several.

    Raises:
        ParameterError: The space has more than one move, or the robot more cables than
            coordinates (n > k: its static tensions are a distribution, not differentiable here).
    """
    why = gradient_unsupported(robot, space)
    if why:
        raise ParameterError(why, value=len(space.moves), name="optimiser")
    say = progress or (lambda m: None)
    t0 = time.perf_counter()
    guesses = _start_guesses(robot, space, options)
    start = evaluate_design(robot, space, space.initial, options, guesses)
    own = _own(robot, space, options, guesses, start)
    say(f"[design gradient] the start design: {start.shown} ({start.message})"
        + ("" if own is start else f"; the robot's own: {own.shown}"))
    move = space.moves[0]
    base = robot.with_task(x0=move.x0, xf=move.xf, tf=move.tf)
    res = solve_direct(base, options.kind, problem="max_payload", stiffness=options.stiffness,
                       boundary=options.boundary, N=options.intervals, require_tension=options.tension,
                       guess=guesses.get(0), design=space, ipopt_options=ipopt_options)
    p = np.array([res.stats["design"][k] for k in space.names])
    say(f"[design gradient] NLP: {res.payload:.3f} kg in {res.stats['iterations']} iterations ({res.message}, "
        f"{res.stats['wall_time_s']:.1f} s)")
    best = evaluate_design(robot, space, p, options, {0: res} if res.success else guesses)
    say(f"[design gradient] the optimum at its fixed geometry: {best.shown} ({best.message})")
    history = ({"stage": "start", **start.record(space)},
               *({"stage": "nlp iterate", "iteration": i, "objective_kg": v}
                 for i, v in enumerate(res.stats.get("design_iterates_kg") or [])),
               {"stage": "nlp", **space.named(p), "objective_kg": res.payload, "iterations": res.stats["iterations"],
                "message": res.message, "wall_s": res.stats["wall_time_s"]},
               {"stage": "optimum", **best.record(space)})
    if not best.feasible:
        status, msg = DesignStatus.INFEASIBLE, f"the NLP's optimum is not a feasible design: {best.message}"
    elif not (res.success and best.converged):
        status, msg = DesignStatus.NOT_CONVERGED, f"the design NLP did not converge: {res.message}"
    else:
        status, msg = DesignStatus.SUCCESS, f"{best.shown}, from {start.shown} at the start design"
    keep = best if best.feasible and best.objective_kg >= start.objective_kg or not start.feasible else start
    if keep is start and status is DesignStatus.SUCCESS:
        msg += " (no gain: the start design is kept)"
    return DesignResult(success=status is DesignStatus.SUCCESS, status=status, message=msg, optimiser="gradient",
                        p=np.asarray(keep.p), best=keep, start=start, history=history, evaluations=2,
                        wall_s=time.perf_counter() - t0, nlp_kg=res.payload if res.success else None, own=own)


def optimise_cmaes(robot, space, options: DesignOptions = DesignOptions(), *, sigma0: float = 0.25,
                   popsize: int | None = None, max_evaluations: int = 200, tol_kg: float = 0.01, seed: int = 1,
                   evaluate_batch: Callable | None = None, progress=None) -> DesignResult:
    """The design by CMA-ES over the parameters scaled to [0, 1] (see the module docstring).

    The search is deterministic for a given ``seed``: a rerun asks for the same candidates, so
    a caller that stores the evaluated candidates (the sweep engine) recomputes nothing.

    Args:
        robot, space, options: As in :func:`evaluate_design`.
        sigma0: The first step size, in the scaled coordinates.
        popsize: Candidates per generation (default: CMA-ES's 4 + 3 ln d).
        max_evaluations: Cap on the candidates evaluated.
        tol_kg: Stop when a generation's objectives spread less than this [kg].
        seed: CMA-ES's random seed.
        evaluate_batch: ``evaluate_batch([p, ...]) -> [Candidate, ...]`` (default: one by one here).
        progress: Message sink, or None.
    """
    import cma

    if not (sigma0 > 0 and max_evaluations >= 1 and tol_kg > 0):
        raise ParameterError(f"need sigma0 > 0, max_evaluations >= 1 and tol_kg > 0, got {sigma0}, "
                             f"{max_evaluations}, {tol_kg}", value=(sigma0, max_evaluations, tol_kg), name="cmaes")
    say = progress or (lambda m: None)
    t0 = time.perf_counter()
    guesses = _start_guesses(robot, space, options)
    if evaluate_batch is None:
        def evaluate_batch(ps):
            return [evaluate_design(robot, space, p, options, guesses) for p in ps]

    start = evaluate_batch([space.initial])[0]
    own = _own(robot, space, options, guesses, start)
    say(f"[design cmaes] the start design: {start.shown} ({start.message})"
        + ("" if own is start else f"; the robot's own: {own.shown}"))
    opts = {"bounds": [0.0, 1.0], "seed": seed, "verbose": -9, "maxfevals": max_evaluations, "tolfun": tol_kg,
            "tolx": 1e-4}
    if popsize:
        opts["popsize"] = int(popsize)
    d = space.size  # CMA-ES needs two dimensions at least: a one-parameter space gets a second, ignored
    x0 = space.to_unit(space.initial).tolist() + [0.5] * (2 - d if d < 2 else 0)
    es = cma.CMAEvolutionStrategy(x0, sigma0, opts)
    history, best, evaluations = [{"generation": 0, **start.record(space)}], start, 1
    while not es.stop():
        units = es.ask()
        ps = [space.from_unit(np.clip(np.asarray(u)[:d], 0.0, 1.0)) for u in units]
        cands = evaluate_batch(ps)
        evaluations += len(cands)
        es.tell(units, [-c.objective_kg for c in cands])
        for c in cands:
            history.append({"generation": es.countiter, **c.record(space)})
            if _better(c, best):
                best = c
        top = max(cands, key=lambda c: c.objective_kg)
        say(f"[design cmaes] generation {es.countiter}: best {top.shown}, so far {best.shown} "
            f"({evaluations} evaluations)")
        if evaluations >= max_evaluations:
            break
    why = ", ".join(f"{k}" for k in es.stop()) or "the evaluation cap"
    if not best.feasible:
        status, msg = DesignStatus.INFEASIBLE, (f"no design of {space.source} was feasible in {evaluations} "
                                                f"evaluations; the nearest: {best.message}")
    elif "maxfevals" in es.stop() or not es.stop():
        status, msg = DesignStatus.NOT_CONVERGED, (f"CMA-ES reached its cap of {max_evaluations} evaluations "
                                                   f"({evaluations} made: the cap is checked after each generation) "
                                                   f"before converging; best {best.shown}")
    else:
        status, msg = DesignStatus.SUCCESS, (f"{best.shown}, from {start.shown} at the start design "
                                             f"({evaluations} evaluations; stopped on {why})")
    return DesignResult(success=status is DesignStatus.SUCCESS, status=status, message=msg, optimiser="cmaes",
                        p=np.asarray(best.p), best=best, start=start, history=tuple(history),
                        evaluations=evaluations, wall_s=time.perf_counter() - t0, own=own)


def _better(c: Candidate, best: Candidate) -> bool:
    """``c`` beats ``best``: a converged feasible design with more DLCC, a feasible one against an
    infeasible one, or, while nothing is feasible, a smaller violation."""
    if c.feasible != best.feasible:
        return c.feasible and c.converged
    if c.feasible:
        return c.converged and c.objective_kg > best.objective_kg
    return c.objective_kg > best.objective_kg
