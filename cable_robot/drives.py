"""State equations of the rigid and flexible drive models (docs/model.md sections 2-3).

Notation (all diagonal n x n): r pulley radius [m], j pulley inertia [kg m^2], j'
motor inertia [kg m^2], K torsional stiffness [N m/rad]. Platform dynamics
D Xdd + C + G = -J^T T (paper Eq. 1), drum angle beta(X) = beta_0 - (q(X) - q_0)/r and
betadd = -(J Xdd + Jd Xd) / r (Eq. 4).

Rigid, 12 states x = [X, Xd]:

.. math::
    (D + J^T r^{-1} (j + j') r^{-1} J) \\ddot X
      = -J^T r^{-1} \\tau - C - G - J^T r^{-1} (j + j') r^{-1} \\dot J \\dot X

Flexible, 24 states x = [X, Xd, beta', beta'd] (paper Eqs. 5-9, Eq. 7 with the
Jd Xd term that the paper drops, kept by default):

.. math::
    (D + J^T r^{-1} j r^{-1} J) \\ddot X
      = J^T r^{-1} K (\\beta(X) - \\beta') - C - G - J^T r^{-1} j r^{-1} \\dot J \\dot X

    \\ddot\\beta' = j'^{-1} (\\tau + K (\\beta(X) - \\beta'))

Tensions: T = r^-1 (K (beta' - beta) - j betadd) (flexible), T = r^-1 (tau - (j + j')
betadd) (rigid). Actuator bounds (section 3, paper Eqs. 13-14 corrected):
U+ = tau_s - (tau_s/omega_m) w, U- = -tau_s - (tau_s/omega_m) w, w the motor speed,
and tau >= 0 for pull-only drives.

The 6 x 6 system of Xdd is solved by a symbolic LDL^T factorisation (:func:`spd_solve`):
its matrix is symmetric positive definite, so no pivoting is needed, and the expression
graph is smaller than CasADi's general QR-based ``solve`` (the Hamiltonian Jacobians have
about 18% fewer instructions, so they compile and evaluate faster).
"""

from __future__ import annotations

import dataclasses
import types

import casadi as ca

from .config import DriveParameters
from .kinematics import CableKinematics
from .names import drive_kind


@dataclasses.dataclass(frozen=True)
class SpringCoordinates:
    """The flexible model in spring coordinates (docs/model.md §4.2), for a stiff drive's direct NLP.

    z = [X, Xd, sigma, nu] replaces the motor angle and speed by the spring torque
    sigma = K (beta' - beta(X)) and its scaled rate nu = (K / omega) (beta'd - betad(X, Xd)),
    both [N m], with omega = sqrt(K / j') the drive's natural frequency. Then
    sigma' = omega nu and nu' = (K / omega) (beta'dd - betadd), betadd = -(J Xdd + Jd Xd) / r
    (the exact rate of betad(X, Xd), whether or not the model keeps Jd Xd): every term scales
    with omega, where the motor coordinates' scale with omega^2 = K / j'.

    Attributes:
        to_x: ``(z, K, beta0, q0) -> x``: the model states of spring coordinates.
        to_z: ``(x, K, beta0, q0) -> z``: the spring coordinates of model states.
        ode_tension: ``(z, tau, m_p, K, beta0, q0) -> (zdot, T, w)``: the state equation, the
            tensions [N] and the motor speeds [rad/s] in spring coordinates (the motor speed,
            a state of the motor coordinates, is a function of z here).
        motor_line: ``(w, pull_only) -> (upper, lower)`` [N m]: the torque bounds at the motor
            speeds w (as ``DriveModel.bounds``).
    All four take the model's ``theta`` last when it has one.
    """

    to_x: ca.Function
    to_z: ca.Function
    ode_tension: ca.Function
    motor_line: ca.Function


