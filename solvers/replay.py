"""The open-loop replay of a trajectory's torques (paper Eq. 18, docs/model.md section 4).

Both methods represent the optimal torque the same way: values at the mesh nodes and at
the interval midpoints. The direct method solves for exactly these (Hermite-Simpson
collocation, :mod:`.direct`); the indirect method evaluates its control law on the
collocation solution there (:mod:`.tpbvp`). One interpolant joins them: on every
interval the quadratic through the three values (node, midpoint, node), continuous at
the nodes and third-order accurate where the torque is smooth. It is what a motor
controller would be commanded, and it is the only torque the replay ever integrates.

:func:`replay` integrates x' = f(x, tau(t)) from the start state through the drive model's
full state equation; :func:`terminal_error` is the Eq. 18 measure 1/2 |x(tf) - xf|^2.
The TPBVP's accuracy test and the verification (:mod:`.verify`) both call it, so they
answer one question one way.

The integrator steps along the torque's own mesh: the Dormand-Prince 5(4) pair (the
scheme of MATLAB's ode45 and scipy's RK45) with a whole number of equal substeps per mesh
interval, so that no step straddles a node, where the torque's slope jumps. The substeps
run in chunks (:data:`CHUNKS`, at most 512) through CasADi ``mapaccum`` Functions of the
step, so the integration runs in CasADi, not in a Python loop. Each substep's local error estimate
(the 4th-order companion) is held to ``atol + rtol |x|`` in the root-mean-square norm over
the states, as ``solve_ivp`` measures it; intervals above it get twice the substeps and
the trajectory is integrated again from the first of them (the substeps before it are the
same). A general-purpose integrator that steps across the nodes (``solve_ivp``'s DOP853 at
rtol = atol = 1e-10, the earlier replay) loses accuracy at the slope jumps: on the 13 kg
K = 20 path its terminal state was 1.7e-5 off, against 3.5e-6 here at 1e-7, and the replay
took 2.2x less time there and 30x less on the rigid paths (``python -P
benchmarks/bench_replay.py --json``, against an interval-by-interval DOP853 at 1e-12).
``tests/test_replay.py`` checks it against closed forms and that reference.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .simulate import SimulationResult

#: Local error tolerances of a replay substep (RMS norm over the states). The Eq. 18 test
#: is 1/2 |x(tf) - xf|^2 <= 1e-6, i.e. |x(tf) - xf| ~ 1e-3: the replay is far finer.
RTOL = 1e-7
ATOL = 1e-7
#: Most substeps per mesh interval before a replay gives up (success False).
MAX_SUBSTEPS = 1024

# Dormand-Prince 5(4): nodes c, stage matrix a, 5th-order weights b, error weights e (b - b*)
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_A = ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
      (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
      (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656))
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


class TorqueInterpolant:
    """Piecewise-quadratic torque through node and midpoint values.

    Args:
        t: Node times [s], (N,), increasing.
        tau: Torques at the nodes [N m], (n, N).
        tau_mid: Torques at the interval midpoints (t_k + t_{k+1}) / 2 [N m], (n, N - 1).

    Raises:
        ParameterError: Shapes that do not fit together, or times not increasing.
    """

    def __init__(self, t: np.ndarray, tau: np.ndarray, tau_mid: np.ndarray) -> None:
        t = np.asarray(t, dtype=float)
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        tau_mid = np.atleast_2d(np.asarray(tau_mid, dtype=float))
        if t.ndim != 1 or t.size < 2 or tau.shape[1] != t.size or tau_mid.shape != (tau.shape[0], t.size - 1):
            raise ParameterError(f"torque interpolant needs t (N,), tau (n, N) and tau_mid (n, N-1); got "
                                 f"{t.shape}, {tau.shape}, {tau_mid.shape}", value=(t.shape, tau.shape, tau_mid.shape),
                                 name="tau_mid")
        if not np.all(np.diff(t) > 0):
            raise ParameterError("torque interpolant: node times must increase strictly", value=None, name="t")
        self.t = t
        # coefficients of tau(s) = a + b u + c u^2 on each interval, u = (s - t_k) / h_k in [0, 1]
        left, mid, right = tau[:, :-1], tau_mid, tau[:, 1:]
        self._a = left
        self._b = 4 * mid - 3 * left - right
        self._c = 2 * (left + right) - 4 * mid

    def __call__(self, s: float) -> np.ndarray:
        """Torques at time ``s`` [s] (clamped to the mesh), shape (n,); scalar, for per-step callbacks."""
        t = self.t
        k = int(np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2))
        return self.on_intervals(k, min(max((s - t[k]) / (t[k + 1] - t[k]), 0.0), 1.0))

    def at(self, s: np.ndarray) -> np.ndarray:
        """Torques at many times [s] (clamped to the mesh), shape (n, len(s))."""
        t = self.t
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2)
        return self.on_intervals(k, np.clip((s - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0))

    def on_intervals(self, k: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques at the fractions ``u`` in [0, 1] of the mesh intervals ``k``, shape (n, len(k))."""
        return self._a[:, k] + u * (self._b[:, k] + u * self._c[:, k])


