"""TrajectoryResult: save/load round trip, atomic save, derived quantities (solvers/result.py)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import cable_robot.solvers.result as result_mod
from cable_robot.solvers.result import ARRAYS, SolveStatus, TrajectoryResult, load_result

NX, N, NT = 24, 6, 17


def make_result(seed: int = 0, **overrides) -> TrajectoryResult:
    """A result with small seeded random arrays of the right shapes."""
    rng = np.random.default_rng(seed)
    upper = rng.uniform(1.0, 3.0, (N, NT))
    fields = dict(
        model="flexible", payload=13.25, stiffness=20.0, boundary="rest",
        t=np.sort(rng.uniform(0.0, 1.0, NT)), x=rng.normal(size=(NX, NT)),
        psi=rng.normal(size=(NX, NT)) * 1e-3, tau=rng.uniform(-1.0, 2.5, (N, NT)),
        tau_mid=rng.uniform(-1.0, 2.5, (N, NT - 1)),
        upper=upper, lower=np.zeros((N, NT)), tension=rng.uniform(-5.0, 200.0, (N, NT)),
        cable_lengths=rng.uniform(1.0, 2.5, (N, NT)), motor_speed=rng.normal(size=(N, NT)) * 30,
        success=False, status=SolveStatus.ACCURACY_NOT_MET,
        message="accuracy 3.1e-05 > 1e-06 (Eq. 18)", accuracy=3.1e-05,
        max_residual=float(rng.uniform()) * 1e-4, cost=float(rng.uniform(1, 100)),
        stats={"newton_iterations": 17, "nodes": NT, "wall_time_s": 0.123456789,
               "continuation": [0.1, 0.01, 0.0], "backend": "c", "nested": {"a": None, "b": True}},
    )
    fields.update(overrides)
    return TrajectoryResult(**fields)


def assert_same(a: TrajectoryResult, b: TrajectoryResult) -> None:
    for k in ARRAYS:
        va, vb = getattr(a, k), getattr(b, k)
        assert va.dtype == vb.dtype and va.shape == vb.shape, k
        np.testing.assert_array_equal(va, vb, err_msg=k)
    for k in ("model", "payload", "stiffness", "boundary", "success", "message", "accuracy",
              "max_residual", "cost", "stats"):
        assert getattr(a, k) == getattr(b, k), k
        assert type(getattr(a, k)) is type(getattr(b, k)), k
    assert b.status is a.status


@pytest.mark.parametrize("status", list(SolveStatus))
def test_round_trip_is_exact(tmp_path, status):
    res = make_result(seed=status.value, status=status, success=status is SolveStatus.SUCCESS)
    path = res.save(tmp_path, stem="run")
    assert path == tmp_path / "run.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "run.npz"]
    for p in (path, tmp_path / "run.npz", tmp_path / "run"):  # .json, .npz, or the bare stem
        back = load_result(p)
        assert_same(res, back)
        assert isinstance(back.status, SolveStatus)
    meta = json.loads(path.read_text())
    assert meta["status"] == status.name
    # a failed solve's path numbers are the last iterate's: kept, but not where results are read
    path_numbers = meta if res.success else meta["last_iterate"]
    assert path_numbers["peak_torque_ratio"] == res.peak_torque_ratio
    assert path_numbers["min_tension_N"] == res.min_tension
    if not res.success:
        assert all(meta[k] is None for k in ("peak_torque_ratio", "min_tension_N", "cost", "max_residual"))
    assert meta["solve_time_s"] == res.stats["wall_time_s"]


def test_round_trip_rigid_without_stiffness(tmp_path):
    res = make_result(seed=3, model="rigid", stiffness=None, x=np.ones((12, NT)),
                      psi=np.zeros((12, NT)), boundary="hold", success=True,
                      status=SolveStatus.SUCCESS, message="ok")
    back = load_result(res.save(tmp_path / "sub" / "dir"))
    assert_same(res, back)
    assert back.stiffness is None


def test_round_trip_with_dotted_stem(tmp_path):
    """Stems such as 'rigid_13.5kg' (a payload in the name) must load the same files."""
    a = make_result(seed=1, payload=13.5)
    b = make_result(seed=2, payload=13.0)
    a.save(tmp_path, stem="rigid_13.5kg")
    b.save(tmp_path, stem="rigid_13")  # what Path('rigid_13.5kg').with_suffix(...) would hit
    assert_same(a, load_result(tmp_path / "rigid_13.5kg.json"))


def _dir_listing(path):
    return sorted(os.listdir(path))


@pytest.mark.parametrize("target", [
    "savez",
    "json",
])
def test_failed_save_leaves_previous_result_untouched(tmp_path, monkeypatch, target):
    good = make_result(seed=10)
    good.save(tmp_path)
    before = {name: (tmp_path / name).read_bytes() for name in _dir_listing(tmp_path)}
    assert sorted(before) == ["result.json", "result.npz"]

    new = make_result(seed=11, payload=99.0)

    class Boom(RuntimeError):
        pass

    if target == "savez":
        real = np.savez

        def broken_savez(f, **arrays):  # writes part of the archive, then dies
            real(f, **{k: arrays[k] for k in list(arrays)[:3]})
            raise Boom("disk full")

        monkeypatch.setattr(np, "savez", broken_savez)
    else:
        def broken_dumps(*args, **kwargs):
            raise Boom("not serialisable")

        monkeypatch.setattr(result_mod.json, "dumps", broken_dumps)

    with pytest.raises(Boom):
        new.save(tmp_path)
    monkeypatch.undo()
    # no temporary or partial file remains, and the previous result is byte-identical
    assert _dir_listing(tmp_path) == ["result.json", "result.npz"]
    after = {name: (tmp_path / name).read_bytes() for name in _dir_listing(tmp_path)}
    assert after == before, "a failed save modified the previously saved result"
    assert_same(good, load_result(tmp_path / "result.json"))


def test_failed_first_save_leaves_nothing(tmp_path, monkeypatch):
    def broken_savez(f, **arrays):
        f.write(b"PK\x03\x04 partial")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        make_result().save(tmp_path, stem="first")
    assert _dir_listing(tmp_path) == []


def test_load_requires_both_files(tmp_path):
    make_result().save(tmp_path)
    (tmp_path / "result.npz").unlink()
    with pytest.raises(FileNotFoundError):
        load_result(tmp_path / "result.json")


def test_peak_torque_ratio_and_min_tension():
    tau = np.array([[1.0, 2.0, -3.0], [0.5, 1.5, 0.0]])
    upper = np.array([[2.0, 2.5, 3.0], [0.4, 3.0, 1.0]])
    tension = np.array([[10.0, -0.25, 3.0], [7.0, 8.0, 9.0]])
    res = make_result(tau=tau, upper=upper, tension=tension, lower=np.zeros((2, 3)),
                      motor_speed=np.zeros((2, 3)), cable_lengths=np.ones((2, 3)), t=np.arange(3.0),
                      x=np.zeros((4, 3)), psi=np.zeros((4, 3)))
    # ratios: 0.5, 0.8, -1 / 1.25, 0.5, 0 -> peak 1.25 (cable 1 at t0, above its bound)
    assert res.peak_torque_ratio == pytest.approx(1.25, rel=0, abs=1e-15)
    assert isinstance(res.peak_torque_ratio, float)
    assert res.min_tension == -0.25
    assert isinstance(res.min_tension, float)
    s = res.summary()
    numbers = s if res.success else s["last_iterate"]
    assert numbers["peak_torque_ratio"] == pytest.approx(1.25) and numbers["min_tension_N"] == -0.25
    json.dumps(s)  # JSON-serialisable


def test_a_failed_result_saves_strict_json_and_loads_back(tmp_path):
    """A diverged solve has accuracy inf and no residual: JSON null on disk, inf / nan back."""
    res = make_result(accuracy=float("inf"), max_residual=float("nan"),
                      stats={"nodes": NT, "best": float("-inf")})
    path = res.save(tmp_path)
    text = path.read_text()
    assert "Infinity" not in text and "NaN" not in text
    meta = json.loads(text)
    assert meta["accuracy"] is None and meta["max_residual"] is None and meta["stats"]["best"] is None
    back = load_result(path)
    assert back.accuracy == float("inf") and np.isnan(back.max_residual) and back.cost == res.cost


def test_a_failed_results_arrays_are_saved_as_its_last_iterate(tmp_path):
    """A diverged solve's arrays (tensions of -3e12 N) are no path: the .npz names them
    ``last_iterate_*``, as the JSON keeps its numbers under ``last_iterate``; they load back."""
    from cable_robot.solvers.result import ARRAYS, LAST_ITERATE, SolveStatus

    res = make_result(success=False, status=SolveStatus.SINGULAR_JACOBIAN, accuracy=float("inf"))
    path = res.save(tmp_path, extra={"hint": "lengthen the move"})
    with np.load(tmp_path / "result.npz") as data:
        assert sorted(data.files) == sorted(LAST_ITERATE + k for k in ARRAYS)
    assert json.loads(path.read_text())["hint"] == "lengthen the move"
    back = load_result(path)
    assert not back.success and np.array_equal(back.tension, res.tension) and np.array_equal(back.t, res.t)
    ok = make_result(success=True, status=SolveStatus.SUCCESS, accuracy=1e-9)
    ok.save(tmp_path / "ok")
    with np.load(tmp_path / "ok" / "result.npz") as data:
        assert "tension" in data.files and not any(f.startswith(LAST_ITERATE) for f in data.files)


def test_a_pair_from_two_saves_is_refused(tmp_path):
    """The JSON names its arrays' sha256: an .npz of another save beside it is an error, not
    a result with another path's arrays."""
    from cable_robot.errors import ResultFileError

    a, b = make_result(seed=1), make_result(seed=2)
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    (tmp_path / "a" / "result.npz").write_bytes((tmp_path / "b" / "result.npz").read_bytes())
    with pytest.raises(ResultFileError, match="different saves") as exc:
        load_result(tmp_path / "a" / "result.json")
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize("status", list(SolveStatus))
def test_converged_means_a_path_that_only_a_check_refused(status):
    """A path refused by its accuracy, torque or tension check converged (a good seed); one that
    stopped at a cap, diverged or failed in IPOPT did not."""
    checks = {SolveStatus.SUCCESS, SolveStatus.ACCURACY_NOT_MET, SolveStatus.BOUNDS_VIOLATED,
              SolveStatus.TENSION_VIOLATED}
    assert make_result(status=status, success=status is SolveStatus.SUCCESS).converged is (status in checks)
