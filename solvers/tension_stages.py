"""The tension-barrier stages of the indirect method (docs/model.md section 4.1).

:class:`TensionStages` is the part of :class:`cable_robot.solvers.tpbvp.TPBVPSolver` that keeps
the cable tensions within their bounds: after a solve without the barrier, a path whose
tension leaves the bounds, or comes within the final barrier width of them, is solved again with the barrier of
:mod:`cable_robot.solvers.barrier` (the final weight straight away, the whole schedule if that
fails), and a converged path that still dips below a bound is tightened (delta / 10, at most
``TPBVPOptions.barrier_tighten`` times; by halves, :data:`HALVING_TIGHTEN`, in the torque-state
stage and after a retried start from a direct path). Every stage starts from the thinned solution. Each
decision rests on convergence and work counts, never on time.
"""

from __future__ import annotations

import numpy as np

from .bvp.budget import Meter
from .result import TrajectoryResult

#: (mu, delta) of a solve without the tension barrier (mu = 0 switches it off; delta must stay > 0).
NO_BARRIER = (0.0, 1.0)
#: (mu, delta) of the torque-state stage's barrier [N^2 m^2, N]: wider than the final one of the
#: other stages, which stalled it (on a capacity-map goal of the default robot it converged to
#: 18.2 kg with (0.01, 0.1) and to 18.6 kg, on meshes a tenth as large, with this one).
TORQUE_STATE_BARRIER = (0.1, 1.0)
#: A rigid `rest` path whose tension slack is below this [N] is solved again with the torque as
#: a state: early enough that the next payload's try warm-starts from a torque-state solution
#: (on the goal above, 18.2 kg failed from the plain 17.7 kg path, whose slack was 0.67 N).
TORQUE_STATE_TRIGGER = 1.0
#: (mu, delta) of one last stage [N^2 m^2, N] for a converged path that the final barrier and its
#: tightening left with a tension outside its bounds: ten times the final weight, three times its
#: width. It pushes a dipping tension back inside where a narrower width (delta / 10) did not
#: converge: K = 50 at tf = 0.6 s and 6.0 kg, -0.235 N with (0.01, 0.1), +0.096 N with this one.
STRONG_BARRIER = (0.1, 0.3)
#: (mu, delta) [N^2 m^2, N] of a flexible `rest` try from a direct path that failed from it with
#: the final barrier: a wider start, then tightened by :data:`HALVING_TIGHTEN`. The direct
#: path's tensions sit on their bounds, inside the final barrier's relaxed part, and a short move
#: stalled there (K = 20 N m/rad, tf = 0.6 s, 6.5 kg: TOLERANCE_NOT_MET; from this barrier
#: -2.9 N, then -0.88, -0.067 and inside at delta = 0.125 N).
DIRECT_SEED_BARRIER = (0.1, 1.0)
#: How the torque-state stage (and a direct-seed retry) tightens its barrier: delta / 2 per stage, at most this many
#: times (1 N to 4 mN). With the motor line kept by the torque barrier the violation shrinks
#: steadily with delta (rigid, tf = 0.6 s, 6.806 kg: -3.9, -2.1, -0.96, -0.33, -0.08 N, then
#: inside at 31 mN), where delta / 10 stalled at once.
HALVING_TIGHTEN = (2.0, 8)
#: Such a tightening stops at a stage that leaves more than this share of the violation before
#: it: a bound out of reach does not yield (a T_max below the tension that holds the load at the
#: start: 21.8, 21.8, 21.9, 22.0 N ... to the work cap; a reachable one shrank by 43-93 %).
TIGHTEN_SHRINK = 0.9


