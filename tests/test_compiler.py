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


def test_the_sidecar_records_hash_size_compiler_and_inputs(tmp_path, source):
    import hashlib
    import json

    lib = compile_cached(BuildSpec(name="twice", sources=(source,)), cache=tmp_path, progress=lambda m: None)
    rec = json.loads(lib.with_name(lib.name + ".json").read_text())
    assert rec["sha256"] == hashlib.sha256(lib.read_bytes()).hexdigest() and rec["size"] == lib.stat().st_size
    assert rec["compiler"] == find_compiler("c") and rec["compiler_version"]
    assert rec["inputs"]["sources"] == [str(source)] and "casadi" in rec["inputs"]


def test_the_key_does_not_need_the_compiler_but_a_new_compiler_version_rebuilds(tmp_path, source, monkeypatch):
    from cable_robot.codegen import artefacts, compiler

    spec = BuildSpec(name="twice", sources=(source,))
    assert compiler._cache_key(spec) == compiler._cache_key(spec, "/no/such/compiler")
    lib = compile_cached(spec, cache=tmp_path, progress=lambda m: None)
    rec = artefacts.read_record(lib)
    artefacts.install(lib, lib, compiler=rec["compiler"], compiler_version="gcc 1.0")  # built by another version
    said = []
    assert compile_cached(spec, cache=tmp_path, progress=said.append) == lib
    assert "rebuilding" in said[0] and artefacts.read_record(lib)["compiler_version"] == rec["compiler_version"]


def test_an_artefact_of_the_previous_layout_is_adopted_not_rebuilt(tmp_path, source):
    import hashlib
    import json
    import shutil
    import sys

    from cable_robot.codegen import compiler, toolchain

    spec = BuildSpec(name="twice", sources=(source,))
    lib = compile_cached(spec, cache=tmp_path / "a", progress=lambda m: None)
    version = toolchain.compiler_version(find_compiler("c"))
    h = hashlib.sha256(source.read_bytes())
    h.update(json.dumps({**compiler._key_inputs(spec), "compiler": version, "python": sys.version_info[:2]},
                        sort_keys=True).encode())
    (tmp_path / "b").mkdir()
    shutil.copy2(lib, tmp_path / "b" / f"twice-{h.hexdigest()[:16]}.so")  # the old name, no sidecar
    said = []
    new = compile_cached(spec, cache=tmp_path / "b", progress=said.append)
    assert new.name == lib.name and len(said) == 1 and "reusing" in said[0]


def test_two_processes_on_an_empty_cache_compile_once(tmp_path, source):
    """The artefact's build lock: the second process waits for the first, then uses its build.
    The compiler is a wrapper that logs each call and takes a second."""
    import os
    import subprocess
    import sys

    log = tmp_path / "calls.log"
    wrapper = tmp_path / "slowcc"
    wrapper.write_text(f"#!/bin/sh\ncase \"$1\" in --version) exec {find_compiler('c')} --version;; esac\n"
                       f"echo \"$$\" >> {log}\nsleep 1\nexec {find_compiler('c')} \"$@\"\n")
    wrapper.chmod(0o755)
    code = ("import sys; from pathlib import Path; from cable_robot.codegen.compiler import BuildSpec, compile_cached;"
            f"p = compile_cached(BuildSpec(name='twice', sources=(Path({str(source)!r}),), language='c'), "
            f"cache=Path({str(tmp_path / 'cache')!r}), progress=lambda m: print(m, file=sys.stderr)); print(p)")
    env = dict(os.environ, CC=str(wrapper))
    procs = [subprocess.Popen([sys.executable, "-P", "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert outs[0][0] == outs[1][0] and outs[0][0].strip().endswith(".so")
    assert len(log.read_text().split()) == 1  # one compile
    err = outs[0][1] + outs[1][1]
    assert err.count("compiling twice with") == 1 and "another process is compiling" in err, err


def test_a_rebuild_says_how_long_the_last_build_took(tmp_path, source):
    said = []
    spec = BuildSpec(name="twice", sources=(source,))
    lib = compile_cached(spec, cache=tmp_path / "cache", progress=said.append)
    import json

    rec = json.loads(lib.with_name(lib.name + ".json").read_text())
    assert rec["build_seconds"] > 0
    source.write_text(SRC + "double thrice(double x) { return 3.0 * x; }\n")  # another key, same name
    compile_cached(spec, cache=tmp_path / "cache", progress=said.append)
    assert "it took" in said[-2] and "s last time" in said[-2], said


def _two_sources(tmp_path, second: str):
    (tmp_path / "scale.h").write_text("#define SCALE 2.0\n")
    a = tmp_path / "twice.c"
    a.write_text('#include "scale.h"\ndouble half(double x);\ndouble twice(double x) { return SCALE * x; }\n'
                 "double quarter_of_twice(double x) { return half(half(twice(x))); }\n")
    b = tmp_path / "half.c"
    b.write_text(second)
    return BuildSpec(name="two", sources=(a, b), headers=(tmp_path / "scale.h",))


def test_several_sources_compile_in_parallel_and_link_into_one_artefact(tmp_path, monkeypatch):
    from cable_robot.codegen import compiler

    spec = _two_sources(tmp_path, "double half(double x) { return 0.5 * x; }\n")
    running, peak, real = [0], [0], compiler.run_child

    def counting(args, **kwargs):
        running[0] += 1
        peak[0] = max(peak[0], running[0])
        try:
            import time
            time.sleep(0.2)  # long enough for the other compile to start beside it
            return real(args, **kwargs)
        finally:
            running[0] -= 1

    monkeypatch.setattr(compiler, "run_child", counting)
    said: list[str] = []
    lib = compile_cached(spec, cache=tmp_path / "cache", progress=said.append)
    assert peak[0] == 2 and "2 sources in parallel" in said[0]
    f = ctypes.CDLL(str(lib)).quarter_of_twice
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    assert f(8.0) == 4.0
    assert not list((tmp_path / "cache").glob(".build-*"))
    # the header is part of the key: editing it makes a new artefact
    (tmp_path / "scale.h").write_text("#define SCALE 4.0\n")
    assert compile_cached(spec, cache=tmp_path / "cache", progress=lambda m: None) != lib


def test_a_failing_source_of_several_is_a_build_error_with_its_output(tmp_path):
    spec = _two_sources(tmp_path, "double half(double x) { return 0.5 * undeclared; }\n")
    with pytest.raises(BuildError, match="undeclared"):
        compile_cached(spec, cache=tmp_path / "cache", progress=lambda m: None)
    assert not list((tmp_path / "cache").glob("two-*"))
