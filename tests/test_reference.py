"""Cross-check of the CasADi drive models against the NumPy/Pinocchio reference.

docs/model.md section 2 (paper Eqs. 1-9). :mod:`cable_robot.reference` recomputes the
state equations with numeric Pinocchio, an analytic cable Jacobian from frame
Jacobians, Jd Xd from anchor accelerations and ``numpy.linalg.solve``; the CasADi
model uses the symbolic Pinocchio bridge and algorithmic differentiation. The two must
agree to 1e-9 (relative, scaled by max(1, |value|)) at seeded random states, and the
CasADi Jacobian of the state equation must match central differences of the reference.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cable_robot.reference import NumericReference

RTOL = 1e-9
N_STATES = 24
PAYLOADS = (0.0, 13.0, 20.0)
STIFFNESSES = (5.0, 20.0)


# ---- helpers ----------------------------------------------------------------------------
def _close(actual, expected, rtol=RTOL, what=""):
    """|actual - expected| <= rtol * max(1, |expected|), elementwise."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    err = np.abs(actual - expected) / np.maximum(1.0, np.abs(expected))
    worst = np.unravel_index(np.argmax(err), err.shape) if err.size else ()
    assert err.max(initial=0.0) <= rtol, (
        f"{what}: scaled error {err.max():.3e} > {rtol:.0e} at {worst} "
        f"(casadi {actual[worst]!r}, reference {expected[worst]!r})")


def _np(dm) -> np.ndarray:
    return dm.full() if isinstance(dm, ca.DM) else np.asarray(dm, dtype=float)


