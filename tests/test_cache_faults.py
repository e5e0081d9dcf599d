"""A cache that heals (codegen/artefacts.py, codegen/compiler.py, codegen/hamiltonian_c.py).

Each fault a user met is made on a private cache in a temporary directory (never on the
shared cache): truncated or garbage libraries, C files and bridges, read-only and
uncreatable caches, no compiler, an interrupted compile. Most tests use tiny CasADi
functions compiled in a second; the bridge tests copy the session's bridge and stand in
a fake compiler that copies it back, so a "rebuild" takes no minutes.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import casadi as ca
import pytest

from cable_robot.codegen import artefacts, children, compiler, hamiltonian_c, toolchain
from cable_robot.codegen.hamiltonian_c import compile_functions
from cable_robot.errors import BuildError, RobotDescriptionError


def _default_sigint() -> None:
    """In the child: SIGINT as a terminal delivers it. A shell starts background jobs with
    SIGINT ignored, and a child would inherit that (Python then installs no handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def tiny_functions():
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p")
    return [ca.Function("tiny_rhs", [x, p], [p * x]), ca.Function("tiny_jac", [x, p], [ca.jacobian(p * x, x)])]


def build_tiny(cache: Path):
    """Compile the tiny functions into ``cache``; return (library, C file)."""
    compile_functions(tiny_functions(), "tiny", cache=cache, progress=lambda m: None)
    (lib,) = cache.glob("tiny-*.so")
    (src,) = (cache / "generated").glob("tiny-*.c")
    return lib, src


CHILD = textwrap.dedent("""
    import sys
    from pathlib import Path
    import casadi as ca
    sys.path.insert(0, {tests!r})
    from test_cache_faults import tiny_functions
    from cable_robot.codegen.hamiltonian_c import compile_functions
    said = []
    rhs, jac = compile_functions(tiny_functions(), "tiny", cache=Path(sys.argv[1]), progress=said.append)
    assert float(rhs([1, 2], 3)[0]) == 3.0, rhs([1, 2], 3)
    print("compiled" if any("compiling" in m for m in said) else "reused")
""").format(tests=str(Path(__file__).resolve().parent))


def run_child_python(cache: Path, **kw) -> subprocess.CompletedProcess:
    """Load the tiny functions from ``cache`` in a separate process (a crash cannot take pytest down)."""
    return subprocess.run([sys.executable, "-P", "-c", CHILD, str(cache)], capture_output=True, text=True,
                          timeout=120, **kw)


def rerecord(path: Path) -> None:
    """Write a matching checksum record for a damaged artefact (keeping the compiler it names)."""
    rec = artefacts.read_record(path)
    artefacts.install(path, path, compiler=rec["compiler"], compiler_version=rec["compiler_version"])


def snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*")} | \
        {".": root.stat().st_mtime_ns}


def test_a_truncated_library_is_healed_and_never_loaded_unchecked(tmp_path):
    lib, _ = build_tiny(tmp_path)
    data = lib.read_bytes()
    lib.write_bytes(data[: len(data) // 3])  # a truncated ELF dlopen'ed would die with SIGBUS
    proc = run_child_python(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "compiled"
    lines = [ln for ln in proc.stderr.splitlines() if "corrupt" in ln]
    assert len(lines) == 1 and lib.name in lines[0] and "size" in lines[0] and "rebuilding" in lines[0]
    assert lib.read_bytes() != data[: len(data) // 3] and artefacts.verify(lib) is None
    assert len(list(tmp_path.glob(f"{lib.name}.corrupt-*"))) >= 1
    assert run_child_python(tmp_path).stdout.strip() == "reused"


def test_a_garbage_library_is_healed(tmp_path, capfd):
    lib, _ = build_tiny(tmp_path)
    lib.write_bytes(os.urandom(lib.stat().st_size))
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=lambda m: None)
    assert float(rhs([1, 2], 3)[1]) == 6.0
    err = capfd.readouterr().err
    assert "sha256 mismatch" in err and "moved to" in err


def test_a_library_that_fails_to_load_counts_as_corrupt(tmp_path):
    assert run_child_python(tmp_path).stdout.strip() == "compiled"  # (dlopen would reuse an in-process handle)
    (lib,) = tmp_path.glob("tiny-*.so")
    lib.write_bytes(b"\x7fELF not really a library")
    rerecord(lib)  # a matching checksum record: only the load can tell
    proc = run_child_python(tmp_path)
    assert proc.returncode == 0 and proc.stdout.strip() == "compiled", proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "corrupt" in ln]  # found by the test before the load
    assert len(lines) == 1 and "fails its test in a child process" in lines[0] and "rebuilding" in lines[0], lines


def _trapping_library(tmp_path: Path) -> bytes:
    """A shared library whose loading dies with SIGILL (the code of another CPU would)."""
    src = tmp_path / "trap.c"
    src.write_text("__attribute__((constructor)) static void boom(void) { __builtin_trap(); }\n")
    out = tmp_path / "trap.so"
    subprocess.run([toolchain.find_compiler("c"), "-shared", "-fPIC", str(src), "-o", str(out)], check=True)
    return out.read_bytes()


def test_a_library_that_kills_its_loader_is_tested_in_a_child_and_rebuilt(tmp_path):
    """Edges issue, case 8: a cached library whose code is garbage for this machine (SIGILL),
    with its checksum record forged to match. Every run died before; now the test in a child
    process names the signal, the library is moved aside and rebuilt, and the next run
    reuses the rebuilt one without testing it again (its stamp names its sha256)."""
    cache = tmp_path / "cache"
    assert run_child_python(cache).stdout.strip() == "compiled"
    (lib,) = cache.glob("tiny-*.so")
    lib.write_bytes(_trapping_library(tmp_path))
    rerecord(lib)  # the record matches the garbage: only running it can tell
    proc = run_child_python(cache)
    assert proc.returncode == 0 and proc.stdout.strip() == "compiled", proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "corrupt" in ln]
    assert len(lines) == 1 and "killed by SIGILL" in lines[0] and "moved to" in lines[0], proc.stderr
    assert [p.name for p in cache.glob(f"{lib.name}.corrupt-*") if not p.name.endswith(".json")]
    stamp = compiler.tested_stamp(lib)
    assert stamp.read_text().strip() == artefacts.read_record(lib)["sha256"]
    again = run_child_python(cache)
    assert again.stdout.strip() == "reused" and "corrupt" not in again.stderr


def test_a_library_that_computes_wrong_numbers_is_found_against_the_virtual_machine(tmp_path, capfd):
    """Not in the table: a library that loads and runs but gives other numbers (here the
    code of other functions under the same names), its record forged to match. Its test
    evaluates it against the CasADi Functions it should be, and it is rebuilt."""
    cache = tmp_path / "cache"
    lib, _ = build_tiny(cache)
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    wrong = [ca.Function("tiny_rhs", [x, p], [2 * p * x]), ca.Function("tiny_jac", [x, p], [ca.jacobian(p * x, x)])]
    other = tmp_path / "other"
    compile_functions(wrong, "tiny", cache=other, progress=lambda m: None)
    (bad,) = other.glob("tiny-*.so")
    lib.write_bytes(bad.read_bytes())
    rerecord(lib)
    compiler.tested_stamp(lib).unlink(missing_ok=True)
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=cache, progress=lambda m: None)
    assert float(rhs([1, 2], 3)[1]) == 6.0  # p x, not 2 p x
    err = capfd.readouterr().err
    assert "differs from the CasADi virtual machine" in err and "tiny_rhs output 0" in err and "moved to" in err, err


def test_an_artefact_is_tested_once_per_machine_before_it_is_loaded(tmp_path, monkeypatch):
    """Not in the table: an intact library without this machine's stamp (a cache shared with
    another machine) is tested in a child before it is returned, once."""
    src = tmp_path / "twice.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\n")
    spec = compiler.BuildSpec(name="twice", sources=(src,))
    tests = []

    def check(path):
        tests.append(path)
        return None

    lib = compiler.compile_cached(spec, cache=tmp_path / "c", progress=lambda m: None, check=check)
    assert len(tests) == 1  # the fresh build's own test, which stamps it
    assert compiler.compile_cached(spec, cache=tmp_path / "c", progress=lambda m: None, check=check) == lib
    assert len(tests) == 1
    monkeypatch.setattr(compiler, "machine_id", lambda: "another-machine")
    assert compiler.compile_cached(spec, cache=tmp_path / "c", progress=lambda m: None, check=check) == lib
    assert len(tests) == 2 and compiler.tested_stamp(lib).name.endswith(".tested-another-machine")
    failing = compiler.compile_cached(spec, cache=tmp_path / "c", progress=lambda m: None, check=check)
    assert failing == lib and len(tests) == 2


