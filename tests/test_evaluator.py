"""Mesh evaluation of the Hamiltonian system: generated C vs CasADi VM vs NumPy reference.

docs/model.md section 4. :class:`cable_robot.solvers.evaluator.MeshEvaluator` evaluates ydot = F(y; p),
y = [x; psi], and dF/dy on every mesh node in one mapped call, either through the
CasADi virtual machine (``"vm"``) or through generated, compiled C (``"c"``). At seeded
random nodes of both drive models:

- C and VM agree to 1e-10 (relative, scaled by max(1, |value|)): same expression graph,
  different executor, so only roundoff separates them;
- the state part xdot equals the NumPy/Pinocchio reference state equation
  (:mod:`cable_robot.reference`, no CasADi) evaluated at the evaluator's own torque;
- the costate part equals -dH*/dx by central differences of a Hamiltonian built only
  from the reference: H*(x) = 1/2 x^T W x + 1/2 tau*^T R tau* + psi^T f(x, tau*(x)),
  tau*(x) = -R^-1 B(x)^T psi (bounds off), with B(x) = df/dtau obtained exactly from the
  affine dependence on tau, B[:, i] = f(x, e_i) - f(x, 0);
- dF/dy equals central differences of F;
- the (ny, ny, m) layout of ``fun_jac`` is what solve_bvp wants;
- without a compiler the ``"c"`` back end falls back to the VM with a RuntimeWarning,
  and :func:`cable_robot.codegen.compiler.find_compiler` says what to install.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cable_robot.codegen.compiler
import cable_robot.codegen.hamiltonian_c
from cable_robot.errors import CompilerNotFoundError
from cable_robot.reference import NumericReference
from cable_robot.solvers.evaluator import MeshEvaluator
from cable_robot.solvers.hamiltonian import build_hamiltonian

N_NODES = 24
N_FD_NODES = 4  # nodes checked by finite differences of the (slow, pure-Python) reference
PAYLOAD, STIFFNESS = 8.0, 20.0
EPS = np.finfo(float).eps


def _scaled_err(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    return float(np.max(np.abs(actual - expected) / np.maximum(1.0, np.abs(expected))))


def _have_compiler() -> bool:
    try:
        cable_robot.codegen.compiler.find_compiler("c")
    except CompilerNotFoundError:
        return False
    return True


@pytest.fixture(scope="module")
def reference(robot):
    return NumericReference(robot)


class Case:
    """One drive model: system, both evaluators, parameters and seeded random nodes."""

    def __init__(self, robot, kind: str):
        self.kind = kind
        # the parametric model (the robot's numbers in p), as the TPBVP solver builds it: its
        # compiled library is the one the solver uses
        self.system = build_hamiltonian(robot.parametric_drive_model(kind))
        self.theta = robot.theta()
        self.layout = self.system.layout
        self.nx, self.n, self.ny = self.layout.nx, self.layout.n, self.system.ny
        self.m = robot.kinematics.nx
        x0, xf, self.params = robot.boundary_states(kind, PAYLOAD, np.full(robot.n, STIFFNESS))
        rng = np.random.default_rng({"rigid": 101, "flexible": 202}[kind])
        self.W = rng.uniform(0.0, 2.0, self.nx)
        self.R = rng.uniform(0.5, 2.0, self.n)
        m, n, nx = self.m, self.n, self.nx
        y = np.empty((self.ny, N_NODES))
        for k in range(N_NODES):
            s = rng.uniform(0.0, 1.0)
            x = (1 - s) * x0 + s * xf
            x[:m] += rng.normal(0.0, 0.05, m)
            x[m:2 * m] = rng.uniform(-0.5, 0.5, m)
            psi = rng.normal(0.0, 1.0, nx)
            if kind == "flexible":
                x[2 * m:2 * m + n] += rng.normal(0.0, 0.02, n)
                x[2 * m + n:] = rng.uniform(-20.0, 20.0, n)
                psi[2 * m + n:] *= 2e-3  # tau = -psi_4 / (R j'), j' = 8e-4: O(1) N m
            else:
                psi[m:] *= 0.1  # tau = -R^-1 B^T psi with |B| ~ 4: O(1) N m
            y[:, k] = np.r_[x, psi]
        self.y = y
        self.vm = MeshEvaluator(self.system, "vm")
        if _have_compiler():
            with warnings.catch_warnings():
                warnings.simplefilter("error", RuntimeWarning)  # no silent fallback here
                self.c = MeshEvaluator(self.system, "c")
        else:
            self.c = None

    def p(self, *, bounds_on: float, smoothing: float = 0.0) -> np.ndarray:
        return self.layout.pack(**self.params, W=self.W, R=self.R, bounds_on=bounds_on,
                                smoothing=smoothing, theta=self.theta)

    def evaluators(self, p):
        evs = [self.vm] + ([self.c] if self.c is not None else [])
        return [ev.at(p) for ev in evs]

    def ode(self, ref):
        """The reference state equation f(x, tau) with this case's parameters."""
        mp = float(self.params["m_p"])
        if self.kind == "rigid":
            return lambda x, tau: ref.rigid_ode(x, tau, mp)
        P = self.params
        return lambda x, tau: ref.flexible_ode(x, tau, mp, P["K"], P["beta0"], P["q0"])


