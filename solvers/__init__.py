"""Solvers on top of the robot model: forward simulation (:mod:`solvers.simulate`).

The indirect (TPBVP) and direct optimal-control solvers and the DLCC search build on
the same model Functions.
"""