class TensionStages:
    """Tension-barrier continuation, mixed into the TPBVP solver.

    It uses the solver's ``options``, ``robot``, ``model``, ``nx``, ``progress``,
    ``_machinery(boundary)``, ``_params(params, bounds_on, smoothing, barrier)``, ``_width(boundary, params)``, ``_warm(t, y, params)`` and
    ``_bvp(t, y, x0, xf, p, ev, meter, params)``.
    """

    def _slack(self, tension: np.ndarray) -> np.ndarray:
        """The distance of each tension [N] from its nearer bound, (n, m) (< 0: outside)."""
        d = self.robot.drives
        lo, hi = d.array("min_tension")[:, None], d.array("max_tension")[:, None]
        return np.minimum(tension - lo, hi - tension)

    def _tensions(self, x: np.ndarray, tau: np.ndarray, params: dict) -> np.ndarray:
        """The cable tensions [N] at the model states x (nx, m) under the torques tau (n, m), (n, m)."""
        if x.shape[1] == 0:
            return np.zeros((self.robot.n, 0))
        args = [params[k_] for k_ in ("m_p", "K", "beta0", "q0")]
        return np.asarray(self.model.tension.map(x.shape[1])(x[:self.nx], tau, *args))

    def _min_slack(self, sol, params, boundary: str, barrier) -> float:
        """The smallest slack [N] of a collocation solution's tensions at its nodes (< 0: a cable
        outside its bounds); with the torque barrier on (``params["torque_barrier"]``, a lever arm
        l [m]), also of its torques to the motor line, divided by l (a torque the relaxed barrier
        let past the line is tightened as a tension is)."""
        _, ev = self._machinery(boundary)
        c = ev.control(sol.y, self._params(params, 1.0 if self.options.bounds else 0.0, self._width(boundary, params),
                                           barrier))
        slack = float(np.min(self._slack(self._tensions(sol.y, c["tau"], params))))
        lever = float(params.get("torque_barrier", 0.0))
        if lever > 0 and sol.x.size:
            torque = np.minimum(c["tau"] - c["lower"], c["upper"] - c["tau"])
            slack = min(slack, float(np.min(torque)) / lever)
        return slack

    def _guess_barrier(self, guess: TrajectoryResult | None) -> tuple[float, float]:
        """The (mu, delta) to start from a warm start with: the one it was solved with, the final
        one for a direct path solved with the tension bounds (its tensions are already inside
        them, and an unconstrained first solve would only lead away), else (0, 1): no barrier."""
        ten = (guess.stats.get("tension") or {}) if guess is not None else {}
        if guess is not None and guess.method == "direct":
            return self.options.barrier_final if ten.get("required") else NO_BARRIER
        mu = float(ten.get("barrier_mu") or 0.0)
        return (mu, float(ten.get("barrier_delta") or 1.0)) if mu > 0 else NO_BARRIER

    def _tension_stages(self, sol, x0, xf, params, barrier, *, boundary, stats, label, payload, meter: Meter,
                        schedule: tuple[float, int] | None = None):
        """Continue a converged solution through the tension barrier if a tension leaves its
        bounds or comes closer to them than the final barrier width (docs/model.md section 3,
        ``TPBVPOptions.barrier_relax``): the stages of ``TPBVPOptions.barrier`` from it,
        each warm-starting the next. Returns (solution, barrier, completed)."""
        o = self.options
        system, _ = self._machinery(boundary)
        if not (o.tension and system.tension_barrier) or sol.status != 0 or not np.all(np.isfinite(sol.y)):
            return sol, barrier, True
        if barrier[0] > 0:  # warm-started with the barrier on: only tighten it if needed
            return self._tighten(sol, x0, xf, params, barrier, boundary=boundary, stats=stats, label=label,
                                 payload=payload, meter=meter, schedule=schedule)
        slack = self._min_slack(sol, params, boundary, barrier)
        if slack >= o.barrier_final[1]:
            return sol, barrier, True  # the tension bounds are inactive: this is the constrained optimum
        where = (f"a tension leaves its bounds by {-slack:.3g} N" if slack < 0 else
                 f"a tension comes within {slack:.3g} N of its bounds (the barrier's final width is "
                 f"{o.barrier_final[1]:g} N)")
        self.progress(f"[{label} m_p={payload:g} kg] {where}: on through the tension barrier")
        start = sol
        final = [o.barrier_final]
        full = list(zip(o.barrier, o.barrier_relax))
        # the final barrier straight from the unconstrained path (it converged on every path
        # tried, 13 kg K = 20 and K = 5); the whole schedule from that path if it does not
        for schedule in (final, full) if len(full) > 1 else (final,):
            sol = start
            for mu, delta in schedule:
                if meter.exhausted:
                    return sol, barrier, False
                new = self._barrier_stage(sol, x0, xf, params, (mu, delta), boundary=boundary, stats=stats,
                                          meter=meter, say=f"[{label} m_p={payload:g} kg] stage barrier")
                sol, barrier = new, (mu, delta)
                if new.status != 0:
                    break
            if sol.status == 0 or sol.status.abandoned:
                break
        if sol.status != 0:
            return sol, barrier, True
        return self._tighten(sol, x0, xf, params, barrier, boundary=boundary, stats=stats, label=label,
                             payload=payload, meter=meter)

    def _barrier_stage(self, sol, x0, xf, params, barrier, *, boundary, stats, meter: Meter, say: str):
        """One collocation run from ``sol`` with the tension barrier (mu, delta), recorded in
        ``stats`` and reported after the prefix ``say``."""
        o = self.options
        _, ev = self._machinery(boundary)
        eps, on = self._width(boundary, params), 1.0 if o.bounds else 0.0
        mu, delta = barrier
        # from the solution thinned as a warm start is (TPBVPOptions.warm_nodes): the first Newton
        # steps, which carry it to the new barrier, run on fewer nodes (the cold 20 kg K = 20
        # solve then converges within its work cap, where from all 4,644 nodes it did not)
        t, y = self._warm(sol.x, sol.y, params)
        new = self._bvp(t, y, x0, xf, self._params(params, on, eps, barrier), ev, meter, params)
        stats["newton_iterations"] += int(new.niter)
        stats["stages"].append({"bounds_on": on, "smoothing": eps, "barrier_mu": mu, "barrier_delta": delta,
                                "status": int(new.status), "nodes": int(new.x.size), "iterations": int(new.niter)})
        stats["continuation_steps"] += 1
        self.progress(f"{say} mu={mu:g} delta={delta:g} N: {new.message} ({new.x.size} nodes, {new.niter} iterations)")
        return new

    def _tighten(self, sol, x0, xf, params, barrier, *, boundary, stats, label, payload, meter: Meter,
                 schedule: tuple[float, int] | None = None):
        """Shrink the relaxation width delta of a converged barrier solution whose tension still
        leaves its bounds (the relaxed barrier's slope at a zero slack is finite, about
        20 mu / delta, so near the capacity its optimum can dip below T_min): delta / 10 per
        stage, at most ``TPBVPOptions.barrier_tighten`` times (``schedule``: (factor, times)
        instead, stopping at a stage that leaves more than :data:`TIGHTEN_SHRINK` of the
        violation before it). A log barrier (delta -> 0) keeps
        every strictly feasible problem's optimum inside. If a tension is still outside after
        that, one stage of :data:`STRONG_BARRIER` from the last converged solution, kept if it
        converges with a larger slack. Returns (solution, barrier, completed)."""
        slack = self._min_slack(sol, params, boundary, barrier)
        factor, times = schedule or (10.0, self.options.barrier_tighten)
        what = "tension" if not params.get("torque_barrier") else "tension (or torque / lever arm)"
        for _ in range(times):
            if slack >= 0:
                break
            if meter.exhausted:
                return sol, barrier, False
            mu, delta = barrier[0], barrier[1] / factor
            new = self._barrier_stage(sol, x0, xf, params, (mu, delta), boundary=boundary, stats=stats, meter=meter,
                                      say=f"[{label} m_p={payload:g} kg] {what} {-slack:.3g} N below its bound: "
                                          "barrier")
            if new.status.abandoned:  # a cap stopped it: the solve ends there, as a capped one
                return sol, barrier, False
            if new.status != 0:
                break  # keep the converged solution: it is judged as it is
            sol, barrier = new, (mu, delta)
            before, slack = slack, self._min_slack(sol, params, boundary, barrier)
            if schedule is not None and slack < 0 and -slack > TIGHTEN_SHRINK * -before:
                break  # the violation does not shrink with delta: no taut path near (an unreachable bound)
        if slack < 0 and not meter.exhausted and barrier != STRONG_BARRIER:
            new = self._barrier_stage(sol, x0, xf, params, STRONG_BARRIER, boundary=boundary, stats=stats, meter=meter,
                                      say=f"[{label} m_p={payload:g} kg] {what} still {-slack:.3g} N below its "
                                          "bound: a stronger barrier")
            if new.status.abandoned:
                return sol, barrier, False
            if new.status == 0 and self._min_slack(new, params, boundary, STRONG_BARRIER) > slack:
                sol, barrier = new, STRONG_BARRIER
        return sol, barrier, True

    # ------------------------------------------------------------------ torque-dependent tensions
    def _torque_state_stage(self, sol, x0, xf, params, *, stats, label, payload, meter: Meter,
                            warm: TrajectoryResult | None = None):
        """The tension bounds of a model whose tension depends on the torque (rigid ``rest``).

        There T = T(x, tau) is a mixed state-control constraint, which the closed-form
        minimiser of H cannot carry. The torque is made a state instead, as for ``hold``
        (:func:`cable_robot.solvers.hamiltonian.build_hold_hamiltonian`, the same compiled
        system): the commanded torque c, driven by its rate u with the small rate penalty
        R_u, with the tension a function of the state, so the barrier goes into L. Unlike
        ``hold``, c is free at both ends (its costate is zero there: a NaN end condition,
        :func:`cable_robot.solvers.bvp.native.end_conditions`), which leaves the `rest`
        boundary conditions of the model. The motor line is kept by the torque barrier
        (:func:`cable_robot.solvers.barrier.torque_barrier`, its lever arm the mean pulley
        radius) instead of the clip, whose zero slope beyond the line left the tension barrier
        no lever where every torque was saturated. Seeded by the converged ``rest`` solution
        ``sol`` (or warm-started from ``warm``, an earlier result of this stage, with its own
        barrier first); with the barrier :data:`TORQUE_STATE_BARRIER`, then tightened by
        :data:`HALVING_TIGHTEN`.

        Returns:
            None when the tension bounds do not bind on ``sol`` (its slack is at least
            :data:`TORQUE_STATE_TRIGGER`, or tension is not required, or the model's tension is a function
            of its state, or ``sol`` did not converge); else ``(solution, barrier, completed,
            x0a, xfa, params)`` of the torque-state system, whose end states ``x0a``, ``xfa`` hold NaN
            for the free torques, and ``params`` are the solve's parameters with its
            ``torque_barrier`` lever arm [m] (the result's controls are evaluated with them).
        """
        o = self.options
        nx, n = self.nx, self.robot.n
        on = 1.0 if o.bounds else 0.0
        # the motor line by the torque barrier, its widths scaled by the pulley radius
        params = {**params, "torque_barrier": float(np.mean(self.robot.drives.array("pulley_radius")))}
        system, ev = self._machinery("hold")
        R_rate = system.layout.unpack(self._params(params, 1.0, 0.0))["R_rate"]
        free = np.full(n, np.nan)
        x0a, xfa = np.r_[x0, free], np.r_[xf, free]
        if warm is not None:
            t, y = self._warm(warm.t, np.vstack([warm.x, warm.torque_state[:n], warm.psi, warm.torque_state[n:]]),
                              params)
            stats["torque_state"] = {"R_rate": float(np.max(R_rate)), "warm_start_payload_kg": warm.payload,
                                     "torque_barrier_m": params["torque_barrier"]}
        else:
            if not o.tension or self.system.tension_barrier or sol.status != 0 or not np.all(np.isfinite(sol.y)):
                return None
            tau = self.evaluator.control(sol.y, self._params(params, on, self._width("rest", params)))["tau"]
            slack = float(np.min(self._slack(self._tensions(sol.y, tau, params))))
            if slack >= TORQUE_STATE_TRIGGER:
                return None
            where = (f"a tension leaves its bounds by {-slack:.3g} N" if slack < 0 else
                     f"a tension comes within {slack:.3g} N of its bounds")
            self.progress(f"[{label} m_p={payload:g} kg] {where}: on with the torque as a state, through the "
                          "tension barrier")
            t, y = self._torque_state_seed(sol.x, sol.y[:nx], tau, sol.y[nx:], params)
            stats["torque_state"] = {"R_rate": float(np.max(R_rate)), "seed_min_slack_N": slack,
                                     "torque_barrier_m": params["torque_barrier"]}
        stage = [(on, self._width("hold", params))]

        def run(barrier):
            return self._homotopy(t, y, x0a, xfa, params, stage, ev=ev, stats=stats, label=label + " torque-state",
                                  payload=payload, meter=meter, tried_full=True, barrier=barrier)

        barrier, new = TORQUE_STATE_BARRIER, None
        near = self._guess_barrier(warm) if warm is not None else NO_BARRIER
        if 0 < near[0] and near[1] < barrier[1]:
            # the neighbour's own (tightened) barrier first: each try from 1 N again repeated the
            # neighbour's halvings (the rigid tf = 0.6 s search: 323k and 905k node evaluations a try)
            new, completed = run(near)
            if new.status == 0 or new.status.abandoned:
                barrier = near
            else:
                new = None  # from the stage's own start instead
        if new is None:
            new, completed = run(barrier)
        if completed and new.status == 0:
            new, barrier, completed = self._tighten(new, x0a, xfa, params, barrier, boundary="hold", stats=stats,
                                                    label=label, payload=payload, meter=meter,
                                                    schedule=HALVING_TIGHTEN)
        return new, barrier, completed, x0a, xfa, params

    def _torque_state_seed(self, t, x, tau, psi, params):
        """A guess of the torque-state system from a path with the torque as the control: the
        commanded torques c = tau, their costates psi_c = -R_u dc/dt (stationarity of H in the
        rate u), on a fresh mesh (:meth:`_remesh`). Returns ``(t, y)``."""
        system, _ = self._machinery("hold")
        R_rate = system.layout.unpack(self._params(params, 1.0, 0.0))["R_rate"]
        psi_c = -R_rate[:, None] * np.gradient(tau, t, axis=1)
        return self._remesh(t, np.vstack([x, tau, psi, psi_c]), params)