@dataclasses.dataclass(frozen=True)
class DriveModel:
    """Named CasADi Functions of one drive model.

    Attributes:
        kind: ``"rigid"`` or ``"flexible"``.
        nx: Number of states (12 or 24).
        n: Number of cables (controls).
        ode: ``f(x, tau, m_p, K, beta0, q0) -> xdot``. The rigid model ignores K, beta0, q0
            but takes them so that both models share one signature.
        tension: ``tension(x, tau, m_p, K, beta0, q0) -> T[n]`` [N].
        motor_speed: ``motor_speed(x) -> w[n]`` [rad/s].
        bounds: ``bounds(x, pull_only) -> (upper[n], lower[n])`` [N m]; lower is
            max(U-, 0) when ``pull_only`` is 1 and U- when it is 0.
        energy: ``energy(x, m_p, K, beta0, q0) -> E`` [J]: kinetic energy of platform,
            pulleys and motors plus spring energy, without gravitational potential. It is
            conserved when tau = 0 and the model is built with ``gravity=False``.
        gravity: Whether G is included.
        include_jdot: Whether the Jd Xd term is included.
        n_theta: Length of the ``theta`` input every Function takes last (0: none; see
            :func:`build_parametric_drive_model`).
        ode_tension: ``f(x, tau, m_p, K, beta0, q0) -> (xdot, T)`` from one expression graph,
            so that a caller that needs both (the tension barrier of the Hamiltonian)
            shares their common terms.
        tension_depends_on_tau: Whether T depends on the torque (rigid: T = r^-1 (tau -
            (j + j') betadd), a mixed constraint) or on the state alone (flexible: a pure
            state constraint).
        twist_rate: ``twist_rate(x) -> d[n]`` [rad/s]: the rate of the spring's twist,
            beta'd - betad (flexible; the rigid model has no spring and returns 0). The
            drive-mode damping of the indirect method's cost weighs it (docs/model.md §4.2).
        spring: The flexible model in :class:`SpringCoordinates` (None for the rigid model).
    """

    kind: str
    nx: int
    n: int
    ode: ca.Function
    tension: ca.Function
    motor_speed: ca.Function
    bounds: ca.Function
    energy: ca.Function
    gravity: bool
    include_jdot: bool
    n_theta: int = 0
    ode_tension: ca.Function | None = None
    tension_depends_on_tau: bool = True
    twist_rate: ca.Function | None = None
    spring: SpringCoordinates | None = None

    PARAMS = ("m_p", "K", "beta0", "q0")


def build_drive_model(kind: str, pin_fun: ca.Function, kin: CableKinematics, drives: DriveParameters,
                      *, gravity: bool = True, include_jdot: bool = True) -> DriveModel:
    """Build the state equation, tension, motor speed, bounds and energy of a drive model.

    Args:
        kind: ``"rigid"`` (12 states) or ``"flexible"`` (24 states).
        pin_fun: The ``pinocchio_dynamics`` Function (D, nle, G with symbolic m_p).
        kin: The cable kinematics.
        drives: Drive parameters (r, j, j', tau_s, omega_m; K is a runtime input).
        gravity: Include G(X) (turn off for energy-conservation checks).
        include_jdot: Include the Jd Xd term (the paper's Eq. 7 drops it).

    Raises:
        ValueError: ``kind`` is not ``"rigid"`` or ``"flexible"``.
    """
    values = {k: ca.DM(drives.array(name)) for k, name in (("r", "pulley_radius"), ("jp", "pulley_inertia"),
                                                           ("jm", "motor_inertia"), ("tau_s", "stall_torque"),
                                                           ("w_m", "no_load_speed"))}

    def dyn(X, Xd, m_p):
        return pin_fun(q=X, v=Xd, m_p=m_p)

    return _drive_model(kind, dyn, kin, values, [], gravity=gravity, include_jdot=include_jdot)


#: Blocks of the ``theta`` input of :func:`build_parametric_drive_model`, in order: name -> size
#: as a function of the cable count n. ``geometry`` is the input of
#: :func:`cable_robot.kinematics.build_parametric_kinematics` (a, b, r).
def theta_sizes(n: int) -> dict[str, int]:
    """``{"geometry": 7n, "pulley_inertia": n, "motor_inertia": n, "stall_torque": n,
    "no_load_speed": n, "inertia": 10, "payload_offset": 3}``."""
    return {"geometry": 7 * n, "pulley_inertia": n, "motor_inertia": n, "stall_torque": n, "no_load_speed": n,
            "inertia": 10, "payload_offset": 3}


