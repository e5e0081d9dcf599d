"""The Hamiltonian (state + costate) system of the indirect method.

docs/model.md section 4, paper Eqs. 10-17. For a drive model xdot = f(x, tau; params):

.. math::
    H(x, \\tau, \\psi) = \\tfrac12 x^T W x + \\tfrac12 \\tau^T R \\tau + \\psi^T f(x, \\tau)

The unconstrained minimizer is tau_u = -R^{-1} (df/dtau)^T psi (exact: f is affine in tau),
clipped to the speed-dependent motor line [lower, upper] (Eq. 17, section 3); with
diagonal R the clip is the exact constrained minimizer. The clip can be smoothed
(:func:`smooth_clip`, which keeps the torque inside the line),

.. math::
    \\mathrm{smax}_\\epsilon(a, b) = \\tfrac12 (a + b + \\sqrt{(a - b)^2 + \\epsilon^2}),

for a homotopy that sharpens it (epsilon -> 0 gives the exact clip), and to keep the
Newton iteration smooth near the capacity, where the torques saturate on long arcs.

For a stiff flexible drive (docs/model.md §4.2) the running cost also carries the
drive-mode damping term 1/2 sum_i w_i (beta'd_i - betad_i)^2, the weighted squared twist
rate of each spring (``twist_damping`` in p; 0, the paper's minimum effort, by default).

Costates: psid = -dH*/dx with H*(x, psi) = H(x, tau*(x, psi), psi) (default, ``costate=
"minimized"``; carries the multiplier term of the mixed state-control bounds), or the
paper's psid = -dH/dx with tau held fixed (``costate="paper"``). Both by CasADi
algorithmic differentiation of the whole state equation; the hand-derived Eq. 16 is not
used.

Cable tensions (docs/model.md section 3): where the tension T depends on the state alone
(flexible drives, and the ``hold`` system of either model, whose applied torque is a
function of its torque state) the running cost carries a relaxed logarithmic barrier on
T - T_min (and on T_max - T where a safe working load is set),

.. math::
    L_T = \\mu \\sum_i b_\\delta(T_i - T_{\\min,i}) + \\mu \\sum_i [T_{\\max,i} < \\infty]\\,
          b_\\delta(T_{\\max,i} - T_i)

with :func:`cable_robot.solvers.barrier.relaxed_log_barrier` b_delta (a log barrier truncated to 0 above a cap sigma, and
continued by its Taylor polynomial below delta, so the TPBVP is defined on infeasible
iterates too; docs/model.md section 4.1). mu = 0 switches it off. A solution whose slack
stays above delta everywhere is the exact barrier optimum: strictly feasible, and its cost
is within n mu tf (first order) of the tension-constrained optimum.

All runtime parameters are packed into one vector p (:class:`ParamLayout`), so changing
the payload, K, W, R, a bound switch, the smoothing or the tension bounds and barrier never
rebuilds or recompiles.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ..errors import ParameterError

from ..drives import DriveModel
from .barrier import tension_barrier, torque_barrier


@dataclasses.dataclass(frozen=True)
class ParamLayout:
    """Layout of the packed runtime parameter vector p of a Hamiltonian system.

    Entries, in order: ``m_p`` [kg] (1), ``K`` [N m/rad] (n), ``beta0`` [rad] (n), ``q0`` [m] (n),
    ``W`` (nx, state weights, diagonal), ``R`` (n, torque weights, diagonal),
    ``pull_only`` (1, 1 = tau >= 0), ``bounds_on`` (1, 1 = clip to the motor line),
    ``smoothing`` [N m] (1, epsilon of the smoothed clip; 0 = exact clip),
    ``R_rate`` (n, weights of the torque rate; used by the ``hold`` system only),
    ``T_min`` [N] (n), ``T_max`` [N] (n; only where ``T_max_on``), ``T_max_on`` (n, 1 = the
    upper tension bound is set), ``barrier`` (1, mu of the tension barrier [N^2 m^2], 0 = off),
    ``barrier_relax`` [N] (1, delta of the relaxed barrier, > 0), ``barrier_cap`` [N] (1, sigma:
    the barrier is 0 for slacks above it),
    ``twist_damping`` [N^2 m^2 s^2/rad^2] (n, weights w of the drive-mode damping term
    1/2 sum_i w_i (beta'd_i - betad_i)^2 of the running cost, 0 = off; flexible drives only,
    docs/model.md §4.2),
    ``torque_barrier`` [m] (1, the ``hold`` system only: 0 = the motor line is kept by the
    clip; a lever arm l > 0 = by the relaxed barrier instead, on the commanded torque, with
    the tension barrier's weight and widths times l, docs/model.md §4.1),
    ``theta`` (n_theta, the robot's numbers of a parametric drive model; none otherwise).
    """

    nx: int
    n: int
    n_theta: int = 0

    @property
    def sizes(self) -> dict[str, int]:
        """Name -> length."""
        n = self.n
        return {"m_p": 1, "K": n, "beta0": n, "q0": n, "W": self.nx, "R": n, "pull_only": 1,
                "bounds_on": 1, "smoothing": 1, "R_rate": n, "T_min": n, "T_max": n, "T_max_on": n,
                "barrier": 1, "barrier_relax": 1, "barrier_cap": 1, "twist_damping": n, "torque_barrier": 1,
                "theta": self.n_theta}

    @property
    def size(self) -> int:
        """Total length of p."""
        return sum(self.sizes.values())

    def slices(self) -> dict[str, slice]:
        """Name -> slice into p."""
        out, k = {}, 0
        for name, sz in self.sizes.items():
            out[name] = slice(k, k + sz)
            k += sz
        return out

    def pack(self, *, m_p, K, beta0, q0, W=None, R=None, pull_only=1.0, bounds_on=1.0,
             smoothing=0.0, R_rate=None, T_min=0.0, T_max=np.inf, barrier=0.0, barrier_relax=1.0,
             barrier_cap=10.0, T_max_on=None, twist_damping=0.0, torque_barrier=0.0, theta=None) -> np.ndarray:
        """Pack parameters into p (defaults: W = 0, R = I, bounds on, pull-only, exact clip,
        R_rate = 1e-3 I, T_min = 0 N, no T_max, tension barrier off, no drive-mode damping).

        ``T_max`` may be ``inf`` (no upper bound): it is packed as ``T_max_on`` = 0. ``T_max_on``
        (the flags of an unpacked p) marks the bounds of ``T_max`` that are set; None: the finite ones.

        Raises:
            ParameterError: Non-positive weights, a negative barrier weight, a relaxation
                width not > 0, or ``theta`` missing or of the wrong length for a parametric system.
        """
        if not (np.isfinite(barrier) and barrier >= 0):
            raise ParameterError(f"the tension barrier weight must be >= 0 (0 = off), got {barrier!r}",
                                 value=barrier, name="barrier")
        damping = np.asarray(twist_damping, dtype=float)
        if not (np.all(np.isfinite(damping)) and np.all(damping >= 0)):
            raise ParameterError(f"the drive-mode damping weights must be finite and >= 0 (0 = off), got "
                                 f"{damping.tolist()}", value=damping.tolist(), name="twist_damping")
        if not (np.isfinite(barrier_relax) and np.isfinite(barrier_cap) and 0 < barrier_relax < barrier_cap):
            raise ParameterError(f"the barrier relaxation width must be > 0 N and below its cap, got "
                                 f"{barrier_relax!r} and {barrier_cap!r}", value=barrier_relax, name="barrier_relax")
        if not (np.isfinite(torque_barrier) and torque_barrier >= 0):
            raise ParameterError(f"the torque barrier's lever arm must be >= 0 m (0 = the clip), got {torque_barrier!r}",
                                 value=torque_barrier, name="torque_barrier")
        T_max = np.broadcast_to(np.asarray(T_max, dtype=float).ravel(), (self.n,))
        if T_max_on is not None:  # a packed vector unpacked again: its flags say which bounds are set
            T_max = np.where(np.broadcast_to(np.asarray(T_max_on, dtype=float).ravel(), (self.n,)) > 0, T_max, np.inf)
        T_max_on = np.isfinite(T_max).astype(float)
        T_max = np.where(T_max_on > 0, T_max, 0.0)
        theta = np.zeros(0) if theta is None else np.asarray(theta, dtype=float).ravel()
        if theta.size != self.n_theta:
            raise ParameterError(f"theta must have {self.n_theta} entries (the robot's numbers, Robot.theta()), "
                                 f"got {theta.size}", value=theta.size, name="theta")
        vals = {"m_p": m_p, "K": K, "beta0": beta0, "q0": q0,
                "W": np.zeros(self.nx) if W is None else W, "R": np.ones(self.n) if R is None else R,
                "pull_only": pull_only, "bounds_on": bounds_on, "smoothing": smoothing,
                "R_rate": np.full(self.n, 1e-3) if R_rate is None else R_rate, "T_min": T_min, "T_max": T_max,
                "T_max_on": T_max_on, "barrier": barrier, "barrier_relax": barrier_relax,
                "barrier_cap": barrier_cap, "twist_damping": damping, "torque_barrier": torque_barrier, "theta": theta}
        p = np.empty(self.size)
        for name, sl in self.slices().items():
            v = np.broadcast_to(np.asarray(vals[name], dtype=float).ravel(), (sl.stop - sl.start,))
            p[sl] = v
        for name in ("R", "R_rate"):
            if not np.all(p[self.slices()[name]] > 0):
                raise ParameterError(f"weights {name} must be > 0, got {p[self.slices()[name]].tolist()}",
                                     value=p[self.slices()[name]].tolist(), name=name)
        return p

    def unpack(self, p: np.ndarray) -> dict[str, np.ndarray]:
        """Inverse of :meth:`pack`."""
        return {name: np.asarray(p[sl]) for name, sl in self.slices().items()}


def _twist_damping(model: DriveModel, x, P: dict, th: list):
    """The drive-mode damping term of the running cost, 1/2 sum_i w_i (beta'd_i - betad_i)^2
    (docs/model.md §4.2); 0 for the rigid model, which has no spring."""
    if model.kind != "flexible" or model.twist_rate is None:
        return 0
    d = model.twist_rate(x, *th)
    return 0.5 * ca.dot(P["twist_damping"] * d, d)


def smooth_clip(a, lower, upper, eps):
    """The clip of a to [lower, upper], smoothed by eps [N m] so that it stays inside the line.

    smin(smax(a, lower + eps/2), upper) with the smoothed max/min of the module docstring:
    smin(., upper) <= upper always, and the eps/2 lift of the lower bound makes the
    result >= lower whenever upper - lower >= eps/2. So a smoothed optimal torque is an
    admissible torque, and a converged smoothed solution whose torques replay open loop
    to the goal (Eq. 18) certifies that the payload is carried. eps = 0 is the exact clip.
    """
    return _smin(_smax(a, lower + 0.5 * eps, eps), upper, eps)


def inverse_smooth_clip(v, lower, upper, eps):
    """The commanded value a with smooth_clip(a, lower, upper, eps) = v (NumPy, elementwise).

    Closed form of the two smoothed steps: smin(b, u) = v gives b = u + (eps^2 - 4 s^2) / (4 s)
    with s = u - v; smax(a, l') = b gives a = l' + (4 r^2 - eps^2) / (4 r) with r = b - l' and
    l' = lower + eps/2. It needs lower + eps/2 < v < upper (the range of the smoothed clip);
    eps = 0 returns v.

    Raises:
        ParameterError: v outside that range.
    """
    v, lower, upper = (np.asarray(z, dtype=float) for z in (v, lower, upper))
    if eps == 0:
        return v.copy()
    lift = lower + 0.5 * eps
    s = upper - v
    if np.any(s <= 0) or np.any(v <= lift):
        raise ParameterError(f"no commanded torque gives {v.tolist()} N m through a clip smoothed by {eps} N m "
                             f"(it needs lower + eps/2 < v < upper; lower {lower.tolist()}, upper {upper.tolist()})",
                             value=v.tolist(), name="torque")
    b = upper + (eps**2 - 4 * s**2) / (4 * s)
    r = b - lift
    return lift + (4 * r**2 - eps**2) / (4 * r)


def _smax(a, b, eps):
    smooth = 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps**2))
    return ca.if_else(eps > 0, smooth, ca.fmax(a, b))


def _smin(a, b, eps):
    smooth = 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps**2))
    return ca.if_else(eps > 0, smooth, ca.fmin(a, b))


@dataclasses.dataclass(frozen=True)
class HamiltonianSystem:
    """Named CasADi Functions of the 2 nx Hamiltonian ODE of one drive model.

    Attributes:
        model: The drive model.
        layout: Parameter layout of p.
        costate: ``"minimized"`` (dH*/dx, default) or ``"paper"`` (dH/dx at fixed tau).
        boundary: ``"rest"`` (tau is the control) or ``"hold"`` (tau is a state, see
            :func:`build_hold_hamiltonian`).
        n_state: Number of states: nx, or nx + n for ``hold``.
        rhs: ``hamiltonian_rhs(y[2nx], p) -> ydot[2nx]``, y = [x; psi].
        jac: ``hamiltonian_jac(y, p) -> dydot_dy[2nx x 2nx]``.
        control: ``optimal_control(y, p) -> (tau, upper, lower, tau_unconstrained)`` [N m].
        hamiltonian: ``hamiltonian(y, p) -> (H, L)``: H* and the running cost L.
        tension_barrier: Whether L carries the tension barrier (the tension is a function
            of the state: flexible drives, and every ``hold`` system). Where it is not (rigid
            ``rest``, whose tension depends on the torque) the tensions are checked on the
            result only.
    """

    model: DriveModel
    layout: ParamLayout
    costate: str
    boundary: str
    n_state: int
    rhs: ca.Function
    jac: ca.Function
    control: ca.Function
    hamiltonian: ca.Function
    tension_barrier: bool = False

    @property
    def ny(self) -> int:
        """Size of y = [x; psi] (x includes the commanded torque for ``hold``)."""
        return 2 * self.n_state


#: Systems built in this process: (id(model), boundary, costate) -> (model, system). A
#: system is a pure function of its drive model (robots cache theirs), so every solver of
#: one model shares one build instead of spending 0.2-0.5 s of CasADi AD on each.
_BUILT: dict = {}


def _memoised(model: DriveModel, boundary: str, costate: str, build) -> HamiltonianSystem:
    key = (id(model), boundary, costate)
    hit = _BUILT.get(key)
    if hit is None or hit[0] is not model:  # the model holds the id, so a hit is this model
        hit = _BUILT[key] = (model, build())
    return hit[1]


def build_hamiltonian(model: DriveModel, *, costate: str = "minimized") -> HamiltonianSystem:
    """Build the Hamiltonian system of a drive model (docs/model.md section 4), once per
    model and process.

    Args:
        model: Rigid or flexible drive model.
        costate: ``"minimized"`` (default) or ``"paper"``.

    Raises:
        ValueError: Unknown ``costate``.
    """
    if costate not in ("minimized", "paper"):
        raise ParameterError(f"costate must be 'minimized' or 'paper', got {costate!r}", value=costate, name="costate")
    return _memoised(model, "rest", costate, lambda: _build_rest(model, costate))


def _build_rest(model: DriveModel, costate: str) -> HamiltonianSystem:
    """The body of :func:`build_hamiltonian`."""
    nx, n = model.nx, model.n
    layout = ParamLayout(nx=nx, n=n, n_theta=model.n_theta)
    y = ca.SX.sym("y", 2 * nx)
    p = ca.SX.sym("p", layout.size)
    x, psi = y[:nx], y[nx:]
    s = layout.slices()
    P = {k: p[v] for k, v in s.items()}
    th = [P["theta"]] if model.n_theta else []
    tau = ca.SX.sym("tau", n)

    f, T = model.ode_tension(x, tau, P["m_p"], P["K"], P["beta0"], P["q0"], *th)
    barrier = not model.tension_depends_on_tau  # a state constraint: the barrier goes into L
    L = 0.5 * ca.dot(P["W"] * x, x) + 0.5 * ca.dot(P["R"] * tau, tau) + _twist_damping(model, x, P, th)
    if barrier:
        L = L + tension_barrier(T, P)
    H = L + ca.dot(psi, f)
    B = ca.jacobian(f, tau)  # df/dtau, independent of tau (f is affine in tau)
    B = ca.substitute(B, tau, ca.DM.zeros(n))
    tau_u = -ca.mtimes(B.T, psi) / P["R"]
    upper, lower = model.bounds(x, P["pull_only"], *th)
    eps = P["smoothing"]
    clipped = smooth_clip(tau_u, lower, upper, eps)
    tau_star = P["bounds_on"] * clipped + (1 - P["bounds_on"]) * tau_u

    H_star = ca.substitute(H, tau, tau_star)
    L_star = ca.substitute(L, tau, tau_star)
    if costate == "minimized":
        psidot = -ca.gradient(H_star, x)
    else:
        psidot = -ca.substitute(ca.gradient(H, x), tau, tau_star)
    xdot = ca.substitute(f, tau, tau_star)
    ydot = ca.vertcat(xdot, psidot)
    return HamiltonianSystem(
        model=model, layout=layout, costate=costate, boundary="rest", n_state=nx,
        rhs=ca.Function("hamiltonian_rhs", [y, p], [ydot], ["y", "p"], ["ydot"]),
        jac=ca.Function("hamiltonian_jac", [y, p], [ca.jacobian(ydot, y)], ["y", "p"], ["dydot_dy"]),
        control=ca.Function("optimal_control", [y, p], [tau_star, upper, lower, tau_u], ["y", "p"],
                            ["tau", "upper", "lower", "tau_unconstrained"]),
        hamiltonian=ca.Function("hamiltonian", [y, p], [H_star, L_star], ["y", "p"], ["H", "L"]),
        tension_barrier=barrier,
    )


def build_hold_hamiltonian(model: DriveModel) -> HamiltonianSystem:
    r"""Hamiltonian system for the ``hold`` boundary conditions (docs/model.md section 5).

    Holding the load at both ends fixes the torques there, tau(0) = r T_s(X0) and
    tau(tf) = r T_s(Xf), which makes Xdd = 0 (and, for flexible drives, beta'dd = 0) at
    both ends. With tau as the control, a condition on its value at one instant is not a
    constraint of the L2 problem (the optimum would jump there), so the commanded torque
    c becomes a state driven by its rate u, and the motor applies c clipped to its line:

    .. math::
        \dot x = f(x, \tau_a), \quad \dot c = u, \quad
        \tau_a = \mathrm{clip}(c, \mathrm{lower}(x), \mathrm{upper}(x))

        L = \tfrac12 x^T W x + \tfrac12 \tau_a^T R \tau_a + \tfrac12 u^T R_u u,
        \quad u^* = -R_u^{-1} \psi_c

    with c(0), c(tf) the holding torques. A payload above the static capacity cannot
    meet these conditions with an admissible torque, so the `hold` capacity never
    exceeds the static one. R_u (``R_rate`` in p) sets the torque-rate penalty; as it
    shrinks, the solution approaches the `rest` one away from thin boundary layers.
    The costate equations are psid = -dH*/dx by algorithmic differentiation (u* is
    unconstrained, so both costate variants coincide here). Built once per model and process.
    """
    return _memoised(model, "hold", "minimized", lambda: _build_hold(model))


def _build_hold(model: DriveModel) -> HamiltonianSystem:
    """The body of :func:`build_hold_hamiltonian`."""
    nx, n = model.nx, model.n
    na = nx + n
    layout = ParamLayout(nx=nx, n=n, n_theta=model.n_theta)
    y = ca.SX.sym("y", 2 * na)
    p = ca.SX.sym("p", layout.size)
    xa, psi_a = y[:na], y[na:]
    x, c = xa[:nx], xa[nx:]
    psi_c = psi_a[nx:]
    P = {k: p[v] for k, v in layout.slices().items()}
    th = [P["theta"]] if model.n_theta else []
    upper, lower = model.bounds(x, P["pull_only"], *th)
    eps = P["smoothing"]
    clipped = smooth_clip(c, lower, upper, eps)
    # with the torque barrier on (a lever arm > 0) the motor applies c itself, which the barrier
    # keeps inside the line; else c clipped to it (off, the expressions are those without it)
    by_barrier = P["torque_barrier"] > 0
    tau_a = by_barrier * c + (1 - by_barrier) * (P["bounds_on"] * clipped + (1 - P["bounds_on"]) * c)
    u = -psi_c / P["R_rate"]
    f, T = model.ode_tension(x, tau_a, P["m_p"], P["K"], P["beta0"], P["q0"], *th)
    L = (0.5 * ca.dot(P["W"] * x, x) + 0.5 * ca.dot(P["R"] * tau_a, tau_a)
         + 0.5 * ca.dot(P["R_rate"] * u, u) + tension_barrier(T, P) + _twist_damping(model, x, P, th)
         + by_barrier * P["bounds_on"] * torque_barrier(c, lower, upper, P))
    H = L + ca.dot(psi_a, ca.vertcat(f, u))
    ydot = ca.vertcat(f, u, -ca.gradient(H, xa))
    return HamiltonianSystem(
        model=model, layout=layout, costate="minimized", boundary="hold", n_state=na,
        rhs=ca.Function("hold_hamiltonian_rhs", [y, p], [ydot], ["y", "p"], ["ydot"]),
        jac=ca.Function("hold_hamiltonian_jac", [y, p], [ca.jacobian(ydot, y)], ["y", "p"], ["dydot_dy"]),
        control=ca.Function("hold_optimal_control", [y, p], [tau_a, upper, lower, c], ["y", "p"],
                            ["tau", "upper", "lower", "tau_unconstrained"]),
        hamiltonian=ca.Function("hold_hamiltonian", [y, p], [H, L], ["y", "p"], ["H", "L"]),
        tension_barrier=True,
    )