def _random_case(robot, ref, seed: int):
    """A reproducible random state of both models with its parameters.

    X: x, y in [-0.3, 0.3] m, z in [1.2, 2.0] m, angles in [-0.4, 0.4] rad; velocities
    in [-1, 1]; motor angles beta' = equilibrium value beta(X) + r T_s(X) / K plus
    N(0, 0.02) rad; payload and stiffness cycle through PAYLOADS x STIFFNESSES;
    beta0, q0 from the static equilibrium at the task start (docs/model.md section 5).
    """
    rng = np.random.default_rng([20240601, seed])
    m_p = PAYLOADS[seed % len(PAYLOADS)]
    K = np.full(robot.n, STIFFNESSES[(seed // len(PAYLOADS)) % len(STIFFNESSES)])
    X = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(1.2, 2.0), rng.uniform(-0.4, 0.4, 3)]
    Xd = rng.uniform(-1.0, 1.0, 6)
    p = robot.flexible_parameters(m_p, K)
    beta0, q0 = p["beta0"], p["q0"]
    r = robot.drives.array("pulley_radius")
    bm_eq = ref.drum_angles(X, beta0, q0) + r * ref.static_tensions(X, m_p) / K
    bm = bm_eq + rng.normal(0.0, 0.02, robot.n)
    bmd = rng.uniform(-1.0, 1.0, robot.n)
    tau = rng.uniform(0.0, robot.drives.array("stall_torque"))
    return dict(x_flex=np.r_[X, Xd, bm, bmd], x_rigid=np.r_[X, Xd], tau=tau, m_p=m_p, K=K,
                beta0=beta0, q0=q0)


def _jacobian_function(model) -> ca.Function:
    """d ode / d x as an SX Function with the ode's inputs."""
    ins = [ca.SX.sym(name, model.ode.size_in(i)) for i, name in enumerate(model.ode.name_in())]
    return ca.Function(f"{model.ode.name()}_jac_x", ins, [ca.jacobian(model.ode(*ins), ins[0])])


def _central_differences(f, x, h):
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.column_stack(cols)


# Step and tolerance of the finite-difference check (all states are O(1) in SI units).
# A central difference has error  h^2/6 f''' + (rounding of f) / h.
# - Truncation: along any state direction the model varies on length scales L >= 0.1
#   (m for positions: cable lengths >= 1 m, platform radius 0.35 m; rad for angles,
#   where trigonometric terms have L = 1), so |d^3 f_i / dx_j^3| <= s_i / L^2 with
#   s_i = max_j |df_i/dx_j| the row's largest sensitivity: error <= h^2 s_i / (6 L^2).
# - Rounding: each evaluation of f_i carries an absolute error of at most
#   c eps (|f_i| + s_i |x|_inf), c <= 100 operations deep, eps = 2.2e-16 (the
#   intermediates, e.g. K beta / j' in beta'dd, are of size s_i |x|); it enters
#   doubled and divided by 2h: error <= c eps (|f_i| + s_i |x|_inf) / h.
# With h = 1e-5: truncation 1.7e-9 s_i, rounding 2.2e-9 (|f_i| + s_i |x|_inf); we allow
# 3x that bound. The observed errors are about 1e-11 s_i, and any missing or wrong term
# of the Jacobian is many orders larger (see test_checks_detect_model_changes).
FD_STEP = 1e-5
_L, _C, _EPS = 0.1, 100.0, np.finfo(float).eps


def _fd_tolerance(J, f, x, h=FD_STEP):
    s = np.max(np.abs(J), axis=1)
    trunc = h**2 * s / (6 * _L**2)
    rnd = _C * _EPS * (np.abs(f) + s * max(1.0, np.max(np.abs(x)))) / h
    return 3.0 * (trunc + rnd)[:, None] * np.ones_like(J)


def _check_jacobian(J_casadi, f, x, what):
    J_fd = _central_differences(f, x, FD_STEP)
    tol = _fd_tolerance(J_casadi, f(x), x)
    err = np.abs(J_casadi - J_fd)
    bad = err > tol
    assert not bad.any(), (f"{what}: {bad.sum()} entries off, worst {np.max(err / tol):.2f} x tol at "
                           f"{np.unravel_index(np.argmax(err / tol), err.shape)}")


# ---- fixtures ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ref(robot):
    return NumericReference(robot)


@pytest.fixture(scope="module")
def models(robot):
    """CasADi drive models and their x-Jacobians, keyed by (kind, include_jdot)."""
    out = {}
    for kind in ("rigid", "flexible"):
        for jd in (True, False):
            m = robot.drive_model(kind, include_jdot=jd)
            out[kind, jd] = (m, _jacobian_function(m))
    return out


@pytest.fixture(scope="module")
def cases(robot, ref):
    return [_random_case(robot, ref, s) for s in range(N_STATES)]


SEEDS = list(range(N_STATES))


# ---- the reference itself ---------------------------------------------------------------
def test_reference_kinematics_self_consistent(robot, ref, cases):
    """The analytic J and Jd Xd of the reference equal differences of its own q(X), J(X)."""
    h = 1e-6
    for c in cases[:6]:
        X, Xd = c["x_rigid"][:6], c["x_rigid"][6:]
        J = ref.jacobian(X)
        J_fd = _central_differences(ref.lengths, X, h)
        np.testing.assert_allclose(J, J_fd, atol=1e-8)
        # Jd Xd = d/dt (J(X + t Xd)) Xd at t = 0
        JdXd_fd = (ref.jacobian(X + h * Xd) - ref.jacobian(X - h * Xd)) @ Xd / (2 * h)
        np.testing.assert_allclose(ref.jdot_xdot(X, Xd), JdXd_fd, atol=1e-7)
        # base anchors are the URDF's, platform anchors are p + R c
        a, p = ref.anchors(X)
        np.testing.assert_allclose(a, robot.structure.base_anchor_positions, atol=1e-12)
        ps, pt, th = X[3:]
        Rz = np.array([[np.cos(ps), -np.sin(ps), 0], [np.sin(ps), np.cos(ps), 0], [0, 0, 1]])
        Ry = np.array([[np.cos(pt), 0, np.sin(pt)], [0, 1, 0], [-np.sin(pt), 0, np.cos(pt)]])
        Rx = np.array([[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
        R = Rz @ Ry @ Rx
        np.testing.assert_allclose(p, X[:3] + robot.structure.platform_anchor_positions @ R.T, atol=1e-12)


def test_reference_statics_sign(robot, ref):
    """At the task start the payload hangs (z down): positive static tensions.

    With D Xdd + C + G = forces, gravity +g along z_B gives G_z = -(m_platform + m_p) g.
    """
    X0 = np.asarray(robot.task.x0)
    for m_p in PAYLOADS:
        mass = robot.structure.platform_mass + m_p
        G = ref.gravity(X0, m_p)
        assert G[2] == pytest.approx(-mass * 9.81, rel=1e-12)
        Ts = ref.static_tensions(X0, m_p)
        assert np.all(Ts > 0)
        _close(Ts, robot.static_tensions(X0, m_p), what="static tensions")


# ---- CasADi versus reference ------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_kinematics_and_dynamics_match(robot, ref, cases, seed):
    c = cases[seed]
    X, Xd, m_p = c["x_rigid"][:6], c["x_rigid"][6:], c["m_p"]
    kin, dyn = robot.kinematics, robot.dynamics
    _close(_np(kin.lengths(X)).ravel(), ref.lengths(X), what="q")
    _close(_np(kin.jacobian(X)), ref.jacobian(X), what="J")
    _close(_np(kin.jdot_xdot(X, Xd)).ravel(), ref.jdot_xdot(X, Xd), what="Jd Xd")
    _close(_np(dyn.D(X, m_p)), ref.mass_matrix(X, m_p), what="D")
    _close(_np(dyn.G(X, m_p)).ravel(), ref.gravity(X, m_p), what="G")
    _close(_np(dyn.C(X, Xd, m_p)).ravel(), ref.nonlinear_effects(X, Xd, m_p) - ref.gravity(X, m_p), what="C")


@pytest.mark.parametrize("include_jdot", [True, False], ids=["jdot", "no_jdot"])
@pytest.mark.parametrize("seed", SEEDS)
def test_flexible_ode_and_tension_match(ref, models, cases, seed, include_jdot):
    c = cases[seed]
    m, _ = models["flexible", include_jdot]
    args = (c["x_flex"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
    _close(_np(m.ode(*args)).ravel(), ref.flexible_ode(*args, include_jdot=include_jdot), what="flexible xdot")
    _close(_np(m.tension(*args)).ravel(), ref.tension_flexible(*args, include_jdot=include_jdot),
           what="flexible T")


@pytest.mark.parametrize("include_jdot", [True, False], ids=["jdot", "no_jdot"])
@pytest.mark.parametrize("seed", SEEDS)
def test_rigid_ode_and_tension_match(ref, models, cases, seed, include_jdot):
    c = cases[seed]
    m, _ = models["rigid", include_jdot]
    args = (c["x_rigid"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
    _close(_np(m.ode(*args)).ravel(), ref.rigid_ode(*args[:3], include_jdot=include_jdot), what="rigid xdot")
    _close(_np(m.tension(*args)).ravel(), ref.tension_rigid(*args[:3], include_jdot=include_jdot),
           what="rigid T")


@pytest.mark.parametrize("include_jdot", [True, False], ids=["jdot", "no_jdot"])
@pytest.mark.parametrize("seed", SEEDS)
def test_flexible_jacobian_matches_differences(ref, models, cases, seed, include_jdot):
    c = cases[seed]
    _, jac = models["flexible", include_jdot]
    rest = (c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
    J = _np(jac(c["x_flex"], *rest))
    assert J.shape == (24, 24)
    _check_jacobian(J, lambda z: ref.flexible_ode(z, *rest, include_jdot=include_jdot), c["x_flex"],
                    "flexible d xdot / d x")


@pytest.mark.parametrize("include_jdot", [True, False], ids=["jdot", "no_jdot"])
@pytest.mark.parametrize("seed", SEEDS[::3])
def test_rigid_jacobian_matches_differences(ref, models, cases, seed, include_jdot):
    c = cases[seed]
    _, jac = models["rigid", include_jdot]
    rest = (c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
    J = _np(jac(c["x_rigid"], *rest))
    assert J.shape == (12, 12)
    _check_jacobian(J, lambda z: ref.rigid_ode(z, *rest[:2], include_jdot=include_jdot), c["x_rigid"],
                    "rigid d xdot / d x")


def test_without_gravity_matches(robot, cases):
    ref0 = NumericReference(robot, gravity=False)
    for kind in ("rigid", "flexible"):
        m = robot.drive_model(kind, gravity=False)
        for c in cases[:6]:
            if kind == "rigid":
                args = (c["x_rigid"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
                _close(_np(m.ode(*args)).ravel(), ref0.rigid_ode(*args[:3]), what="rigid xdot, g = 0")
            else:
                args = (c["x_flex"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
                _close(_np(m.ode(*args)).ravel(), ref0.flexible_ode(*args), what="flexible xdot, g = 0")


def test_wide_robot_matches(wide_robot):
    """The second bundled robot (other geometry and pulley radii) agrees as well."""
    ref = NumericReference(wide_robot)
    m = wide_robot.drive_model("flexible")
    jac = _jacobian_function(m)
    for seed in range(4):
        c = _random_case(wide_robot, ref, seed)
        args = (c["x_flex"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
        _close(_np(m.ode(*args)).ravel(), ref.flexible_ode(*args), what="wide flexible xdot")
        _close(_np(m.tension(*args)).ravel(), ref.tension_flexible(*args), what="wide flexible T")
        _check_jacobian(_np(jac(*args)), lambda z: ref.flexible_ode(z, *args[1:]), c["x_flex"],
                        "wide flexible d xdot / d x")


# ---- the checks can fail ----------------------------------------------------------------
def test_checks_detect_model_changes(robot, ref, models, cases):
    """Negative controls: small but real model differences trip the same checks."""
    c = cases[1]
    args = (c["x_flex"], c["tau"], c["m_p"], c["K"], c["beta0"], c["q0"])
    m_nojd, jac_nojd = models["flexible", False]
    # dropping Jd Xd (the paper's Eq. 7) is detected in the values and in the Jacobian
    with pytest.raises(AssertionError):
        _close(_np(m_nojd.ode(*args)).ravel(), ref.flexible_ode(*args, include_jdot=True))
    with pytest.raises(AssertionError):
        _check_jacobian(_np(jac_nojd(*args)), lambda z: ref.flexible_ode(z, *args[1:]), c["x_flex"], "")
    # a 1e-6 relative change of the pulley inertia is detected by the 1e-9 tolerance
    pert = NumericReference(robot)
    pert.j_pulley = pert.j_pulley * (1 + 1e-6)
    m, _ = models["flexible", True]
    with pytest.raises(AssertionError):
        _close(_np(m.tension(*args)).ravel(), pert.tension_flexible(*args))
    # a payload off by 1 g is detected
    with pytest.raises(AssertionError):
        _close(_np(m.ode(*args)).ravel(), ref.flexible_ode(c["x_flex"], c["tau"], c["m_p"] + 1e-3, *args[3:]))
