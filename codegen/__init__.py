"""Code generation and compilation: the Pinocchio-CasADi bridge and generated C.

See :mod:`cable_robot.codegen.compiler` (the single compile function and its cache) and
:mod:`cable_robot.codegen.dynamics` (D, C, G and anchor kinematics as CasADi Functions).
"""