def test_a_rebuild_that_is_corrupt_too_is_a_build_error(tmp_path):
    src = tmp_path / "twice.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\n")
    with pytest.raises(BuildError, match="fails its load test.*broken"):
        compiler.compile_cached(compiler.BuildSpec(name="twice", sources=(src,)), cache=tmp_path / "c",
                                progress=lambda m: None, check=lambda p: "killed by SIGBUS")
    assert not list((tmp_path / "c").glob("twice-*"))


def test_a_truncated_generated_c_file_is_rewritten_and_not_compiled(tmp_path, capfd):
    lib, src = build_tiny(tmp_path)
    good = src.read_bytes()
    src.write_bytes(good[: len(good) // 2])
    said = []
    compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=said.append)
    assert not said  # the valid cached library is used, nothing is compiled
    assert src.read_bytes() == good
    err = capfd.readouterr().err
    assert "generated/" in err and "rewritten" in err
    assert list(tmp_path.glob("tiny-*.so")) == [lib]


def test_a_warm_start_finds_the_cached_c_without_generating_it(tmp_path, monkeypatch):
    """The index ``generated/<name>-<fingerprint>.source`` names the C of the serialised
    Functions, so a second load neither generates code (about 2 s for a Hamiltonian) nor
    compiles."""
    import cable_robot.codegen.hamiltonian_c as hc

    lib, src = build_tiny(tmp_path)
    (index,) = (tmp_path / "generated").glob("tiny-*.source")
    assert index.read_text().strip() == src.name

    def no_generation(*args):
        raise AssertionError("generated again")

    monkeypatch.setattr(hc, "_generate", no_generation)
    said = []
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=said.append)
    assert not said and float(rhs([1, 2], 3)[0]) == 3.0


