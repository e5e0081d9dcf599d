"""Solvers on top of the robot model.

- :mod:`cable_robot.solvers.simulate`: forward simulation of the state equations (solve_ivp).
- :mod:`cable_robot.solvers.hamiltonian`: the Hamiltonian (state + costate) systems, `rest` and `hold`.
- :mod:`cable_robot.solvers.evaluator`: mesh-wide evaluation (CasADi VM or generated C).
- :mod:`cable_robot.solvers.tpbvp`: the indirect method, a TPBVP solved by solve_bvp, with continuation.
- :mod:`cable_robot.solvers.dlcc`: the payload searches for the DLCC (increment, bisect).
- :mod:`cable_robot.solvers.direct`: the direct method (Hermite-Simpson collocation, IPOPT).
- :mod:`cable_robot.solvers.verify`: inverse dynamics (pin.rnea) and open-loop replay of a path.
- :mod:`cable_robot.solvers.result`: result objects with atomic save/load.
"""
