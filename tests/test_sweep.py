"""The sweep driver: retries and failures (fast, in-process executor with a stand-in
point), and real sweeps: an interrupted one that resumes without recomputing, and one on
a Dask scheduler with two worker processes, one of them killed mid-sweep."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cable_robot.app.sweep import run as sweep_mod
from cable_robot.app.robot_spec import RobotSpec
from cable_robot.app.sweep.run import run_sweep, sweep
from cable_robot.app.sweep.points import grid
from cable_robot.app.sweep.worker import SweepSettings, point_fields

#: Cheap settings for real points (a rigid `hold` DLCC takes about 5 s with them).
CHEAP = ["--tol", "1", "--intervals", "16", "--max-evaluations", "200000"]
CHEAP_SETTINGS = SweepSettings(tol=1.0, intervals=16, max_evaluations=200_000)


def strict_loads(text: str):
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


# ------------------------------------------------------------------------- driver, in-process
def _points():
    return grid([RobotSpec.read()], (5.0, None), (1.0, 2.0), ("rest",))


def test_a_point_that_raises_twice_is_recorded_failed_and_the_sweep_goes_on(tmp_path, monkeypatch):
    calls: dict = {}

    def fake(point, settings, attempt=1):
        calls[point.key] = calls.get(point.key, 0) + 1
        if point.stiffness == 5.0 and point.tf == 2.0:
            raise RuntimeError("solver blew up")
        if point.stiffness == 5.0 and attempt == 1:
            raise OSError("worker lost its disk")  # the retry succeeds
        return point_fields(point) | {"status": "ok", "indirect_kg": 20.0, "direct_kg": 20.1,
                                      "settings": settings.fingerprint(), "attempt": attempt}, None

    monkeypatch.setattr(sweep_mod, "run_point", fake)
    said: list = []
    with cf.ThreadPoolExecutor(2) as ex:
        res = run_sweep(_points(), ex, out=tmp_path, say=said.append)
    rows = {r["key"]: r for r in res.table.to_pylist()}
    assert (res.total, res.computed, res.failed, res.skipped, res.interrupted) == (4, 4, 1, 0, False)
    bad = next(r for r in rows.values() if r["status"] == "failed")
    assert bad["model"] == "K=5" and bad["tf"] == 2.0 and bad["attempt"] == 2
    assert bad["error"] == "RuntimeError: solver blew up" and bad["indirect_kg"] is None
    retried = next(r for r in rows.values() if r["model"] == "K=5" and r["tf"] == 1.0)
    assert retried["status"] == "ok" and retried["attempt"] == 2
    assert sorted(calls.values()) == [1, 1, 2, 2]
    assert any("retrying" in s for s in said) and any("FAILED (attempt 2)" in s for s in said)
    # a rerun recomputes nothing, unless asked to retry the failed point
    with cf.ThreadPoolExecutor(2) as ex:
        again = run_sweep(_points(), ex, out=tmp_path, say=said.append)
        assert (again.computed, again.skipped) == (0, 4) and again.table.num_rows == 4
        retry = run_sweep(_points(), ex, out=tmp_path, retry_failed=True)
    assert (retry.computed, retry.skipped, retry.failed) == (1, 3, 1)
    assert strict_loads(json.dumps(retry.summary(), allow_nan=False))["points"] == 4


def test_stop_keeps_the_finished_points(tmp_path, monkeypatch):
    gate = threading.Event()

    def fake(point, settings, attempt=1):
        if point.stiffness is None:
            gate.wait(10)  # the rigid points hang until the sweep is stopped
        return point_fields(point) | {"status": "ok", "settings": settings.fingerprint()}, None

    monkeypatch.setattr(sweep_mod, "run_point", fake)
    store_file = tmp_path / "points.parquet"
    with cf.ThreadPoolExecutor(4) as ex:
        with pytest.warns(UserWarning, match="2 of 4 points not computed"):
            table = sweep(_points(), ex, out=tmp_path,
                          stop=lambda: store_file.is_file() and pq.read_table(store_file).num_rows == 2)
        gate.set()
    assert table.num_rows == 2 and set(table.column("model").to_pylist()) == {"K=5"}


def test_bad_arguments_are_parameter_errors(tmp_path):
    with pytest.raises(ValueError, match="SweepPoint"):
        run_sweep(["a point"], out=tmp_path)
    with pytest.raises(ValueError, match="SweepSettings"):
        run_sweep(_points(), settings={"tol": 1}, out=tmp_path)


# ------------------------------------------------------------------------- real sweeps
def _cli(*args) -> list[str]:
    return [sys.executable, "-P", "-m", "cable_robot.app.cli", "sweep", *args]


def test_an_interrupted_sweep_resumes_without_recomputing(tmp_path):
    """Ctrl-C after the first point: exit 130 with that point kept and no process left; the
    rerun computes only the other, then writes the table, the figures and a recording with
    both paths."""
    from test_faults import run_and_signal  # signals the process group, checks that it empties

    argv = ["sweep", "--stiffness", "rigid", "--tf", "1,1.5", "--boundary", "hold", "--workers", "1", *CHEAP,
            "--out", "s"]
    rc, out, err = run_and_signal(argv, "hold: indirect", tmp_path, delay=0.0)
    assert rc == 130 and "Traceback" not in err, err
    assert "interrupted" in err and "rerun the same command" in err
    first = pq.read_table(tmp_path / "s" / "points.parquet").to_pylist()
    assert len(first) == 1 and first[0]["status"] == "ok" and "rigid" in out
    # the rerun with --tries: the worker's tries reach the driver's stderr, named by robot and duration
    r = subprocess.run([*_cli(*argv[1:]), "--json", "--tries"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    summary = strict_loads(r.stdout)
    assert (summary["points"], summary["skipped"], summary["computed"]) == (2, 1, 1)
    assert "1 of 2 points already done" in r.stderr
    other = "1.5" if first[0]["tf"] == 1.0 else "1"
    assert re.search(rf"\[default_robot tf={re.escape(other)}s\] \[dlcc rigid hold\] try 1: m_p = ", r.stderr), r.stderr
    assert "[dlcc rigid hold] try" not in err  # without --tries, the workers' lines are not printed
    rows = {x["key"]: x for x in pq.read_table(tmp_path / "s" / "points.parquet").to_pylist()}
    assert len(rows) == 2 and rows[first[0]["key"]] == first[0]  # not recomputed: the same row, same time
    assert all(x["indirect_kg"] > 15 and x["direct_kg"] >= x["indirect_kg"] for x in rows.values())
    figs = sorted(f.name for f in (tmp_path / "s" / "figures").iterdir())
    assert figs == ["capacity_default_robot.png", "dlcc_vs_stiffness_default_robot.png",
                    "dlcc_vs_tf_default_robot.png"]
    from cable_robot.app.recording import read_recording

    entities = read_recording(tmp_path / "s" / "sweep.rrd")
    for tf in ("tf1", "tf1_5"):
        assert f"/sweep/default_robot/hold/rigid/{tf}/platform" in entities, sorted(entities)[:20]


def _start(cmd, cwd, log):
    return subprocess.Popen(cmd, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def test_a_sweep_on_a_dask_cluster_survives_a_killed_worker(tmp_path, robot):
    """`dask scheduler` and two `dask worker` processes; one worker is killed while it runs a
    point; the scheduler retries that point on the other; every point is stored exactly once.
    The paper study then runs one job on the same cluster."""
    from distributed import Client

    dask_bin = Path(sys.executable).with_name("dask")
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = [_start([str(dask_bin), "scheduler", "--scheduler-file", str(sched_file), "--port", "0",
                     "--dashboard-address", ":0"], tmp_path, log)]
    try:
        for _ in range(300):
            if sched_file.is_file() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs += [_start([str(dask_bin), "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                          "--no-nanny", "--name", f"w{i}"], tmp_path, log) for i in range(2)]
        client = Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)  # worker address -> pid
        out = tmp_path / "s"
        sweep_cmd = subprocess.Popen(_cli("--stiffness", "rigid", "--tf", "1,1.5,2", "--boundary", "hold",
                                          *CHEAP, "--scheduler", address, "--out", str(out), "--json",
                                          "--no-figures", "--no-rerun"),
                                     cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        killed = None
        deadline = time.monotonic() + 240
        while killed is None and time.monotonic() < deadline:  # a worker busy with a point, after one is done
            done = out / "points.parquet"
            busy = [w for w, keys in client.processing().items() if keys]
            if done.is_file() and busy:
                victim = next(p for p in procs[1:] if p.pid == pids[busy[0]])
                victim.kill()
                killed = busy[0]
            time.sleep(0.2)
        assert killed is not None, "no worker was busy after the first point"
        stdout, stderr = sweep_cmd.communicate(timeout=300)
        assert sweep_cmd.returncode == 0, stderr
        keys = pq.read_table(out / "points.parquet").column("key").to_pylist()
        assert len(keys) == 3 and len(set(keys)) == 3
        summary = strict_loads(stdout)
        assert summary["computed"] == 3 and summary["failed"] == 0
        assert {r["status"] for r in summary["rows"]} == {"ok"}
        # the study's jobs run on the same cluster (the survivor)
        from cable_robot.app.study.run import StudyConfig, run_study

        cfg = StudyConfig(stiffnesses=(), boundaries=("hold",), verify=False, tol=1.0, intervals=16,
                          max_evaluations=200_000)
        st = run_study(robot, cfg, executor=address)
        assert st.rows[0].indirect.success and st.rows[0].direct.dlcc >= st.rows[0].indirect.dlcc
        client.close()
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


@pytest.mark.parametrize("args, words", [
    (["--stiffness", "5,-2"], ("--stiffness", "'-2'", "> 0")),
    (["--tf", "1,zero"], ("--tf", "'zero'")),
    (["--boundary", "rest,held"], ("boundary", "'held'")),
    (["--robot", "nope.toml"], ("nope.toml", "does not exist")),
    (["--workers", "0"], ("--workers", "'0'")),
    (["--out", "afile"], ("--out", "existing file")),
])
def test_sweep_misuse_is_one_line_and_status_2(args, words, tmp_path, monkeypatch, capsys):
    from cable_robot.app.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    assert main(["sweep", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "sweep").exists()  # nothing started, nothing written


def test_a_progress_line_outside_a_dask_worker_is_dropped():
    """The workers' progress sink (sweep.worker.publisher) never fails a point: outside a Dask
    worker (a thread pool, this test) it drops the line."""
    from cable_robot.app.sweep.worker import publisher

    assert publisher("[x] ")("  [dlcc rigid rest] try 1: m_p = 13 kg feasible") is None