@pytest.mark.parametrize("entry", ["missing", "foreign", "garbage"])
def test_an_index_naming_no_intact_c_file_regenerates_it(tmp_path, entry):
    """An index naming a missing file, another artefact's file, or garbage: the code is
    generated again (the C the library is compiled from is always the Functions' own) and
    the index rewritten."""
    lib, src = build_tiny(tmp_path)
    (index,) = (tmp_path / "generated").glob("tiny-*.source")
    foreign = tmp_path / "generated" / "other-0123456789abcdef.c"
    foreign.write_text("int x;\n")
    index.write_text({"missing": "tiny-0000000000000000.c", "foreign": foreign.name,
                      "garbage": "../../../etc/passwd"}[entry])
    said = []
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=said.append)
    assert not said and float(rhs([1, 2], 3)[0]) == 3.0  # the same C, so the cached library
    assert index.read_text().strip() == src.name


def test_other_functions_under_the_same_name_are_not_served_the_cached_code(tmp_path):
    """The fingerprint is of the expression graphs: a changed Function gets its own C and library."""
    build_tiny(tmp_path)
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    changed = [ca.Function("tiny_rhs", [x, p], [2 * p * x]), ca.Function("tiny_jac", [x, p], [ca.jacobian(2 * p * x, x)])]
    rhs, _ = compile_functions(changed, "tiny", cache=tmp_path, progress=lambda m: None)
    assert float(rhs([1, 2], 3)[0]) == 6.0
    assert len(list((tmp_path / "generated").glob("tiny-*.source"))) == 2
    assert len(list(tmp_path.glob("tiny-*.so"))) == 2


def _read_only(monkeypatch, cache: Path) -> None:
    """Make ``cache`` unwritable for this process, also for root (who writes through a chmod)."""
    import cable_robot.codegen.hamiltonian_c as hc

    real = artefacts.writable

    def writable(directory):
        return not Path(directory).resolve().is_relative_to(cache.resolve()) and real(directory)

    monkeypatch.setattr(artefacts, "writable", writable)
    monkeypatch.setattr(hc, "writable", writable)


def test_a_read_only_complete_cache_is_used_without_writes(tmp_path, monkeypatch, capfd):
    cache = tmp_path / "c"
    build_tiny(cache)
    before = snapshot(cache)
    subprocess.run(["chmod", "-R", "a-w", str(cache)], check=True)
    try:
        proc = run_child_python(cache)  # a fresh process: nothing memoised
        assert proc.returncode == 0 and proc.stdout.strip() == "reused" and proc.stderr == "", proc.stderr
        _read_only(monkeypatch, cache)
        compile_functions(tiny_functions(), "tiny", cache=cache, progress=lambda m: None)
        assert capfd.readouterr().err == ""
        assert snapshot(cache) == before
    finally:
        subprocess.run(["chmod", "-R", "u+w", str(cache)], check=True)


