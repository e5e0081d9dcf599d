"""One compile per topology: the robot's numbers as runtime inputs (issue: compile once).

- The bridge's ``inertia`` and ``payload_offset`` inputs against numeric Pinocchio with
  random inertial parameters (crba, nonLinearEffects, gravity).
- The parametric drive models with a robot's ``theta`` against its specialised ones.
- The two bundled robots (one topology: six cables, the same 6-DOF chain) generate the
  same Hamiltonian C, byte for byte; the second solves with zero compiles, and its
  solution matches the one of a build specialised to it.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cable_robot.drives import theta_sizes

TOL = 1e-9


def _random_body(rng):
    m = rng.uniform(1.0, 10.0)
    c = rng.uniform(-0.05, 0.05, 3)
    A = rng.normal(size=(3, 3))
    Ic = A @ A.T * 0.01 + np.eye(3) * 0.01  # symmetric positive definite
    return m, c, Ic


def test_the_bridge_matches_numeric_pinocchio_at_random_inertial_parameters(robot):
    """D, C + G and G of the parametric bridge Function, with a random platform body and payload
    offset, against numeric Pinocchio on a model given the same body."""
    rng = np.random.default_rng(7)
    f = robot.parametric.pin_function
    pf_name = robot.config.payload_frame
    for trial in range(6):
        m, c, Ic = _random_body(rng)
        off = rng.uniform(-0.05, 0.05, 3)
        m_p = rng.uniform(0.0, 20.0)
        model = pin.buildModelFromUrdf(str(robot.config.urdf))
        jid = model.frames[model.getFrameId(pf_name)].parentJoint
        model.inertias[jid] = pin.Inertia(m, c, Ic) + pin.Inertia(m_p, off, np.zeros((3, 3)))
        data = model.createData()
        inertia = [m, *c, Ic[0, 0], Ic[0, 1], Ic[1, 1], Ic[0, 2], Ic[1, 2], Ic[2, 2]]
        for _ in range(4):
            X = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(1.2, 2.0), rng.uniform(-0.5, 0.5, 3)]
            Xd = rng.uniform(-1.0, 1.0, 6)
            out = f(q=X, v=Xd, m_p=m_p, inertia=inertia, payload_offset=off)
            M = np.array(pin.crba(model, data, X))
            D_ref = np.triu(M) + np.triu(M, 1).T
            nle = np.array(pin.nonLinearEffects(model, data, X, Xd))
            G = np.array(pin.computeGeneralizedGravity(model, data, X))
            assert np.max(np.abs(np.asarray(out["D"]) - D_ref)) < TOL, trial
            assert np.max(np.abs(np.asarray(out["nle"]).ravel() - nle)) < TOL, trial
            assert np.max(np.abs(np.asarray(out["G"]).ravel() - G)) < TOL, trial


def test_the_body_numbers_reproduce_the_specialised_model(robot):
    inertia = robot.parametric.inertia
    assert inertia.shape == (10,) and inertia[0] == pytest.approx(robot.structure.platform_mass)
    X, Xd = np.array(robot.task.x0), np.full(6, 0.3)
    a = robot.pin_function(q=X, v=Xd, m_p=13.0)
    b = robot.parametric.pin_function(q=X, v=Xd, m_p=13.0, inertia=inertia,
                                      payload_offset=robot.parametric.payload_offset)
    for k in ("D", "nle", "G", "frame_positions"):
        assert np.max(np.abs(np.asarray(a[k]) - np.asarray(b[k]))) < 1e-12, k


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_parametric_drive_models_equal_the_specialised_ones(which, kind, request):
    rob = request.getfixturevalue(which)
    th = rob.theta()
    assert th.size == sum(theta_sizes(rob.n).values())
    ms, mp = rob.drive_model(kind), rob.parametric_drive_model(kind)
    assert mp.n_theta == th.size and ms.n_theta == 0
    rng = np.random.default_rng(3)
    for _ in range(8):
        x = rng.normal(scale=0.05, size=ms.nx)
        x[:6] += np.array(rob.task.x0)
        args = (x, rng.uniform(0, 2, rob.n), rng.uniform(0, 20), rng.uniform(2, 50), -0.1, 1.2)
        for name in ("ode", "tension"):
            a = np.asarray(getattr(ms, name)(*args)).ravel()
            b = np.asarray(getattr(mp, name)(*args, th)).ravel()
            assert np.max(np.abs(a - b)) <= TOL * max(1.0, np.max(np.abs(a))), name
        for a, b in zip(ms.bounds(x, 1.0), mp.bounds(x, 1.0, th)):
            assert np.max(np.abs(np.asarray(a) - np.asarray(b))) < TOL
        assert float(ms.energy(*args[:1], *args[2:])) == pytest.approx(float(mp.energy(*args[:1], *args[2:], th)),
                                                                        rel=1e-12)


def test_robots_of_one_topology_share_the_generated_code(robot, wide_robot):
    from cable_robot.codegen.hamiltonian_c import generate_c
    from cable_robot.solvers.hamiltonian import build_hamiltonian

    names = []
    for rob in (robot, wide_robot):
        system = build_hamiltonian(rob.parametric_drive_model("rigid"))
        with tempfile.TemporaryDirectory() as d:
            names.append(generate_c([system.rhs, system.jac], "h", Path(d)).name)
    assert names[0] == names[1]  # the file name holds the code's sha256
    assert not np.allclose(robot.theta(), wide_robot.theta())  # different robots all the same


def test_the_second_robot_solves_with_no_compile_and_matches_a_specialised_build(robot, wide_robot, monkeypatch):
    """The wide robot after the default one: its TPBVP finds the compiled library of the
    default robot (no compiler runs), and the solution agrees with a solve on the VM of a
    model specialised to the wide robot (the robot without its parametric model)."""
    from cable_robot.codegen import compiler
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    TPBVPSolver(robot, "rigid")  # compiled (or found) for the default robot

    def no_build(*a, **k):
        raise AssertionError("a compile ran for a robot of a topology already compiled")

    monkeypatch.setattr(compiler, "_build", no_build)
    shared = TPBVPSolver(wide_robot, "rigid")
    assert shared.evaluator.backend == "c"
    res = shared.solve(13.0, None, "rest")
    monkeypatch.undo()
    specialised = dataclasses.replace(wide_robot, parametric=None, _models={})
    ref = TPBVPSolver(specialised, "rigid", TPBVPOptions(backend="vm")).solve(13.0, None, "rest")
    assert res.success and ref.success
    assert shared.system.layout.n_theta > 0 and ref.stats is not None
    # the two right-hand sides agree at the converged nodes
    sys_p, sys_s = shared.system, TPBVPSolver(specialised, "rigid", TPBVPOptions(backend="vm")).system
    y = np.vstack([res.x, res.psi])
    p_p = shared._params(wide_robot.boundary_states("rigid", 13.0)[2], 1.0, 0.0)
    p_s = sys_s.layout.pack(**{k: v for k, v in sys_p.layout.unpack(p_p).items() if k != "theta"})
    for j in range(0, y.shape[1], max(1, y.shape[1] // 10)):
        a = np.asarray(shared.evaluator._rhs(y[:, j], p_p)).ravel()
        b = np.asarray(sys_s.rhs(y[:, j], p_s)).ravel()
        assert np.max(np.abs(a - b)) <= TOL * max(1.0, np.max(np.abs(b)))
    # and so do the solutions, to the solver's tolerance
    assert np.interp(0.5, ref.t, ref.x[0]) == pytest.approx(np.interp(0.5, res.t, res.x[0]), abs=1e-6)
    assert res.cost == pytest.approx(ref.cost, rel=1e-6)


def test_solve_on_a_second_robot_says_it_compiled_nothing(robot, capsys, tmp_path, monkeypatch):
    from cable_robot.app.cli import main
    from cable_robot.config import bundled_robot_path
    from cable_robot.solvers.tpbvp import TPBVPSolver

    TPBVPSolver(robot, "rigid")  # the library of this topology exists
    monkeypatch.chdir(tmp_path)
    assert main(["solve", "--model", "rigid", "--payload", "13", "--no-rerun", "--robot",
                 str(bundled_robot_path("wide_robot"))]) == 0
    err = capsys.readouterr().err
    assert "hamiltonian_rigid_rest_minimized: no compile" in err and "compiling" not in err, err
