"""Initial guesses and warm-start meshes for the collocation solvers (docs/model.md section 4).

One quintic rest-to-rest path serves the indirect method (with zero costates) and the
direct method (with holding torques). :func:`flexible_from_rigid` seeds the flexible
TPBVP from a rigid solution, as the paper does; :func:`coarse` and :func:`thin` shape
a warm start's mesh for ``solve_bvp``, which only ever adds nodes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .drive_mode import graded_nodes


def quintic_guess(x0: np.ndarray, xf: np.ndarray, m: int, t: np.ndarray, tf: float | None = None) -> np.ndarray:
    """Rest-to-rest quintic path of the m platform coordinates and their rates.

    X(t) = X0 + (Xf - X0) h(t/tf) with h(s) = 10 s^3 - 15 s^4 + 6 s^5, so that the
    velocity and acceleration vanish at both ends.

    Args:
        x0, xf: End states; their first m entries are the platform pose X [m, rad].
        m: Number of platform coordinates.
        t: Times [s] in [0, tf].
        tf: Duration of the move [s]; default ``t[-1]``.

    Returns:
        (2 m, t.size): X [m, rad] then Xd [m/s, rad/s] at ``t``.
    """
    tf = float(t[-1]) if tf is None else float(tf)
    s = t / tf
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / tf
    dX = (xf[:m] - x0[:m])[:, None]
    return np.vstack([x0[:m, None] + dX * h, dX * hd])


def flexible_from_rigid(robot, rigid, params: dict, R=None, *, consistent: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Seed the 48 flexible TPBVP unknowns from a rigid solution (the paper's approach).

    The motor angle is the drum angle plus the spring's static twist, beta' = beta +
    r T / K; the motor costates follow from the control law tau = -psi_4 / (R j').

    ``consistent`` also makes the platform costates consistent with the spring to leading
    order in 1/K (docs/model.md §4.2). The costate equation of beta' carries
    K (r^-1 J M_f^-1 psi_V + psi_4 / j'), which the flexible optimum keeps O(1) only if the
    bracket is O(1/K). With the rigid psi_V and psi_4 = -R j' tau_u it is r^-1 J (M_f^-1 -
    M_r^-1) psi_V, about 2 % of the torque on the default robot: times K = 10,000 a residual
    the Newton iteration does not recover from. The lift takes psi_V = M_f M_r^-1 psi_V^rigid
    = psi_V^rigid - J^T (j'/r) R tau_u (M_r = M_f + J^T r^-1 j' r^-1 J), which zeroes the
    bracket, and psi_4 from the unclipped torque tau_u of the rigid control law.

    Args:
        robot: The robot.
        rigid: A rigid :class:`~cable_robot.solvers.result.TrajectoryResult`.
        params: Runtime parameters of the flexible model (``m_p``, ``K``, ``beta0``, ``q0``).
        R: Torque weights (n,); default 1.
        consistent: Lift the costates consistently (for stiff drives); False: the paper's lift.

    Returns:
        ``(t, y)`` with y = [x; psi] of the flexible system on the rigid mesh.
    """
    n, m = robot.n, robot.kinematics.nx
    t = rigid.t
    r = robot.drives.array("pulley_radius")
    jm = robot.drives.array("motor_inertia")
    K = params["K"]
    X = rigid.x[:m]
    beta = np.column_stack([np.asarray(robot.kinematics.drum_angles(X[:, k], params["beta0"],
                                                                    params["q0"])).ravel()
                            for k in range(t.size)])
    bm = beta + r[:, None] * rigid.tension / K[:, None]
    bmd = np.gradient(bm, t, axis=1)
    R = np.ones(n) if R is None else np.asarray(R)
    psi, tau = rigid.psi, rigid.tau
    if consistent and t.size:
        N = t.size
        ode = robot.drive_model("rigid").ode.map(N)
        args = (params["m_p"], K, params["beta0"], params["q0"])
        f0 = np.asarray(ode(rigid.x, np.zeros((n, N)), *args))
        # f is affine in tau: df/dtau_i = f(x, e_i) - f(x, 0); tau_u = -R^-1 (df/dtau)^T psi
        tau = -np.vstack([np.sum((np.asarray(ode(rigid.x, np.outer(np.eye(n)[i], np.ones(N)), *args)) - f0)
                                 * rigid.psi, axis=0) for i in range(n)]) / R[:, None]
        J = np.asarray(robot.kinematics.jacobian.map(N)(X)).reshape(n, N, m)
        psi = rigid.psi.copy()
        psi[m:2 * m] -= np.einsum("ikj,ik->jk", J, (jm / r * R)[:, None] * tau)
    psi4 = -(R * jm)[:, None] * tau
    psi3 = -np.gradient(psi4, t, axis=1)
    return t, np.vstack([rigid.x, bm, bmd, psi, psi3, psi4])


