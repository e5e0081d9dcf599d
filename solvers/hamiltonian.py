"""The Hamiltonian (state + costate) system of the indirect method.

MODEL.md section 4, paper Eqs. 10-17. For a drive model xdot = f(x, tau; params):

.. math::
    H(x, \\tau, \\psi) = \\tfrac12 x^T W x + \\tfrac12 \\tau^T R \\tau + \\psi^T f(x, \\tau)

The unconstrained minimizer is tau_u = -R^{-1} (df/dtau)^T psi (exact: f is affine in tau),
clipped to the speed-dependent motor line [lower, upper] (Eq. 17, section 3); with
diagonal R the clip is the exact constrained minimizer. The clip can be smoothed,

.. math::
    \\mathrm{smax}_\\epsilon(a, b) = \\tfrac12 (a + b + \\sqrt{(a - b)^2 + \\epsilon^2}),

for a homotopy that sharpens it (epsilon -> 0 gives the exact clip).

Costates: psid = -dH*/dx with H*(x, psi) = H(x, tau*(x, psi), psi) (default, ``costate=
"minimized"``; carries the multiplier term of the mixed state-control bounds), or the
paper's psid = -dH/dx with tau held fixed (``costate="paper"``). Both by CasADi
algorithmic differentiation of the whole state equation; the hand-derived Eq. 16 is not
used.

All runtime parameters are packed into one vector p (:class:`ParamLayout`), so changing
the payload, K, W, R, a bound switch or the smoothing never rebuilds or recompiles.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from cable_robot.drives import DriveModel


@dataclasses.dataclass(frozen=True)
class ParamLayout:
    """Layout of the packed runtime parameter vector p of a Hamiltonian system.

    Entries, in order: ``m_p`` [kg] (1), ``K`` [N m/rad] (n), ``beta0`` [rad] (n), ``q0`` [m] (n),
    ``W`` (nx, state weights, diagonal), ``R`` (n, torque weights, diagonal),
    ``pull_only`` (1, 1 = tau >= 0), ``bounds_on`` (1, 1 = clip to the motor line),
    ``smoothing`` [N m] (1, epsilon of the smoothed clip; 0 = exact clip).
    """

    nx: int
    n: int

    @property
    def sizes(self) -> dict[str, int]:
        """Name -> length."""
        n = self.n
        return {"m_p": 1, "K": n, "beta0": n, "q0": n, "W": self.nx, "R": n, "pull_only": 1,
                "bounds_on": 1, "smoothing": 1}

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
             smoothing=0.0) -> np.ndarray:
        """Pack parameters into p (defaults: W = 0, R = I, bounds on, pull-only, exact clip)."""
        vals = {"m_p": m_p, "K": K, "beta0": beta0, "q0": q0,
                "W": np.zeros(self.nx) if W is None else W, "R": np.ones(self.n) if R is None else R,
                "pull_only": pull_only, "bounds_on": bounds_on, "smoothing": smoothing}
        p = np.empty(self.size)
        for name, sl in self.slices().items():
            v = np.broadcast_to(np.asarray(vals[name], dtype=float).ravel(), (sl.stop - sl.start,))
            p[sl] = v
        if np.any(p[self.slices()["R"]] <= 0):
            raise ValueError(f"torque weights R must be > 0, got {p[self.slices()['R']].tolist()}")
        return p

    def unpack(self, p: np.ndarray) -> dict[str, np.ndarray]:
        """Inverse of :meth:`pack`."""
        return {name: np.asarray(p[sl]) for name, sl in self.slices().items()}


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
        rhs: ``hamiltonian_rhs(y[2nx], p) -> ydot[2nx]``, y = [x; psi].
        jac: ``hamiltonian_jac(y, p) -> dydot_dy[2nx x 2nx]``.
        control: ``optimal_control(y, p) -> (tau, upper, lower, tau_unconstrained)`` [N m].
        hamiltonian: ``hamiltonian(y, p) -> (H, L)``: H* and the running cost L.
    """

    model: DriveModel
    layout: ParamLayout
    costate: str
    rhs: ca.Function
    jac: ca.Function
    control: ca.Function
    hamiltonian: ca.Function

    @property
    def ny(self) -> int:
        """Size of y = [x; psi]."""
        return 2 * self.model.nx


def build_hamiltonian(model: DriveModel, *, costate: str = "minimized") -> HamiltonianSystem:
    """Build the Hamiltonian system of a drive model (MODEL.md section 4).

    Args:
        model: Rigid or flexible drive model.
        costate: ``"minimized"`` (default) or ``"paper"``.

    Raises:
        ValueError: Unknown ``costate``.
    """
    if costate not in ("minimized", "paper"):
        raise ValueError(f"costate must be 'minimized' or 'paper', got {costate!r}")
    nx, n = model.nx, model.n
    layout = ParamLayout(nx=nx, n=n)
    y = ca.SX.sym("y", 2 * nx)
    p = ca.SX.sym("p", layout.size)
    x, psi = y[:nx], y[nx:]
    s = layout.slices()
    P = {k: p[v] for k, v in s.items()}
    tau = ca.SX.sym("tau", n)

    f = model.ode(x, tau, P["m_p"], P["K"], P["beta0"], P["q0"])
    L = 0.5 * ca.dot(P["W"] * x, x) + 0.5 * ca.dot(P["R"] * tau, tau)
    H = L + ca.dot(psi, f)
    B = ca.jacobian(f, tau)  # df/dtau, independent of tau (f is affine in tau)
    B = ca.substitute(B, tau, ca.DM.zeros(n))
    tau_u = -ca.mtimes(B.T, psi) / P["R"]
    upper, lower = model.bounds(x, P["pull_only"])
    eps = P["smoothing"]
    clipped = _smin(_smax(tau_u, lower, eps), upper, eps)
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
        model=model, layout=layout, costate=costate,
        rhs=ca.Function("hamiltonian_rhs", [y, p], [ydot], ["y", "p"], ["ydot"]),
        jac=ca.Function("hamiltonian_jac", [y, p], [ca.jacobian(ydot, y)], ["y", "p"], ["dydot_dy"]),
        control=ca.Function("optimal_control", [y, p], [tau_star, upper, lower, tau_u], ["y", "p"],
                            ["tau", "upper", "lower", "tau_unconstrained"]),
        hamiltonian=ca.Function("hamiltonian", [y, p], [H_star, L_star], ["y", "p"], ["H", "L"]),
    )
