"""Physics checks of the drive models through forward simulation (docs/model.md section 2)."""

import numpy as np

from cable_robot.solvers.simulate import simulate

PARAM_KEYS = ("m_p", "K", "beta0", "q0")


def test_flexible_energy_conserved_unforced_without_gravity(robot):
    """tau = 0, gravity off: platform + pulleys + motors + springs keep their energy."""
    model = robot.drive_model("flexible", gravity=False)
    x0, _, p = robot.boundary_states("flexible", 13.0, 20.0)
    rng = np.random.default_rng(0)
    x0 = x0.copy()
    x0[6:12] = rng.uniform(-0.3, 0.3, 6)      # platform velocity
    x0[12:18] += rng.uniform(-0.2, 0.2, 6)    # spring twist
    x0[18:] = rng.uniform(-3.0, 3.0, 6)       # motor speeds
    args = [p[k] for k in PARAM_KEYS]
    sim = simulate(model, x0, lambda t, x: np.zeros(robot.n), p, (0.0, 1.0), method="DOP853",
                   rtol=1e-12, atol=1e-12)
    assert sim.success, sim.message
    E = np.array([float(model.energy(sim.x[:, k], *args)) for k in range(sim.x.shape[1])])
    E0 = float(model.energy(x0, *args))
    assert E0 > 0.1  # a real amount of energy is exchanged between the subsystems
    spring = [0.5 * np.sum(p["K"] * (np.asarray(robot.kinematics.drum_angles(
        sim.x[:6, k], p["beta0"], p["q0"])).ravel() - sim.x[12:18, k]) ** 2) for k in range(sim.x.shape[1])]
    assert np.ptp(spring) > 1e-3 * E0  # energy really flows through the springs
    assert np.max(np.abs(E - E0)) / E0 <= 1e-6


def test_energy_not_conserved_with_torque(robot):
    """The check above can fail: a constant motor torque does work on the system."""
    model = robot.drive_model("flexible", gravity=False)
    x0, _, p = robot.boundary_states("flexible", 13.0, 20.0)
    args = [p[k] for k in PARAM_KEYS]
    sim = simulate(model, x0, lambda t, x: np.full(robot.n, 0.5), p, (0.0, 0.2), method="DOP853",
                   rtol=1e-10, atol=1e-12)
    E = np.array([float(model.energy(sim.x[:, k], *args)) for k in range(sim.x.shape[1])])
    assert np.ptp(E) > 1e-3


def test_static_equilibrium_is_at_rest(robot):
    """Holding torques at the start pose give zero acceleration in both models."""
    tau = robot.holding_torques(robot.task.x0, 13.0)
    for kind in ("rigid", "flexible"):
        model = robot.drive_model(kind)
        x0, _, p = robot.boundary_states(kind, 13.0, 20.0)
        xdot = np.asarray(model.ode(x0, tau, *[p[k] for k in PARAM_KEYS])).ravel()
        assert np.max(np.abs(xdot)) < 1e-9
        T = np.asarray(model.tension(x0, tau, *[p[k] for k in PARAM_KEYS])).ravel()
        np.testing.assert_allclose(T, robot.static_tensions(robot.task.x0, 13.0), rtol=1e-10)


def test_flexible_tends_to_rigid_as_stiffness_grows(robot):
    """One torque profile; the flexible trajectory approaches the rigid one as K grows."""
    m_p = 13.0
    tau_h = robot.holding_torques(robot.task.x0, m_p)

    def profile(t, x):
        return tau_h * (1.0 + 0.1 * np.sin(2 * np.pi * 3 * t + np.arange(robot.n)))

    t_eval = np.linspace(0.0, 0.2, 21)
    x0r, _, p = robot.boundary_states("rigid", m_p)
    rigid = simulate(robot.drive_model("rigid"), x0r, profile, p, (0.0, 0.2), t_eval=t_eval, method="LSODA")
    assert rigid.success
    assert np.max(np.abs(rigid.x[:6, -1] - x0r[:6])) > 1e-3  # the profile really moves the platform
    errors = []
    for K in (20.0, 200.0, 2000.0):
        x0f, _, pf = robot.boundary_states("flexible", m_p, K)
        flex = simulate(robot.drive_model("flexible"), x0f, profile, pf, (0.0, 0.2), t_eval=t_eval, method="LSODA")
        assert flex.success
        errors.append(np.max(np.abs(flex.x[:6] - rigid.x[:6])))
    # the spring's deflection, hence the difference, falls like 1/K (measured: 5.0e-4, 5.4e-5, 5.1e-6 m);
    # the default tolerances (rtol 1e-8) give the rtol 1e-10 errors to 5 digits at a third of the time;
    # LSODA the same errors to 3 digits as the default Radau, in 1.5 s instead of 15 s (K = 2,000: 0.9 s, 8.6 s)
    assert errors[0] > 5 * errors[1] > 25 * errors[2], errors
    assert errors[2] < 2e-5


def test_jdot_term_matters_and_can_be_dropped(robot):
    """include_jdot=False (paper Eq. 7) changes the dynamics only through Jd Xd."""
    x0, _, p = robot.boundary_states("flexible", 13.0, 20.0)
    x = x0.copy()
    x[6:12] = [0.5, -0.4, 0.6, 0.3, -0.2, 0.4]
    tau = robot.holding_torques(robot.task.x0, 13.0)
    args = [p[k] for k in PARAM_KEYS]
    full = np.asarray(robot.drive_model("flexible").ode(x, tau, *args)).ravel()
    paper = np.asarray(robot.drive_model("flexible", include_jdot=False).ode(x, tau, *args)).ravel()
    assert np.max(np.abs(full - paper)) > 1e-4
    x[6:12] = 0.0  # at rest Jd Xd = 0: the two agree
    full = np.asarray(robot.drive_model("flexible").ode(x, tau, *args)).ravel()
    paper = np.asarray(robot.drive_model("flexible", include_jdot=False).ode(x, tau, *args)).ravel()
    np.testing.assert_allclose(full, paper, atol=1e-12)