def test_a_read_only_cache_serves_a_library_of_another_compiler_that_passes_its_test(tmp_path, monkeypatch):
    """A stale library (built by another compiler version) in a cache this process cannot
    write is used as it is, once its test passes here: nothing is built elsewhere."""
    cache = tmp_path / "c"
    lib, _ = build_tiny(cache)
    rec = artefacts.read_record(lib)
    artefacts.install(lib, lib, compiler=rec["compiler"], compiler_version="gcc 0.0 (another machine)")
    compiler.tested_stamp(lib).unlink(missing_ok=True)  # not tested on this machine yet
    _read_only(monkeypatch, cache)

    def build(*args, **kwargs):
        raise AssertionError("built again, though the cached library passes its test")

    monkeypatch.setattr(compiler, "_build", build)
    (src,) = (cache / "generated").glob("tiny-*.c")
    spec = compiler.BuildSpec(name="tiny", sources=(src,), kind="shared", language="c",
                              flags=hamiltonian_c.default_flags())
    assert compiler.compile_cached(spec, cache=cache, progress=lambda m: None) == lib


def test_a_read_only_incomplete_cache_falls_back_to_a_temporary_cache(tmp_path, monkeypatch, capfd):
    cache = tmp_path / "ro"
    cache.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    _read_only(monkeypatch, cache)
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=cache, progress=lambda m: None)
    assert float(rhs([1, 2], 3)[0]) == 3.0
    fb = tmp_path / f"cable_robot-{os.getuid()}"
    warn = [ln for ln in capfd.readouterr().err.splitlines() if "not writable" in ln]
    assert len(warn) == 1 and str(fb) in warn[0]
    assert list(fb.glob("tiny-*.so")) and not list(cache.iterdir())
    compile_functions(tiny_functions(), "tiny", cache=cache, progress=lambda m: None)  # found there now
    assert "not writable" not in capfd.readouterr().err  # warned once per process


def test_an_uncreatable_cache_falls_back_with_one_warning(tmp_path, monkeypatch, capfd):
    (tmp_path / "file").write_text("not a directory")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "t"))
    (tmp_path / "t").mkdir()
    monkeypatch.setenv("CABLE_ROBOT_CACHE", str(tmp_path / "file" / "cache"))
    fb = compiler.cache_dir()
    assert fb == tmp_path / "t" / f"cable_robot-{os.getuid()}"
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot create the cache" in err[0] and str(fb) in err[0]
    compile_functions(tiny_functions(), "tiny", cache=tmp_path / "file" / "cache2", progress=lambda m: None)
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not writable" in err[0]
    assert list(fb.glob("tiny-*.so"))


def _no_compiler(monkeypatch, tmp_path):
    empty = tmp_path / "empty-bin"
    empty.mkdir(exist_ok=True)
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("CXX", raising=False)
    toolchain.compiler_version.cache_clear()


def test_no_compiler_is_needed_with_a_complete_cache(tmp_path, monkeypatch):
    lib, _ = build_tiny(tmp_path)
    _no_compiler(monkeypatch, tmp_path)
    rhs, _ = compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=lambda m: None)
    assert float(rhs([1, 2], 3)[0]) == 3.0
    lib.unlink()
    with pytest.raises(compiler.CompilerNotFoundError, match="Install a C/C\\+\\+ compiler.*is missing"):
        compile_functions(tiny_functions(), "tiny", cache=tmp_path, progress=lambda m: None)