def midpoint_linear(tau: np.ndarray) -> np.ndarray:
    """Midpoint values of the linear interpolant, for results that stored none (n, N - 1)."""
    tau = np.asarray(tau, dtype=float)
    return 0.5 * (tau[:, :-1] + tau[:, 1:])


_STEPS: dict[int, tuple] = {}


def dp5_step(model):
    """The Dormand-Prince step of ``model.ode`` as an SX Function.

    ``dp5_step(x, tau (n x 6, vectorised), dt, m_p, K, beta0, q0[, theta]) -> (x_next, err)``:
    the torques at the six stage times t + c dt, the 5th-order state after dt and the
    local error estimate. The trailing inputs are the ode's own after (x, tau).
    """
    import casadi as ca

    ode = model.ode
    x = ca.SX.sym("x", model.nx)
    taus = ca.SX.sym("tau", model.n, len(_C))
    dt = ca.SX.sym("dt")
    names = [ode.name_in(i) for i in range(2, ode.n_in())]
    p = [ca.SX.sym(name, ode.sparsity_in(2 + i)) for i, name in enumerate(names)]
    k = []
    for i, row in enumerate(_A):
        xi = x + dt * sum((a * k[j] for j, a in enumerate(row) if a), ca.SX.zeros(model.nx))
        k.append(ode(xi, taus[:, i], *p))
    x_next = x + dt * sum(b * kj for b, kj in zip(_B, k) if b)
    k.append(ode(x_next, taus[:, -1], *p))  # FSAL: f at the new state, for the estimate
    err = dt * sum(e * kj for e, kj in zip(_E, k) if e)
    return ca.Function(f"dp5_step_{getattr(model, 'kind', 'model')}", [x, ca.vec(taus), dt, *p], [x_next, err],
                       ["x", "tau", "dt", *names], ["x_next", "err"])


def _step_function(model):
    """:func:`dp5_step` of ``model``, built once per model (CasADi's virtual machine)."""
    key = id(model.ode)
    if key not in _STEPS:
        _STEPS[key] = (model.ode, dp5_step(model))  # the ode is kept alive, so its id is not reused
    return _STEPS[key][1]


def compiled_step(model, theta, *, progress=None) -> tuple | None:
    """The generated-C :func:`dp5_step` of a parametric drive model and its extra input,
    ``(step, [theta])``, for :func:`replay`'s ``step``; None for a model without ``theta``
    (its code would serve one robot only) or without a compiler (then the replay runs in
    CasADi's virtual machine).

    Args:
        model: The parametric drive model (:meth:`cable_robot.robot.Robot.parametric_drive_model`).
        theta: The robot's numbers (:meth:`cable_robot.robot.Robot.theta`).
        progress: Message sink of a compile (default: stderr).

    The library holds the parametric model's step, so robots of one topology share it
    (:mod:`cable_robot.codegen.hamiltonian_c`).
    """
    if not model.n_theta:
        return None
    import casadi as ca

    from ..codegen.hamiltonian_c import compiled_library

    funcs = compiled_library(model, lambda: [dp5_step(model)],
                             f"replay_step_{model.kind}{'' if model.include_jdot else '_nojdot'}",
                             what="compiled replay step", progress=progress)
    return None if funcs is None else (funcs[0], [ca.DM(np.asarray(theta, dtype=float))])


