"""The toolchain (codegen/toolchain.py): compiler discovery and versions.

The cache location's precedence is tested in tests/test_compiler.py
(``cache_dir``), and the missing-compiler message in tests/test_evaluator.py
(``test_find_compiler_reports_what_to_install``)."""

import pytest

from cable_robot.codegen import compiler, toolchain
from cable_robot.errors import ParameterError


def test_compiler_re_exports_the_toolchain():
    assert compiler.find_compiler is toolchain.find_compiler and compiler.cache_dir is toolchain.cache_dir
    assert compiler._compiler_version is toolchain._compiler_version  # one memo, one cache_clear


def test_a_language_other_than_c_or_cpp_is_a_parameter_error():
    with pytest.raises(ParameterError, match="language must be 'c' or 'c\\+\\+'"):
        toolchain.find_compiler("fortran")
    assert issubclass(ParameterError, ValueError)


def test_versions_of_the_build_inputs():
    assert toolchain._package_version("casadi")[0].isdigit()
    assert toolchain._package_version("no-such-distribution-xyz") == "absent"
    path, version = toolchain._current_compiler("c")
    assert path is None or (version and toolchain._compiler_version(path) == version)