@pytest.fixture(scope="module", params=["rigid", "flexible"])
def case(request, robot):
    return Case(robot, request.param)


def _need_c(case):
    if case.c is None:
        pytest.skip("no C compiler available")
    assert case.c.backend == "c"


# ---- C vs VM ------------------------------------------------------------------------------
@pytest.mark.parametrize("bounds_on,smoothing", [(0.0, 0.0), (1.0, 0.0), (1.0, 0.05)])
def test_c_matches_vm(case, bounds_on, smoothing):
    _need_c(case)
    p = case.p(bounds_on=bounds_on, smoothing=smoothing)
    vm, c = case.evaluators(p)
    if bounds_on:  # the random nodes must exercise the clip, both ends
        ctrl = vm.control(case.y)
        tu = ctrl["tau_unconstrained"]
        assert np.any(tu > ctrl["upper"]) and np.any(tu < ctrl["lower"])
        assert np.any((tu < ctrl["upper"]) & (tu > ctrl["lower"]))
    f_vm, f_c = vm.fun(None, case.y), c.fun(None, case.y)
    assert f_c.shape == f_vm.shape == (case.ny, N_NODES)
    assert np.all(np.isfinite(f_vm))
    assert _scaled_err(f_c, f_vm) < 1e-10
    J_vm, J_c = vm.fun_jac(None, case.y), c.fun_jac(None, case.y)
    assert J_c.shape == J_vm.shape == (case.ny, case.ny, N_NODES)
    assert np.all(np.isfinite(J_vm))
    assert _scaled_err(J_c, J_vm) < 1e-10
    # the two differ somewhere from a different p: the C code really reads p
    p2 = case.p(bounds_on=bounds_on, smoothing=smoothing) * 1.0
    p2[case.layout.slices()["m_p"]] += 1.0
    assert _scaled_err(c.evaluator.fun(None, case.y, p2), f_vm) > 1e-6


def test_fun_jac_layout(case):
    """fun_jac(t, y)[:, :, k] is dF/dy at node k; fun(t, y)[:, k] is F at node k."""
    p = case.p(bounds_on=1.0)
    for ev in case.evaluators(p):
        F = ev.fun(None, case.y)
        A = ev.fun_jac(None, case.y)
        for k in (0, 7, N_NODES - 1):
            np.testing.assert_array_equal(F[:, k], np.asarray(case.system.rhs(case.y[:, k], p)).ravel())
            Jk = np.asarray(case.system.jac(case.y[:, k], p))
            assert Jk.shape == (case.ny, case.ny)
            assert not np.allclose(Jk, Jk.T)  # the check below can tell a transpose
            np.testing.assert_allclose(A[:, :, k], Jk, rtol=1e-12, atol=1e-12 * np.abs(Jk).max())
    assert case.vm.n_rhs_calls > 0 and case.vm.n_jac_calls > 0


# ---- vs the NumPy reference ----------------------------------------------------------------
def test_state_part_matches_reference(case, reference):
    f = case.ode(reference)
    p = case.p(bounds_on=1.0)
    for ev in case.evaluators(p):
        F = ev.fun(None, case.y)
        tau = ev.control(case.y)["tau"]
        assert tau.shape == (case.n, N_NODES)
        for k in range(N_NODES):
            expected = f(case.y[:case.nx, k], tau[:, k])
            assert _scaled_err(F[:case.nx, k], expected) < 1e-10, (ev.backend, k)


def _numeric_hamiltonian(case, f, psi):
    """H*(x) from the reference only (bounds off) and its term scale sum |terms|."""
    n, W, R = case.n, case.W, case.R

    def H(x):
        f0 = f(x, np.zeros(n))
        B = np.column_stack([f(x, e) - f0 for e in np.eye(n)])  # exact: f affine in tau
        tau = -(B.T @ psi) / R
        fx = f0 + B @ tau
        terms = np.r_[0.5 * W * x * x, 0.5 * R * tau * tau, psi * fx]
        return terms.sum(), np.abs(terms).sum()

    return H


