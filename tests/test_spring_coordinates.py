"""The spring coordinates of a stiff drive's direct NLP (solvers/spring_coordinates.py, docs/model.md §4.2)."""

import numpy as np
import pytest

from cable_robot.solvers.spring_coordinates import spring_nlp


def test_costates_transform_so_that_the_hamiltonian_term_is_the_same(robot):
    """psi_x = (dz/dx)^T psi_z keeps psi^T (state rate) unchanged: psi_x . xdot = psi_z . zdot."""
    sp = spring_nlp(robot, "vm")
    assert sp.extra == [] and sp.node is robot.drive_model("flexible").spring.ode_tension
    m = robot.drive_model("flexible")
    K = np.full(robot.n, 200.0)
    x0, _, params = robot.boundary_states("flexible", 13.0, K)
    rng = np.random.default_rng(11)
    k = 5
    x = np.asarray(x0, float)[:, None] + 1e-3 * rng.standard_normal((m.nx, k))
    tau = robot.holding_torques(robot.task.x0, 13.0)
    psi_z = rng.standard_normal((m.nx, k))
    psi_x = sp.costates(x, psi_z, K, params["beta0"], params["q0"])
    for i in range(k):
        args = (tau, params["m_p"], K, params["beta0"], params["q0"])
        xdot = np.asarray(m.ode(x[:, i], *args)).ravel()
        z = np.asarray(sp.to_z(x[:, i], K, params["beta0"], params["q0"])).ravel()
        zdot = np.asarray(sp.node(z, *args)[0]).ravel()
        assert psi_x[:, i] @ xdot == pytest.approx(psi_z[:, i] @ zdot, rel=1e-9)