def build_parametric_drive_model(kind: str, pin_param: ca.Function, kin: CableKinematics, n: int, *,
                                 gravity: bool = True, include_jdot: bool = True) -> DriveModel:
    """The drive model with the robot's numbers as one more input, ``theta``, of every Function.

    theta holds, in the order of :func:`theta_sizes`: the anchors and pulley radii
    (``geometry``), j, j', tau_s, omega_m per cable, the platform body's mass, centre of
    mass and inertia (``inertia``, the bridge's input of that name) and the payload's
    offset. Robots of one topology (cable count, chain, frame names) get the same
    expressions, so their generated code is the same, byte for byte.

    Args:
        kind: ``"rigid"`` or ``"flexible"``.
        pin_param: The bridge Function with its ``inertia`` and ``payload_offset`` inputs.
        kin: :func:`cable_robot.kinematics.build_parametric_kinematics` of it.
        n: Number of cables.
        gravity: Include G(X).
        include_jdot: Include the Jd Xd term.
    """
    sizes = theta_sizes(n)
    theta = ca.SX.sym("theta", sum(sizes.values()))
    blocks, k = {}, 0
    for name, size in sizes.items():
        blocks[name] = theta[k:k + size]
        k += size
    geometry = blocks["geometry"]
    values = {"r": geometry[6 * n:], "jp": blocks["pulley_inertia"], "jm": blocks["motor_inertia"],
              "tau_s": blocks["stall_torque"], "w_m": blocks["no_load_speed"]}

    def dyn(X, Xd, m_p):
        return pin_param(q=X, v=Xd, m_p=m_p, inertia=blocks["inertia"], payload_offset=blocks["payload_offset"])

    bound = types.SimpleNamespace(  # the kinematics with this theta's geometry bound
        n=kin.n, nx=kin.nx,
        jacobian=lambda X: kin.jacobian(X, geometry), jdot_xdot=lambda X, Xd: kin.jdot_xdot(X, Xd, geometry),
        drum_angles=lambda X, b0, q0: kin.drum_angles(X, b0, q0, geometry),
        drum_speeds=lambda X, Xd: kin.drum_speeds(X, Xd, geometry))
    return _drive_model(kind, dyn, bound, values, [theta], gravity=gravity, include_jdot=include_jdot)


