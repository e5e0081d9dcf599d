"""The tension-barrier stages of the indirect method (docs/model.md section 4.1).

:class:`TensionStages` is the part of :class:`cable_robot.solvers.tpbvp.TPBVPSolver` that keeps
the cable tensions within their bounds: after a solve without the barrier, a path whose
tension leaves the bounds, or comes within the final barrier width of them, is solved again with the barrier of
:mod:`cable_robot.solvers.barrier` (the final weight straight away, the whole schedule if that
fails), and a converged path that still dips below a bound is tightened (delta / 10, at most
``TPBVPOptions.barrier_tighten`` times). Every stage starts from the thinned solution. Each
decision rests on convergence and work counts, never on time.
"""

from __future__ import annotations

import numpy as np

from .bvp.budget import Meter
from .result import TrajectoryResult

#: (mu, delta) of a solve without the tension barrier (mu = 0 switches it off; delta must stay > 0).
NO_BARRIER = (0.0, 1.0)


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

    def _mesh_tension(self, sol, params, boundary: str, barrier) -> np.ndarray:
        """The cable tensions [N] of a collocation solution at its nodes, (n, m)."""
        _, ev = self._machinery(boundary)
        o = self.options
        c = ev.control(sol.y, self._params(params, 1.0 if o.bounds else 0.0, self._width(boundary, params), barrier))
        return self._tensions(sol.y, c["tau"], params)

    def _guess_barrier(self, guess: TrajectoryResult | None) -> tuple[float, float]:
        """The (mu, delta) to start from a warm start with: the one it was solved with, the final
        one for a direct path solved with the tension bounds (its tensions are already inside
        them, and an unconstrained first solve would only lead away), else (0, 1): no barrier."""
        ten = (guess.stats.get("tension") or {}) if guess is not None else {}
        if guess is not None and guess.method == "direct":
            return self.options.barrier_final if ten.get("required") else NO_BARRIER
        mu = float(ten.get("barrier_mu") or 0.0)
        return (mu, float(ten.get("barrier_delta") or 1.0)) if mu > 0 else NO_BARRIER

    def _tension_stages(self, sol, x0, xf, params, barrier, *, boundary, stats, label, payload, meter: Meter):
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
                                 payload=payload, meter=meter)
        slack = float(np.min(self._slack(self._mesh_tension(sol, params, boundary, barrier))))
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

    def _tighten(self, sol, x0, xf, params, barrier, *, boundary, stats, label, payload, meter: Meter):
        """Shrink the relaxation width delta of a converged barrier solution whose tension still
        leaves its bounds (the relaxed barrier's slope at a zero slack is finite, about
        20 mu / delta, so near the capacity its optimum can dip below T_min): delta / 10 per
        stage, at most ``TPBVPOptions.barrier_tighten`` times. A log barrier (delta -> 0) keeps
        every strictly feasible problem's optimum inside. Returns (solution, barrier, completed)."""
        for _ in range(self.options.barrier_tighten):
            slack = float(np.min(self._slack(self._mesh_tension(sol, params, boundary, barrier))))
            if slack >= 0:
                break
            if meter.exhausted:
                return sol, barrier, False
            mu, delta = barrier[0], barrier[1] / 10
            new = self._barrier_stage(sol, x0, xf, params, (mu, delta), boundary=boundary, stats=stats, meter=meter,
                                      say=f"[{label} m_p={payload:g} kg] tension {-slack:.3g} N below its bound: "
                                          "barrier")
            if new.status.abandoned:  # a cap stopped it: the solve ends there, as a capped one
                return sol, barrier, False
            if new.status != 0:
                break  # keep the converged solution: it is judged as it is
            sol, barrier = new, (mu, delta)
        return sol, barrier, True
