"""The direct method's compiled node function and derivatives (codegen/node_c.py) against the
drive model's own Functions and CasADi's AD of them."""

import casadi as ca
import numpy as np
import pytest

from cable_robot.codegen.node_c import DIFFERENTIABLE, compiled_node_function, node_functions


def _point(robot, kind, rng):
    """A state near the start pose, torques, and the robot's parameters."""
    model = robot.parametric_drive_model(kind)
    x0, _, params = robot.boundary_states(kind, 13.0, np.full(robot.n, 20.0))
    x = np.asarray(x0, float)[:model.nx] + 0.01 * rng.standard_normal(model.nx)
    tau = robot.holding_torques(robot.task.x0, 13.0) + 0.1 * rng.standard_normal(robot.n)
    args = [x, tau, params["m_p"], params["K"], params["beta0"], params["q0"], robot.theta()]
    return model, [ca.DM(np.atleast_1d(np.asarray(a, float))) for a in args]


@pytest.mark.parametrize("kind, spring", [("rigid", False), ("flexible", False),
                                         pytest.param("flexible", True, marks=pytest.mark.slow)])
def test_values_jacobian_and_hessian_match_the_model(robot, kind, spring):
    """The compiled node function (in spring coordinates too, for a stiff drive; a compile of
    about 33 s, so marked slow) against the model's own SX Function."""
    rng = np.random.default_rng(3)
    model, args = _point(robot, kind, rng)
    if spring:  # the state in spring coordinates
        args[0] = model.spring.to_z(args[0], args[3], args[4], args[5], args[6])
    node = compiled_node_function(model, spring=spring)
    assert node is not None and node.is_a("External")
    ref = model.spring.ode_tension if spring else model.ode_tension
    for a, b in zip(node(*args), ref(*args)):
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    # the Jacobian and the Hessian of a weighted sum, both through CasADi's AD on MX calls:
    # of the external (its generated jac_ and jac_adj1_ code) and of the SX model
    sym = [ca.MX.sym(ref.name_in(i), ref.sparsity_in(i)) for i in range(ref.n_in())]
    z = ca.vertcat(*[s for s, name in zip(sym, ref.name_in()) if name in DIFFERENTIABLE])
    w = ca.DM(rng.standard_normal(sum(ref.numel_out(i) for i in range(ref.n_out()))))
    fns = []
    for f in (node, ref):
        out = ca.vertcat(*f.call(sym))
        lag = ca.dot(w, out)
        fns.append(ca.Function("d", sym, [ca.jacobian(out, z), ca.hessian(lag, z)[0]]))
    (Jc, Hc), (Jr, Hr) = fns[0](*args), fns[1](*args)
    Jc, Jr, Hc, Hr = (np.asarray(ca.densify(m)) for m in (Jc, Jr, Hc, Hr))
    assert np.allclose(Jc, Jr, rtol=1e-9, atol=1e-9 * np.max(np.abs(Jr)))
    assert np.allclose(Hc, Hr, rtol=1e-8, atol=1e-8 * np.max(np.abs(Hr)))
    assert np.max(np.abs(Hc - Hc.T)) <= 1e-8 * np.max(np.abs(Hc))


def test_derivatives_against_finite_differences(robot):
    """The compiled Jacobian against central differences of the compiled values (flexible)."""
    rng = np.random.default_rng(5)
    model, args = _point(robot, "flexible", rng)
    node = compiled_node_function(model)
    x = ca.MX.sym("x", model.nx)
    J = ca.Function("J", [x], [ca.jacobian(ca.vertcat(*node.call([x, *args[1:]])), x)])
    Jc = np.asarray(ca.densify(J(args[0])))
    x0 = np.asarray(args[0]).ravel()
    fd = np.zeros_like(Jc)
    for i in range(x0.size):
        h = 1e-6 * max(1.0, abs(x0[i]))
        e = np.zeros_like(x0)
        e[i] = h
        plus = np.concatenate([np.asarray(v).ravel() for v in node(x0 + e, *args[1:])])
        minus = np.concatenate([np.asarray(v).ravel() for v in node(x0 - e, *args[1:])])
        fd[:, i] = (plus - minus) / (2 * h)
    assert np.allclose(Jc, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(Jc)))


def test_only_the_decision_inputs_carry_derivatives(robot):
    """K, q0 and theta are fixed numbers of a solve: their derivative blocks are structurally zero."""
    F, J, A, H = node_functions(robot.parametric_drive_model("flexible"))
    assert [f.name() for f in (F, J, A, H)] == ["direct_node_flexible", "jac_direct_node_flexible",
                                                "adj1_direct_node_flexible", "jac_adj1_direct_node_flexible"]
    for name in F.name_in():
        nnz = sum(J.sparsity_out(k).nnz() for k in range(J.n_out()) if J.name_out(k).endswith(f"_{name}"))
        assert (nnz > 0) == (name in DIFFERENTIABLE), name