def spd_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """Solve A x = b for a symmetric positive definite A by an unpivoted LDL^T factorisation.

    A = L diag(d) L^T with unit lower-triangular L; then L z = b, y = z / d, L^T x = y.
    Only the lower triangle of A is read. For SX, this is a straight-line graph of about
    n^3/6 multiply-adds and n divisions, with no square roots.

    Args:
        A: Symmetric positive definite matrix, (n, n).
        b: Right-hand sides, (n, k).

    Returns:
        x, (n, k).
    """
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    d = [None] * n
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k] * d[k]
        d[j] = s
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k] * d[k]
            L[i][j] = s / d[j]
    cols = []
    for c in range(b.shape[1]):
        z = [None] * n
        for i in range(n):
            s = b[i, c]
            for k in range(i):
                s = s - L[i][k] * z[k]
            z[i] = s
        x = [None] * n
        for i in reversed(range(n)):
            s = z[i] / d[i]
            for k in range(i + 1, n):
                s = s - L[k][i] * x[k]
            x[i] = s
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def _drive_model(kind: str, dyn, kin, values: dict, extra: list, *, gravity: bool, include_jdot: bool) -> DriveModel:
    """The drive model's Functions from the dynamics ``dyn(X, Xd, m_p)``, the kinematics, the
    drive values (DM or SX) and ``extra`` inputs (``theta``) appended to every Function."""
    kind = drive_kind(kind).value
    n, m = kin.n, kin.nx
    r, jp, jm, tau_s, w_m = (values[k] for k in ("r", "jp", "jm", "tau_s", "w_m"))
    extra_names = ["theta"] * len(extra)

    nx = 2 * m if kind == "rigid" else 2 * m + 2 * n
    x = ca.SX.sym("x", nx)
    tau = ca.SX.sym("tau", n)
    m_p = ca.SX.sym("m_p")
    K = ca.SX.sym("K", n)
    beta0 = ca.SX.sym("beta0", n)
    q0 = ca.SX.sym("q0", n)
    pull_only = ca.SX.sym("pull_only")
    X, Xd = x[:m], x[m:2 * m]

    out = dyn(X, Xd, m_p)
    D, nle, G = out["D"], out["nle"], out["G"]
    if not gravity:
        nle = nle - G
    J = kin.jacobian(X)
    jdxd = kin.jdot_xdot(X, Xd) if include_jdot else ca.SX.zeros(n)
    beta = kin.drum_angles(X, beta0, q0)
    betad = kin.drum_speeds(X, Xd)

    if kind == "rigid":
        jj = jp + jm
        A = D + ca.mtimes([J.T, ca.diag(jj / r**2), J])
        b = -ca.mtimes(J.T, tau / r) - nle - ca.mtimes(J.T, jj / r**2 * jdxd)
        Xdd = spd_solve(A, b)
        xdot = ca.vertcat(Xd, Xdd)
        betadd = -(ca.mtimes(J, Xdd) + jdxd) / r
        T = (tau - jj * betadd) / r
        w = betad
        kinetic = 0.5 * ca.dot(Xd, ca.mtimes(D, Xd)) + 0.5 * ca.sum1(jj * betad**2)
        spring = 0
        twist_rate = ca.SX.zeros(n)
    else:
        bm, bmd = x[2 * m:2 * m + n], x[2 * m + n:]
        A = D + ca.mtimes([J.T, ca.diag(jp / r**2), J])
        b = ca.mtimes(J.T, K * (beta - bm) / r) - nle - ca.mtimes(J.T, jp / r**2 * jdxd)
        Xdd = spd_solve(A, b)
        bmdd = (tau + K * (beta - bm)) / jm
        xdot = ca.vertcat(Xd, Xdd, bmd, bmdd)
        betadd = -(ca.mtimes(J, Xdd) + jdxd) / r
        T = (K * (bm - beta) - jp * betadd) / r
        w = bmd
        kinetic = (0.5 * ca.dot(Xd, ca.mtimes(D, Xd)) + 0.5 * ca.sum1(jp * betad**2)
                   + 0.5 * ca.sum1(jm * bmd**2))
        spring = 0.5 * ca.sum1(K * (beta - bm) ** 2)
        twist_rate = bmd - betad

    energy = kinetic + spring
    spring_coordinates = None if kind == "rigid" else _spring_coordinates(
        x, tau, m_p, K, beta0, q0, extra, extra_names, dyn, kin, values, kind,
        _motor_line(n, tau_s, w_m, pull_only, extra, extra_names), gravity=gravity, include_jdot=include_jdot)
    upper = tau_s - tau_s / w_m * w
    u_minus = -tau_s - tau_s / w_m * w
    lower = pull_only * ca.fmax(u_minus, 0) + (1 - pull_only) * u_minus

    args = [x, tau, m_p, K, beta0, q0, *extra]
    names = ["x", "tau", "m_p", "K", "beta0", "q0", *extra_names]
    return DriveModel(
        kind=kind, nx=nx, n=n,
        ode=ca.Function(f"{kind}_ode", args, [xdot], names, ["xdot"]),
        tension=ca.Function(f"{kind}_tension", args, [T], names, ["T"]),
        motor_speed=ca.Function(f"{kind}_motor_speed", [x, *extra], [w], ["x", *extra_names], ["w"]),
        bounds=ca.Function(f"{kind}_bounds", [x, pull_only, *extra], [upper, lower],
                           ["x", "pull_only", *extra_names], ["upper", "lower"]),
        energy=ca.Function(f"{kind}_energy", [x, m_p, K, beta0, q0, *extra], [energy],
                           ["x", "m_p", "K", "beta0", "q0", *extra_names], ["E"]),
        gravity=gravity, include_jdot=include_jdot, n_theta=sum(e.numel() for e in extra),
        ode_tension=ca.Function(f"{kind}_ode_tension", args, [xdot, T], names, ["xdot", "T"]),
        tension_depends_on_tau=bool(ca.depends_on(T, tau)),
        twist_rate=ca.Function(f"{kind}_twist_rate", [x, *extra], [twist_rate], ["x", *extra_names], ["d"]),
        spring=spring_coordinates,
    )


