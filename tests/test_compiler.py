"""The one compile function and its cache (codegen/compiler.py), on a tiny C file."""

import ctypes

import pytest

from cable_robot.codegen.compiler import BuildSpec, cache_dir, compile_cached, find_compiler
from cable_robot.errors import BuildError, CompilerNotFoundError, ParameterError

SRC = "double twice(double x) { return 2.0 * x; }\n"


@pytest.fixture
def source(tmp_path):
    p = tmp_path / "twice.c"
    p.write_text(SRC)
    return p


def test_compiles_once_then_reuses_the_cached_artefact(tmp_path, source):
    said = []
    spec = BuildSpec(name="twice", sources=(source,))
    lib = compile_cached(spec, cache=tmp_path / "cache", progress=said.append)
    assert lib.is_file() and lib.name.startswith("twice-") and lib.suffix == ".so"
    assert ctypes.CDLL(str(lib)).twice  # loads
    f = ctypes.CDLL(str(lib)).twice
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    assert f(21.0) == 42.0
    assert len(said) == 2 and "compiling twice" in said[0]
    assert compile_cached(spec, cache=tmp_path / "cache", progress=said.append) == lib
    assert len(said) == 2  # no second compile
    assert not list((tmp_path / "cache").glob(".build-*"))  # no build directory left behind


def test_the_key_follows_the_source_and_the_flags(tmp_path, source):
    a = compile_cached(BuildSpec(name="twice", sources=(source,)), cache=tmp_path, progress=lambda m: None)
    b = compile_cached(BuildSpec(name="twice", sources=(source,), flags=("-O0",)), cache=tmp_path,
                       progress=lambda m: None)
    source.write_text(SRC.replace("2.0", "3.0"))
    c = compile_cached(BuildSpec(name="twice", sources=(source,)), cache=tmp_path, progress=lambda m: None)
    assert len({a, b, c}) == 3


def test_a_compile_error_is_a_build_error_with_the_compiler_output(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("this is not C\n")
    with pytest.raises(BuildError, match="Compiler output") as exc:
        compile_cached(BuildSpec(name="bad", sources=(bad,)), cache=tmp_path / "cache", progress=lambda m: None)
    assert "bad.c" in str(exc.value)
    assert not list((tmp_path / "cache").glob("bad-*"))  # nothing cached


def test_bad_specs_and_missing_compilers(tmp_path, source, monkeypatch):
    with pytest.raises(ParameterError, match="kind"):
        BuildSpec(name="x", sources=(source,), kind="static")
    with pytest.raises(ParameterError, match="language"):
        BuildSpec(name="x", sources=(source,), language="fortran")
    with pytest.raises(BuildError, match="does not exist"):
        BuildSpec(name="x", sources=(tmp_path / "none.c",))
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing on PATH
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(CompilerNotFoundError, match="compiler"):
        find_compiler("c")


def test_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("CABLE_ROBOT_CACHE", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c" and (tmp_path / "c").is_dir()
    monkeypatch.delenv("CABLE_ROBOT_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert cache_dir() == tmp_path / "x" / "cable_robot"
