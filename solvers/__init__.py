"""Solvers on top of the robot model.

- :mod:`solvers.simulate`: forward simulation of the state equations (solve_ivp).
- :mod:`solvers.hamiltonian`: the Hamiltonian (state + costate) systems, `rest` and `hold`.
- :mod:`solvers.evaluator`: mesh-wide evaluation (CasADi VM or generated C).
- :mod:`solvers.tpbvp`: the indirect method, a TPBVP solved by solve_bvp, with continuation.
- :mod:`solvers.dlcc`: the payload searches for the DLCC (increment, bisect).
- :mod:`solvers.direct`: the direct method (Hermite-Simpson collocation, IPOPT).
- :mod:`solvers.verify`: inverse dynamics (pin.rnea) and open-loop replay of a path.
- :mod:`solvers.result`: result objects with atomic save/load.
"""