def _motor_line(n: int, tau_s, w_m, pull_only, extra, extra_names) -> ca.Function:
    """``(w, pull_only[, theta]) -> (upper, lower)``: the torque bounds [N m] at the motor speeds w [rad/s]."""
    w = ca.SX.sym("w", n)
    upper = tau_s - tau_s / w_m * w
    u_minus = -tau_s - tau_s / w_m * w
    lower = pull_only * ca.fmax(u_minus, 0) + (1 - pull_only) * u_minus
    return ca.Function("motor_line", [w, pull_only, *extra], [upper, lower], ["w", "pull_only", *extra_names],
                       ["upper", "lower"])


def _spring_coordinates(x, tau, m_p, K, beta0, q0, extra, extra_names, dyn, kin, values, kind: str,
                        motor_line: ca.Function, *, gravity: bool, include_jdot: bool) -> SpringCoordinates:
    """The flexible model's :class:`SpringCoordinates` from its symbols, its dynamics ``dyn(X, Xd,
    m_p)``, kinematics, drive values and motor line.

    The state equation is written in z itself, with the spring torque sigma where the motor
    coordinates have K (beta' - beta(X)): the same equations, but without the drum angle, so
    beta0 and q0 drop out, and without the difference of two angles that a stiff spring
    multiplies by K."""
    n, m = kin.n, kin.nx
    r, jp, jm = values["r"], values["jp"], values["jm"]
    omega = ca.sqrt(K / jm)
    scale = ca.sqrt(K * jm)  # K / omega [N m s]
    z = ca.SX.sym("z", x.numel())
    Xz, Xdz, sigma, nu = z[:m], z[m:2 * m], z[2 * m:2 * m + n], z[2 * m + n:]
    betad = kin.drum_speeds(Xz, Xdz)
    x_of_z = ca.vertcat(Xz, Xdz, kin.drum_angles(Xz, beta0, q0) + sigma / K, betad + omega * nu / K)
    X, Xd = x[:m], x[m:2 * m]
    z_of_x = ca.vertcat(X, Xd, K * (x[2 * m:2 * m + n] - kin.drum_angles(X, beta0, q0)),
                        scale * (x[2 * m + n:] - kin.drum_speeds(X, Xd)))
    out = dyn(Xz, Xdz, m_p)
    nle = out["nle"] if gravity else out["nle"] - out["G"]
    J = kin.jacobian(Xz)
    jdxd_exact = kin.jdot_xdot(Xz, Xdz)
    jdxd = jdxd_exact if include_jdot else ca.SX.zeros(n)
    A = out["D"] + ca.mtimes([J.T, ca.diag(jp / r**2), J])
    Xdd = spd_solve(A, -ca.mtimes(J.T, sigma / r) - nle - ca.mtimes(J.T, jp / r**2 * jdxd))
    T = (sigma + jp * (ca.mtimes(J, Xdd) + jdxd) / r) / r  # (K (beta' - beta) - j betadd) / r
    betadd = -(ca.mtimes(J, Xdd) + jdxd_exact) / r  # the exact rate of betad(X, Xd)
    zdot = ca.vertcat(Xdz, Xdd, omega * nu, scale * ((tau - sigma) / jm - betadd))
    w = betad + omega * nu / K
    coords = ["K", "beta0", "q0", *extra_names]
    return SpringCoordinates(
        to_x=ca.Function(f"{kind}_spring_to_x", [z, K, beta0, q0, *extra], [x_of_z], ["z", *coords], ["x"]),
        to_z=ca.Function(f"{kind}_spring_to_z", [x, K, beta0, q0, *extra], [z_of_x], ["x", *coords], ["z"]),
        ode_tension=ca.Function(f"{kind}_spring_ode_tension", [z, tau, m_p, K, beta0, q0, *extra], [zdot, T, w],
                                ["z", "tau", "m_p", "K", "beta0", "q0", *extra_names], ["zdot", "T", "w"]),
        motor_line=motor_line)
