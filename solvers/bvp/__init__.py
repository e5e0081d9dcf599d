"""The boundary value problem engine of the indirect method (docs/solver.md).

Self-contained: it knows nothing of robots or optimal control, only y' = f(t, y) with
separated end conditions, solved by 4th-order collocation on an adaptive mesh.

- :mod:`.collocation`: the native solver (damped Newton, mesh passes) and its options;
- :mod:`.collocation_system`: the equations of one mesh, their Jacobian blocks;
- :mod:`.blocklu`: block elimination of the almost block diagonal Newton matrix;
- :mod:`.kernels`: its hand-written C kernels, compiled through the one compile function;
- :mod:`.mesh`: residual estimates, refinement and coarsening;
- :mod:`.budget`: the work caps (node evaluations) and the safety-net time limit;
- :mod:`.native`, :mod:`.scipy_backend`: the two back ends the TPBVP solver calls, both
  returning :class:`.outcome.BVPOutcome`.
"""