def replay(model, x0: np.ndarray, params: dict, t: np.ndarray, tau: np.ndarray, tau_mid: np.ndarray, *,
           rtol: float = RTOL, atol: float = ATOL, max_substeps: int = MAX_SUBSTEPS,
           step: tuple | None = None) -> SimulationResult:
    """Integrate the torques open loop through the drive model from ``x0``.

    Args:
        model: The drive model (:class:`cable_robot.drives.DriveModel`).
        x0: Start state (the model's, nx).
        params: Runtime parameters ``m_p``, ``K``, ``beta0``, ``q0``.
        t, tau, tau_mid: The torque, as for :class:`TorqueInterpolant`.
        rtol, atol: Local error tolerances of a substep (RMS norm over the states).
        max_substeps: Most substeps of one mesh interval.
        step: ``(step Function, extra inputs)`` to integrate with, e.g. :func:`compiled_step`
            of the same model (generated C); None: ``model.ode``'s step in CasADi's
            virtual machine.

    Returns:
        The :class:`~cable_robot.solvers.simulate.SimulationResult` over [t[0], t[-1]], at
        every substep; ``success`` False (with the message) if an interval needs more than
        ``max_substeps`` substeps or the states stop being finite.
    """
    if not (rtol > 0 and atol > 0):
        raise ParameterError(f"replay tolerances must be > 0, got rtol={rtol!r}, atol={atol!r}",
                             value=(rtol, atol), name="rtol")
    torque = TorqueInterpolant(t, tau, tau_mid)
    x0 = np.asarray(x0, dtype=float)[:model.nx]
    step, extra = (_step_function(model), []) if step is None else step
    p = [np.asarray(params[name], dtype=float) for name in ("m_p", "K", "beta0", "q0")] + list(extra)
    h = np.diff(torque.t)
    subs = np.ones(h.size, dtype=int)
    nfev = 0
    X = err = None
    start = 0  # the first substep that changed since the last pass (the ones before it are kept)
    while True:
        k = np.repeat(np.arange(h.size), subs)              # interval of each substep
        j = np.arange(k.size) - np.repeat(np.cumsum(subs) - subs, subs)  # its index in the interval
        dt = h[k] / subs[k]
        new = slice(start, k.size)
        taus = np.concatenate([torque.on_intervals(k[new], (j[new] + c) / subs[k[new]]) for c in _C])  # (6 n, M)
        Xn, errn = _accumulate(step, x0 if X is None else X[:, start], taus, dt[new], p)
        X = np.column_stack([x0, Xn]) if X is None else np.column_stack([X[:, :start + 1], Xn])
        err = errn if err is None else np.column_stack([err[:, :start], errn])
        nfev += 7 * (k.size - start)
        scale = atol + rtol * np.maximum(np.abs(X[:, :-1]), np.abs(X[:, 1:]))
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging replay: inf, refined below
            norm = np.sqrt(np.mean((np.asarray(err) / scale) ** 2, axis=0))
        bad = ~np.isfinite(norm) | (norm > 1.0)
        if not bad.any():
            success, message = True, f"replayed with {k.size} substeps on {h.size} intervals"
            break
        # the estimates after the first non-finite substep mean nothing: refine up to it
        finite = np.isfinite(norm)
        first_nan = int(np.argmin(finite)) if not finite.all() else k.size
        worse = np.unique(k[:first_nan + 1][bad[:first_nan + 1]])
        capped = worse[subs[worse] * 2 > max_substeps]
        if capped.size:
            success = False
            message = (f"the replay needs more than {max_substeps} substeps on the interval at t = "
                       f"{torque.t[capped[0]]:.6g} s (local error {float(np.nanmax(norm[bad])):.3g} of the "
                       "tolerance, or non-finite states)")
            break
        start = int(np.sum(subs[:worse[0]]))  # the substeps before the first refined interval stay
        subs[worse] *= 2
    ts = torque.t[k] + j * dt
    ts = np.r_[ts, torque.t[-1]]
    kk = np.r_[k, h.size - 1]
    uu = np.r_[j / subs[k], 1.0]
    ok = np.all(np.isfinite(X), axis=0)
    last = X.shape[1] if ok.all() else int(np.argmin(ok))
    return SimulationResult(t=ts[:last], x=X[:, :last], tau=torque.on_intervals(kk, uu)[:, :last],
                            success=success, message=message, nfev=nfev)


#: Substeps per call of the replay's ``mapaccum``: one Function of each of these lengths is built
#: per step Function and reused, the longest that fits first (building one of each trajectory's
#: own length cost 0.33 s per pass at K = 10,000 N m/rad, 77 s of a 108 s replay that refined
#: its substeps 232 times), so a short path wastes no steps on padding.
CHUNKS = (512, 128, 32, 8, 1)  # decreasing, ending at 1
_ACCUMULATORS: dict[tuple[int, int], tuple] = {}


def _accumulator(step, size: int):
    """``step.mapaccum(size)``, built once per step Function and size."""
    hit = _ACCUMULATORS.get((id(step), size))
    if hit is None or hit[0] is not step:
        hit = (step, step.mapaccum(size))
        _ACCUMULATORS[(id(step), size)] = hit
    return hit[1]


def _accumulate(step, x, taus: np.ndarray, dt: np.ndarray, p: list) -> tuple[np.ndarray, np.ndarray]:
    """The substeps of ``step`` from the state x (nx,) with the stage torques ``taus`` (6 n, M)
    and lengths ``dt`` (M,) [s]: their end states and local error estimates, each (nx, M).
    In runs of the lengths :data:`CHUNKS`, the longest that fits first; the same arithmetic as
    one ``mapaccum`` over all M."""
    M = dt.size
    Xs, errs = [], []
    x = np.asarray(x, dtype=float)
    a = 0
    while a < M:
        size = next(c for c in CHUNKS if c <= M - a)
        Xc, ec = _accumulator(step, size)(x, taus[:, a:a + size], dt[None, a:a + size], *p)
        Xc, ec = np.asarray(Xc), np.asarray(ec)
        Xs.append(Xc)
        errs.append(ec)
        x = Xc[:, -1]
        a += size
    if not Xs:
        return np.zeros((x.size, 0)), np.zeros((x.size, 0))
    return np.hstack(Xs), np.hstack(errs)


def terminal_error(rep: SimulationResult, xf: np.ndarray) -> float:
    """Eq. 18: 1/2 |x(tf) - xf|^2 over the replayed model states; inf if the replay failed."""
    if not rep.success or rep.x.shape[1] == 0:
        return float("inf")
    e = rep.x[:, -1] - np.asarray(xf, dtype=float)[:rep.x.shape[0]]
    return float(0.5 * e @ e)