def _slow_compiler(tmp_path: Path) -> tuple[Path, Path]:
    """A fake compiler that starts a long-lived child (like gcc's cc1) and waits for it."""
    pidfile = tmp_path / "cc1.pid"
    fake = tmp_path / "slowcc"
    fake.write_text(f"#!/bin/sh\nif [ \"$1\" = --version ]; then echo slowcc 1.0; exit 0; fi\n"
                    f"sleep 300 &\necho $! > {pidfile}\nwait\n")
    fake.chmod(0o755)
    return fake, pidfile


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_compile_leaves_no_child_process(tmp_path, sig):
    fake, pidfile = _slow_compiler(tmp_path)
    src = tmp_path / "twice.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\n")
    code = ("import sys; from pathlib import Path; from cable_robot.codegen.compiler import BuildSpec, compile_cached;"
            "compile_cached(BuildSpec(name='twice', sources=(Path(sys.argv[1]),)), cache=Path(sys.argv[2]))")
    proc = subprocess.Popen([sys.executable, "-P", "-c", code, str(src), str(tmp_path / "c")],
                            env={**os.environ, "CC": str(fake)}, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)
    deadline = time.monotonic() + 20
    while not (pidfile.exists() and pidfile.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(pidfile.read_text())
    assert not _gone(child)
    proc.send_signal(sig)  # Ctrl-C reaches only the foreground group: the compiler has its own session
    _, err = proc.communicate(timeout=20)
    assert proc.returncode != 0
    deadline = time.monotonic() + 5
    while not _gone(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(child), f"the compiler's child {child} is still running"
    assert not list((tmp_path / "c").glob(".build-*"))


def test_run_child_kills_the_group_on_keyboard_interrupt(tmp_path):
    pidfile = tmp_path / "pid"

    def interrupt(p):
        while not (pidfile.exists() and pidfile.read_text().strip()):
            time.sleep(0.02)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        children.run_child(["sh", "-c", f"sleep 300 & echo $! > {pidfile}; wait"], on_start=interrupt)
    pid = int(pidfile.read_text())
    deadline = time.monotonic() + 5
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(pid)


# --- the Pinocchio bridge and the per-URDF models (real robot) --------------------------------

@pytest.fixture(scope="module")
def session_bridge(cable_robot_cache):
    from cable_robot.codegen.dynamics import bridge_check, bridge_spec

    return compiler.compile_cached(bridge_spec(), cache=cable_robot_cache, check=bridge_check)


@pytest.fixture
def bridge_cache(tmp_path, session_bridge, monkeypatch):
    """A private cache holding a copy of the bridge, and a fake C++ compiler that 'rebuilds'
    it by copying the pristine copy (so healing takes a second, not two minutes)."""
    cache = tmp_path / "cache"
    cache.mkdir()
    for p in (session_bridge, artefacts.sidecar(session_bridge)):
        shutil.copy2(p, cache / p.name)
    pristine = tmp_path / "pristine"
    shutil.copy2(session_bridge, pristine)
    version = artefacts.read_record(session_bridge)["compiler_version"]
    fake = tmp_path / "fakecxx"
    fake.write_text("#!/bin/sh\n"
                    f"if [ \"$1\" = --version ]; then echo '{version}'; exit 0; fi\n"
                    "while [ $# -gt 0 ]; do if [ \"$1\" = -o ]; then out=$2; fi; shift; done\n"
                    f"cp {pristine} \"$out\"\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    toolchain.compiler_version.cache_clear()
    yield cache / session_bridge.name
    toolchain.compiler_version.cache_clear()


def _load(cache):
    import cable_robot

    return cable_robot.load_robot(cache=cache, progress=lambda m: None)


@pytest.mark.parametrize("fault", ["truncated", "garbage", "crashing"])
def test_a_broken_bridge_is_healed_and_not_blamed_on_the_urdf(bridge_cache, capfd, fault):
    exe = bridge_cache
    data = exe.read_bytes()
    if fault == "truncated":
        exe.write_bytes(data[: len(data) // 2])
    elif fault == "garbage":
        exe.write_bytes(os.urandom(4096))
        rerecord(exe)  # even with a matching record: it does not run
    else:
        exe.write_text("#!/bin/sh\nkill -SEGV $$\n")
        rerecord(exe)
    robot = _load(exe.parent)
    assert robot.structure.n_cables > 0
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "corrupt" in ln]
    assert len(lines) == 1 and exe.name in lines[0] and "rebuil" in lines[0], err
    assert "URDF" not in err and exe.read_bytes() == data


def test_a_truncated_model_is_healed(bridge_cache, capfd):
    _load(bridge_cache.parent)
    (model,) = (bridge_cache.parent / "models").glob("default_robot-*.casadi")
    model.write_bytes(model.read_bytes()[:1000])
    _load(bridge_cache.parent)
    err = capfd.readouterr().err
    assert "models/" in err and "corrupt" in err and "made anew" in err
    assert artefacts.verify(model) is None


def test_a_genuine_model_error_still_blames_the_urdf(bridge_cache):
    from cable_robot.codegen.dynamics import pinocchio_function
    from cable_robot.config import default_robot_path, robot_files

    urdf = robot_files(default_robot_path())[2]
    with pytest.raises(RobotDescriptionError, match="Pinocchio could not build a model.*no_such_frame"):
        pinocchio_function(urdf, "base", "no_such_frame", ["base"], cache=bridge_cache.parent,
                           progress=lambda m: None)


def test_no_compiler_is_needed_for_a_cached_bridge_and_model(bridge_cache, monkeypatch, tmp_path):
    _load(bridge_cache.parent)
    _no_compiler(monkeypatch, tmp_path)
    assert _load(bridge_cache.parent).structure.n_cables > 0
