"""Shared fixtures of the robot-model tests.

``CABLE_ROBOT_CACHE`` decides where the compiled Pinocchio bridge (about 40 s to build)
and the per-URDF CasADi models are cached (codegen/compiler.py). If it is not set, the
tests use a persistent directory (``$XDG_CACHE_HOME/cable_robot`` or
``~/.cache/cable_robot``) so that the bridge is compiled once, not once per session or
per temporary directory. A value that is already set is left alone.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

try:  # the package as installed: cable_robot.solvers / .codegen live in the checkout's solvers/, codegen/
    import cable_robot.app  # noqa: F401
    import cable_robot.codegen  # noqa: F401
    import cable_robot.solvers  # noqa: F401
except ModuleNotFoundError as exc:  # pragma: no cover - a setup error, reported in one line
    import importlib.util

    spec = importlib.util.find_spec("cable_robot")
    where = Path(spec.origin).resolve().parent if spec is not None and spec.origin else None
    if where is not None and (where.parent / "solvers").is_dir():  # the checkout's folder, first on sys.path
        why = (f"the checkout's {where} shadows the installed package ({exc}): `python -m pytest` puts the "
               "checkout first on sys.path")
    else:
        why = f"cable_robot is not installed ({exc})"
    pytest.exit(f"{why}. Run: pip install '.[test]' && python -P -m pytest (-P keeps the checkout off "
                "sys.path; plain `pytest` works too)", returncode=4)


def pytest_configure(config):
    """The test processes run under the allocator policy the command runs under
    (:mod:`cable_robot.app.allocator`): the same numbers, less time faulting in memory."""
    from cable_robot.app import allocator

    allocator.tune()


def _persistent_cache() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "cable_robot"


@pytest.fixture(scope="session", autouse=True)
def cable_robot_cache():
    """Default CABLE_ROBOT_CACHE to a persistent directory for the whole session."""
    preset = os.environ.get("CABLE_ROBOT_CACHE")
    if preset:
        yield Path(preset)
        return
    path = _persistent_cache()
    path.mkdir(parents=True, exist_ok=True)
    os.environ["CABLE_ROBOT_CACHE"] = str(path)
    try:
        yield path
    finally:
        os.environ.pop("CABLE_ROBOT_CACHE", None)


@pytest.fixture(scope="session")
def robot(cable_robot_cache):
    """The default robot (docs/model.md section 7)."""
    import cable_robot

    return cable_robot.load_robot()


@pytest.fixture(scope="session")
def wide_robot(cable_robot_cache):
    """The second bundled robot (wider base, smaller and thicker plate, larger pulleys)."""
    import cable_robot
    import cable_robot.config

    return cable_robot.load_robot(cable_robot.config.bundled_robot_path("wide_robot"))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root (the directory holding ``cable_robot/`` and ``urdf/``)."""
    return Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def small_study(robot):
    """The paper study cut down to the rigid model and coarse tolerances (about a minute).
    Its tests share one xdist group (:func:`pytest_collection_modifyitems`), so one worker
    computes it once per run."""
    from cable_robot.app.study.run import StudyConfig, run_study

    # 700k: the tension-feasible 8.65 kg K = 20 verification path takes about 560k node evaluations
    cfg = StudyConfig(stiffnesses=(), tol=0.25, intervals=24, max_evaluations=700_000, adaptive_limit=4.0,
                      min_evaluations=80_000)
    return run_study(robot, cfg)


#: Session fixtures that take a minute or more: under pytest-xdist (--dist loadgroup) the
#: tests that use one run on one worker, so the other workers never wait for it.
_HEAVY_FIXTURES = ("small_study",)

#: Test modules that need no robot and no compiled artefact of the shared cache. They run
#: first, while the background compile (:func:`_start_background_compile`) builds the bridge.
_ROBOT_FREE = ("test_atomic", "test_blocklu", "test_budget", "test_cluster", "test_collocation", "test_compiler",
               "test_errors", "test_figures", "test_guesses", "test_kernels", "test_result", "test_sweep_store",
               "test_layers", "test_command_support", "test_robot_spec", "test_toml_schema", "test_tpbvp_options",
               "test_artefacts", "test_tension_stages", "test_bvp_native", "test_bvp_scipy_backend", "test_files")

