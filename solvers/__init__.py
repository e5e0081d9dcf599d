"""The solvers layer, on top of the model and the generated code.

- :mod:`cable_robot.solvers.simulate`: forward simulation of the state equations (solve_ivp).
- :mod:`cable_robot.solvers.hamiltonian`: the Hamiltonian (state + costate) systems, `rest` and `hold`.
- :mod:`cable_robot.solvers.barrier`: the relaxed, truncated log barrier on the cable tension slack.
- :mod:`cable_robot.solvers.evaluator`: mesh-wide evaluation (CasADi VM or generated C).
- :mod:`cable_robot.solvers.guesses`: the quintic guess, rigid-to-flexible seed, warm-start meshes.
- :mod:`cable_robot.solvers.bvp`: the BVP engine (native collocation solver, block LU and its C
  kernels, mesh control, work caps, the two back ends and their one outcome type).
- :mod:`cable_robot.solvers.tpbvp_options`: the indirect method's options.
- :mod:`cable_robot.solvers.tpbvp`: the indirect method and its homotopy, `rest` and `hold`.
- :mod:`cable_robot.solvers.tpbvp_outcome`: how a finished solve is judged (the certificate's checks).
- :mod:`cable_robot.solvers.tension_stages`: the tension-barrier stages of the indirect method.
- :mod:`cable_robot.solvers.continuation`: continuation in payload and stiffness.
- :mod:`cable_robot.solvers.dlcc`, :mod:`cable_robot.solvers.dlcc_result`: the payload searches for the DLCC
  (increment, bisect) and what they return.
- :mod:`cable_robot.solvers.direct`: the direct method (Hermite-Simpson collocation, IPOPT).
- :mod:`cable_robot.solvers.replay`: the one torque interpolant and the open-loop replay (Eq. 18).
- :mod:`cable_robot.solvers.verify`: inverse dynamics (pin.rnea) and open-loop replay of a path.
- :mod:`cable_robot.solvers.result`: the one trajectory result of both methods, with atomic save/load.
"""
