"""Spring coordinates in the direct NLP of a stiff drive (docs/model.md §4.2).

The flexible state x = [X, Xd, beta', beta'd] carries the motor angle beta', which a stiff
spring ties to the drum angle beta(X) to within tau / K: at K = 10,000 N m/rad a spring
torque of 1 N m is a twist of 1e-4 rad. The NLP's constraint Jacobian then holds entries of
h K / j' (3e5 on a 25 ms interval), IPOPT must move X and beta' together to that
precision, and the default robot's DLCC at tf = 1 s took it 1,459 iterations (460 s; 500
iterations without a converged result before). In the spring coordinates of
:class:`cable_robot.drives.SpringCoordinates`, z = [X, Xd, sigma, nu] with the spring torque
sigma and its scaled rate nu (both N m), every term scales with omega = sqrt(K / j')
instead of omega^2, and as K grows the equations tend to the rigid model's quasi-static
spring sigma = tau + j' betadd. The same problem then took 36 iterations.

:class:`SpringNLP` holds what the NLP needs: the node function in z (compiled with its
derivatives, :func:`cable_robot.codegen.node_c.compiled_node_function` with ``spring=True``,
or CasADi's), the maps between x and z, and the costate transformation
psi_x = (dz/dx)^T psi_z of the defect multipliers.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np


@dataclasses.dataclass(frozen=True)
class SpringNLP:
    """The spring coordinates of one direct solve (module docstring).

    Attributes:
        node: ``(z, tau, m_p, K, beta0, q0[, theta]) -> (zdot, T, w)``.
        extra: The node's inputs after q0 (``[theta]`` for the compiled one, else none).
        to_x: ``(z, K, beta0, q0) -> x`` of the robot's own model.
        to_z: ``(x, K, beta0, q0) -> z``.
        dz_dx: ``(x, K, beta0, q0) -> dz/dx`` (nx x nx).
        motor_line: ``(w, pull_only) -> (upper, lower)`` [N m]: the torque bounds at the motor
            speeds w, the node function's third output.
    """

    node: ca.Function
    extra: list
    to_x: ca.Function
    to_z: ca.Function
    dz_dx: ca.Function
    motor_line: ca.Function

    def costates(self, x: np.ndarray, psi_z: np.ndarray, K, beta0, q0) -> np.ndarray:
        """psi_x = (dz/dx)^T psi_z at the model states x (nx, k), of the costates psi_z (nx, k)."""
        nx, k = x.shape
        J = np.asarray(self.dz_dx.map(k)(x, K, beta0, q0)).reshape(nx, k, nx)  # J[r, i, c]: dz_r/dx_c at x[:, i]
        return np.einsum("ric,ri->ci", J, psi_z)


def spring_nlp(robot, backend: str, progress=None) -> SpringNLP:
    """The :class:`SpringNLP` of ``robot``'s flexible model: its node function compiled
    (``backend="c"``, the parametric model's with this robot's ``theta``) or CasADi's (``"vm"``,
    or no compiler)."""
    model = robot.drive_model("flexible")
    sc = model.spring
    x, K, beta0, q0 = (ca.SX.sym(name, sc.to_z.size1_in(i)) for i, name in enumerate(("x", "K", "beta0", "q0")))
    dz_dx = ca.Function("spring_dz_dx", [x, K, beta0, q0], [ca.jacobian(sc.to_z(x, K, beta0, q0), x)],
                        ["x", "K", "beta0", "q0"], ["dz_dx"])
    node, extra = sc.ode_tension, []
    if backend == "c" and robot.parametric is not None:
        from ..codegen.node_c import compiled_node_function

        compiled = compiled_node_function(robot.parametric_drive_model("flexible"), spring=True,
                                          progress=progress or (lambda m: None))
        if compiled is not None:
            node, extra = compiled, [ca.DM(robot.theta())]
    return SpringNLP(node=node, extra=extra, to_x=sc.to_x, to_z=sc.to_z, dz_dx=dz_dx, motor_line=sc.motor_line)
