"""The toolchain (codegen/toolchain.py): compiler discovery and versions.

The cache location's precedence is tested in tests/test_compiler.py
(``cache_dir``), and the missing-compiler message in tests/test_evaluator.py
(``test_find_compiler_reports_what_to_install``)."""

import pytest

from cable_robot.codegen import toolchain
from cable_robot.errors import ParameterError


def test_a_language_other_than_c_or_cpp_is_a_parameter_error():
    with pytest.raises(ParameterError, match="language must be 'c' or 'c\\+\\+'"):
        toolchain.find_compiler("fortran")
    assert issubclass(ParameterError, ValueError)


def test_versions_of_the_build_inputs():
    assert toolchain.package_version("casadi")[0].isdigit()
    assert toolchain.package_version("no-such-distribution-xyz") == "absent"
    path, version = toolchain.current_compiler("c")
    assert path is None or (version and toolchain.compiler_version(path) == version)