def coarse(t: np.ndarray, y: np.ndarray, nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Re-mesh a warm start onto ``nodes`` uniform nodes (linear interpolation); a mesh
    already that small is returned as it is."""
    if t.size <= nodes:
        return t, y
    tc = np.linspace(t[0], t[-1], nodes)
    return tc, np.vstack([np.interp(tc, t, row) for row in y])


def graded(t: np.ndarray, y: np.ndarray, nodes: int, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Re-mesh a guess onto a mesh graded towards both ends for a drive mode of ``omega``
    [rad/s] (:func:`cable_robot.solvers.drive_mode.graded_nodes`; linear interpolation)."""
    tg = t[0] + graded_nodes(float(t[-1] - t[0]), nodes, omega)
    tg[-1] = t[-1]
    return tg, np.vstack([np.interp(tg, t, row) for row in y])


def thin(t: np.ndarray, y: np.ndarray, max_nodes: int, h_max: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """Drop every other node of a warm start while it uses more than half of ``max_nodes``.

    Two reasons (``TPBVPOptions.warm_nodes`` sets the count the TPBVP solver passes here):
    the first Newton steps of a warm start, which carry it to the new payload and evaluate
    Jacobians, are cheaper on fewer nodes, and the mesh control refines what they need
    afterwards (the native back end also removes nodes where the residual allows, but a
    dense warm start pays for its size in every Newton step first); and a guess at the node
    cap would leave solve_bvp's back end (which only adds nodes) no room to refine. Dropping
    every other node keeps the guess's node distribution (dense where it was dense).

    ``h_max`` [s] keeps a node whose neighbours are more than ``h_max`` apart, so that no
    interval grows past it (a stiff drive's mesh keeps its mode resolved, docs/model.md
    §4.2); thinning stops when no node can go.
    """
    while t.size > max_nodes // 2:
        drop = np.zeros(t.size, dtype=bool)
        drop[1:-1:2] = True
        drop[1:-1] &= (t[2:] - t[:-2]) <= h_max
        if not drop.any():
            break
        t, y = t[~drop], y[:, ~drop]
    return t, y


def rescaled(result, tf: float, m: int):
    """A solution of a rest-to-rest move stretched to the duration ``tf`` [s]: the warm start of
    a neighbouring duration (the duration continuation of :mod:`.duration_continuation`).

    With s = tf / tf_old the path keeps its shape, t -> s t: the positions (the pose X, and
    the motor angles beta' of the flexible model) stay, the rates (Xd, beta'd) scale by 1/s. The costates follow the double integrator's
    minimum-effort scaling (torque ~ 1/s^2): the rates' costates by 1/s^2, the positions' by
    1/s^3. The end states of a rest-to-rest move do not depend on the duration, so the
    stretched path meets them.

    Args:
        result: A :class:`~.result.TrajectoryResult` of the indirect method (``x``, ``psi``: (nx, N)).
        tf: The new duration [s] (> 0).
        m: Platform coordinates k; the state is [X, Xd] (2k rows) or [X, Xd, beta', beta'd]
            (2k + 2n rows).

    Returns:
        The result with ``t``, ``x`` and ``psi`` stretched and no torque state (a solve from
        it starts with the torque as the control; every other field as it was).
    """
    s = float(tf) / float(result.t[-1])
    rows = np.arange(result.x.shape[0])
    n = (rows.size - 2 * m) // 2  # cables (0: rigid)
    rate = ((rows >= m) & (rows < 2 * m)) | (rows >= 2 * m + n)
    x, psi = result.x.copy(), result.psi.copy()
    x[rate] /= s
    psi[rate] /= s**2
    psi[~rate] /= s**3
    return dataclasses.replace(result, t=result.t * s, x=x, psi=psi, torque_state=None)