def test_costate_part_matches_fd_of_reference_hamiltonian(case, reference):
    f = case.ode(reference)
    p = case.p(bounds_on=0.0)
    evs = case.evaluators(p)
    F = {ev.backend: ev.fun(None, case.y) for ev in evs}
    nx = case.nx
    rel_step = 1e-5
    for k in range(0, N_NODES, N_NODES // N_FD_NODES):
        x, psi = case.y[:nx, k], case.y[nx:, k]
        H = _numeric_hamiltonian(case, f, psi)
        H0, S = H(x)
        g = np.empty(nx)
        for j in range(nx):
            h = rel_step * max(1.0, abs(x[j]))
            e = np.zeros(nx)
            e[j] = h
            g[j] = -(H(x + e)[0] - H(x - e)[0]) / (2 * h)
        # Tolerance. Central differences with step h: truncation h^2 |H'''| / 6 and
        # roundoff ~ c eps S / h, with S = sum |terms of H| the scale at which H is
        # rounded and c ~ 10 for the accumulated error of the reference's linear solves
        # and the differences f(x, e_i) - f(x, 0). H varies with the states on scales of
        # 0.1-1 (m, rad, m/s, rad/s), so |H'''| <~ 1e2 S; with h = 1e-5: truncation
        # <~ 2e-9 S, roundoff ~ 2e-10 S. The bound 2e-8 S is ~10x both estimates (observed
        # <= 7e-10 S) and far below the terms of psidot themselves (e.g. the W x term alone
        # is ~1e-3 S, dropping it fails this test).
        tol = 2e-8 * S
        for backend, Fb in F.items():
            err = np.abs(Fb[nx:, k] - g)
            assert err.max() < tol, (backend, k, err.max(), tol, int(np.argmax(err)))


def test_jacobian_matches_fd_of_rhs(case):
    for bounds_on, smoothing in ((0.0, 0.0), (1.0, 0.05)):
        p = case.p(bounds_on=bounds_on, smoothing=smoothing)
        ev = case.evaluators(p)[-1]  # C if available, else VM
        A = ev.fun_jac(None, case.y)
        fd = np.empty_like(A)
        rel_step = 1e-6
        for j in range(case.ny):
            h = rel_step * np.maximum(1e-3, np.abs(case.y[j]))
            yp, ym = case.y.copy(), case.y.copy()
            yp[j] += h
            ym[j] -= h
            fd[:, j, :] = (ev.fun(None, yp) - ev.fun(None, ym)) / (2 * h)
        # Per node, scale by the largest Jacobian entry of that row: roundoff of the
        # difference ~ eps |F| / h with h >= 1e-9 (psi entries down to 1e-3), truncation
        # ~ h^2 |F'''|; 1e-5 of the row scale bounds both.
        scale = np.maximum(1.0, np.abs(A).max(axis=1, keepdims=True))
        err = np.abs(A - fd) / scale
        assert err.max() < 1e-5, (bounds_on, np.unravel_index(np.argmax(err), err.shape), err.max())


# ---- no compiler --------------------------------------------------------------------------
def test_c_backend_falls_back_to_vm_without_compiler(monkeypatch, case):
    def no_compiler(*args, **kwargs):
        raise CompilerNotFoundError("No c compiler found (tried gcc). Install one, e.g. `sudo apt install g++`.")

    monkeypatch.setattr(cable_robot.codegen.hamiltonian_c, "compile_functions", no_compiler)
    monkeypatch.setattr(cable_robot.codegen.hamiltonian_c, "_LIBRARIES", {})  # as in a new process
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        ev = MeshEvaluator(case.system, "c")
    assert ev.backend == "vm"
    p = case.p(bounds_on=1.0)
    ev = ev.at(p)
    (vm,) = case.evaluators(p)[:1]
    np.testing.assert_array_equal(ev.fun(None, case.y), vm.fun(None, case.y))
    np.testing.assert_array_equal(ev.fun_jac(None, case.y), vm.fun_jac(None, case.y))


def test_unknown_backend_rejected(case):
    with pytest.raises(ValueError, match="backend"):
        MeshEvaluator(case.system, "cuda")


@pytest.mark.parametrize("language,var", [("c++", "CXX"), ("c", "CC")])
def test_find_compiler_reports_what_to_install(monkeypatch, tmp_path, language, var):
    monkeypatch.setenv(var, "no-such-compiler-xyz")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(CompilerNotFoundError) as info:
        cable_robot.codegen.compiler.find_compiler(language)
    msg = str(info.value)
    assert "apt install" in msg
    assert "no-such-compiler-xyz" in msg
    # with a compiler on PATH under the requested name, it is found
    fake = tmp_path / "no-such-compiler-xyz"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    assert cable_robot.codegen.compiler.find_compiler(language) == str(fake)
