"""Code generation and compilation: the Pinocchio-CasADi bridge and generated C.

See :mod:`codegen.compiler` (the single compile function and its cache) and
:mod:`codegen.dynamics` (D, C, G and anchor kinematics as CasADi Functions).
"""