#: What the background compile builds: the block LU kernel, the bundled robot's bridge and
#: model, then every Hamiltonian library the suite uses, two at a time, the rigid ones (and
#: the rigid node function and replay step) first (the default robot's, then the point
#: mass's rigid one). A SIGTERM ends it
#: with every compiler it started (they run in sessions of their own).
_COMPILE_ALL = """
import signal, sys
signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so that the compilers it started are killed too
import cable_robot
from cable_robot.solvers.bvp.kernels import block_sweeps
from cable_robot.solvers.precompile import precompile
block_sweeps()
robot = cable_robot.load_robot()
precompile(robot, [(k, b) for k in ("rigid", "flexible") for b in ("rest", "hold")], jobs=2, direct=True,
           by_kind=True)  # rigid complete first: the small study, the suite's longest fixture, needs it
from cable_robot.config import bundled_robot_path
point_mass = cable_robot.load_robot(bundled_robot_path("point_mass_robot"))  # tests/test_cable_count.py
precompile(point_mass, [("rigid", "rest")], jobs=2, direct=True)
"""


def _start_background_compile(config) -> None:
    """From an empty cache, compile everything the suite needs in one child process while the
    first tests (:data:`_ROBOT_FREE`) run, instead of each worker waiting for the compile its
    next test needs. A test that needs an artefact still being built waits for its build lock
    (:func:`cable_robot.codegen.artefacts.build_lock`), so nothing is compiled twice; with a
    warm cache the child only finds everything cached. Started by one process only (xdist
    worker gw0, or the only process); ended with the session. ``CABLE_ROBOT_TEST_PRECOMPILE=0``
    turns it off."""
    worker = getattr(config, "workerinput", {}).get("workerid", "gw0")
    if worker != "gw0" or os.environ.get("CABLE_ROBOT_TEST_PRECOMPILE", "1") == "0":
        return
    env = dict(os.environ)
    env.setdefault("CABLE_ROBOT_CACHE", str(_persistent_cache()))
    Path(env["CABLE_ROBOT_CACHE"]).mkdir(parents=True, exist_ok=True)
    log = open(Path(env["CABLE_ROBOT_CACHE"]) / "test-precompile.log", "w")
    config._cable_robot_compile = subprocess.Popen([sys.executable, "-P", "-c", _COMPILE_ALL], env=env,
                                                   stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    log.close()


def _module(item) -> str:
    module = getattr(item, "module", None)
    return module.__name__.rpartition(".")[2] if module is not None else ""


def pytest_collection_modifyitems(config, items):
    for item in items:
        for name in _HEAVY_FIXTURES:
            if name in getattr(item, "fixturenames", ()):
                item.add_marker(pytest.mark.xdist_group(name))
                break
    items.sort(key=lambda item: _module(item) not in _ROBOT_FREE)  # stable
    if any(_module(item) not in _ROBOT_FREE for item in items):
        _start_background_compile(config)


def pytest_sessionfinish(session):
    proc = getattr(session.config, "_cable_robot_compile", None)
    if proc is not None and proc.poll() is None:  # a short run: stop the compile (its builds are atomic)
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.fixture(scope="session")
def point_mass_robot(cable_robot_cache):
    """The bundled 4-cable, 3-DOF point-mass robot (docs/robots.md)."""
    import cable_robot
    import cable_robot.config

    return cable_robot.load_robot(cable_robot.config.bundled_robot_path("point_mass_robot"))


@pytest.fixture(scope="session")
def eight_cable_robot(cable_robot_cache):
    """The bundled 8-cable, 6-DOF redundant robot (docs/robots.md)."""
    import cable_robot
    import cable_robot.config

    return cable_robot.load_robot(cable_robot.config.bundled_robot_path("eight_cable_robot"))
