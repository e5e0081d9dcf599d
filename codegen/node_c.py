"""Generated C for the direct method's node function and its first and second derivatives.

The direct NLP (:mod:`cable_robot.solvers.direct`, docs/solver.md "Direct method") calls the
drive model's state equation and tensions, ``(xdot, T) = f(x, tau, m_p, K, beta0, q0, theta)``,
at every node and midpoint of its grid. IPOPT needs, at every iteration, the Jacobian of
the constraints and the Hessian of the Lagrangian; CasADi builds both by AD through the
mapped calls. In the CasADi virtual machine that is most of a solve: on the bundled robot
(flexible, N = 40) the Hessian took 69 ms and the Jacobian 47 ms per iteration, against
1 ms for the constraints themselves.

:func:`node_functions` returns the four Functions CasADi's AD asks a compiled ``f`` for,
under the names its external-function loader looks up in the same library:

- ``f`` itself;
- ``jac_f``: the full Jacobian (the constraint Jacobian, and forward or reverse products);
- ``adj1_f``: one reverse (adjoint) product, the gradient of ``w' (xdot, T)``;
- ``jac_adj1_f``: its Jacobian, which holds the Hessian of ``w' (xdot, T)`` (the
  Lagrangian's second derivatives).

Only ``x``, ``tau``, ``m_p`` and ``beta0`` are differentiable inputs (CasADi's
``is_diff_in``): in the NLP they are decision variables or depend on them (``beta0`` on
the payload through the static tensions). ``K``, ``q0`` and ``theta`` are fixed numbers of
a solve; their derivative blocks are structurally zero, which keeps the second-derivative
code to about a quarter of its size (236k operations against 903k on the flexible model).
A caller that wants derivatives with respect to them (a
design optimisation, say) must use the model's own Functions instead.

Like the Hamiltonians (:mod:`.hamiltonian_c`), the code is the parametric model's
(``theta`` holds the robot's numbers), so robots of one topology share one library, and it
goes through the single compile function with its verified cache.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from .hamiltonian_c import compiled_library

#: The inputs of the node function that carry derivatives (the others are fixed numbers of a solve).
DIFFERENTIABLE = ("x", "z", "tau", "m_p", "beta0")


def node_name(model, spring: bool = False) -> str:
    """The node function's name: ``direct_node_<kind>``, ``_spring`` appended in spring coordinates."""
    return f"direct_node_{model.kind}" + ("_spring" if spring else "")


def node_functions(model, spring: bool = False) -> list[ca.Function]:
    """``[f, jac_f, adj1_f, jac_adj1_f]`` of the drive model's ``ode_tension`` (see the module docstring).

    Args:
        model: A :class:`cable_robot.drives.DriveModel` (the parametric one, for a library
            that serves every robot of its topology).
        spring: The flexible model in spring coordinates instead
            (:class:`cable_robot.drives.SpringCoordinates`, for a stiff drive).

    Returns:
        The node Function ``direct_node_<kind>[_spring]: (x or z, tau, m_p, K, beta0, q0[, theta]) ->
        (xdot or zdot, T)`` and the three derivative Functions, named as CasADi's loader expects.
    """
    f = model.spring.ode_tension if spring else model.ode_tension
    ins = f.sx_in()
    diff = [name in DIFFERENTIABLE for name in f.name_in()]
    F = ca.Function(node_name(model, spring), ins, f.call(ins), f.name_in(), f.name_out(),
                    {"is_diff_in": diff})
    adjoint = F.reverse(1)
    return [F, F.jacobian(), adjoint, adjoint.jacobian()]


def compiled_node_function(model, *, spring: bool = False, cache: Path | None = None,
                           progress=None) -> ca.Function | None:
    """The compiled node function of ``model`` (with its derivatives in the same library),
    or None (with a warning) when there is no compiler and no cached library; ``spring``:
    in spring coordinates (:func:`node_functions`).

    Loaded once per model, cache directory and process.

    Raises:
        BuildError: Compilation failed, or the rebuilt library does not load either.
    """
    # -O1 (default_flags(hot=False)): IPOPT's own linear algebra is more than half of a direct solve
    funcs = compiled_library(model, lambda: node_functions(model, spring), node_name(model, spring),
                             what="compiled direct node function", cache=cache, progress=progress, hot=False)
    return None if funcs is None else funcs[0]
