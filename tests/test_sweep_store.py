"""The sweep's table: written atomically per point, reread on resume, settings checked."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest

from cable_robot.app.sweep import store as sweep_store
from cable_robot.app.sweep.store import SCHEMA, PointStore, to_table
from cable_robot.app.sweep.worker import SweepSettings
from cable_robot.errors import ParameterError


def _rec(key: str, status: str = "ok", kg: float | None = 20.0) -> dict:
    return {"key": key, "robot": "r", "robot_id": "r-1", "robot_file": "/r.toml", "model": "rigid",
            "stiffness": None, "tf": 1.0, "boundary": "rest", "status": status, "indirect_kg": kg,
            "direct_kg": kg, "direct_N": 40, "attempt": 1, "settings": SweepSettings().fingerprint()}


def test_every_point_is_on_disk_after_add_and_comes_back(tmp_path):
    st = PointStore(tmp_path / "o", SweepSettings())
    st.add(_rec("a"))
    assert pq.read_table(tmp_path / "o" / "points.parquet").num_rows == 1
    st.add(_rec("b", "failed", None))
    t = pq.read_table(tmp_path / "o" / "points.parquet")
    assert t.schema.names == [n for n, _ in SCHEMA] and t.column("key").to_pylist() == ["a", "b"]
    assert t.column("indirect_kg").to_pylist() == [20.0, None] and t.column("finished_at").null_count == 0
    st.close()
    again = PointStore(tmp_path / "o", SweepSettings())
    assert again.done() == {"a", "b"} and again.done(retry_failed=True) == {"a"}
    assert not list((tmp_path / "o").glob(".*tmp"))  # no temporary file left behind


def test_other_settings_are_refused_with_the_difference(tmp_path):
    first = PointStore(tmp_path, SweepSettings(tol=0.1))
    first.add(_rec("a"))
    first.close()
    with pytest.raises(ParameterError) as exc:
        PointStore(tmp_path, SweepSettings(tol=0.5))
    assert "tol 0.1 there, 0.5 now" in str(exc.value) and "new --out" in str(exc.value)


def test_the_settings_are_written_with_the_first_point_not_before(tmp_path):
    """A sweep that stores nothing (its cluster was never reached) leaves no settings behind,
    so a rerun with other settings is not refused for points that do not exist."""
    PointStore(tmp_path, SweepSettings(tol=0.1)).close()
    assert not (tmp_path / "sweep.json").exists()
    st = PointStore(tmp_path, SweepSettings(tol=0.5))  # nothing stored: no conflict
    st.add(_rec("a"))
    st.close()
    assert '"tol": 0.5' in (tmp_path / "sweep.json").read_text()


@pytest.mark.parametrize("content", [b"not parquet at all", b"PAR1\x00\x00PAR1", b""])
def test_a_table_that_cannot_be_read_is_refused_in_one_line_and_kept(tmp_path, content):
    (tmp_path / "points.parquet").write_bytes(content)
    with pytest.raises(ParameterError) as exc:
        PointStore(tmp_path, SweepSettings())
    msg = str(exc.value)
    assert "\n" not in msg and "points.parquet is not a readable sweep table" in msg and "mv " in msg, msg
    assert (tmp_path / "points.parquet").read_bytes() == content  # nothing lost
    (tmp_path / "points.parquet").unlink()
    PointStore(tmp_path, SweepSettings()).close()  # the lock was released with the refusal


def test_a_table_of_another_kind_is_refused(tmp_path):
    import pyarrow as pa

    pq.write_table(pa.table({"x": [1, 2]}), tmp_path / "points.parquet")  # Parquet, but no sweep's
    with pytest.raises(ParameterError, match="not a readable sweep table"):
        PointStore(tmp_path, SweepSettings())


def test_a_settings_file_that_cannot_be_read_is_refused_beside_stored_points(tmp_path):
    st = PointStore(tmp_path, SweepSettings())
    st.add(_rec("a"))
    st.close()
    (tmp_path / "sweep.json").write_text("{truncated")
    with pytest.raises(ParameterError, match="sweep.json is not readable JSON"):
        PointStore(tmp_path, SweepSettings())


def test_a_failed_write_keeps_the_point_in_memory(tmp_path, monkeypatch):
    st = PointStore(tmp_path, SweepSettings())
    st.add(_rec("a"))

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    st.add(_rec("b"))
    assert "No space left" in st.write_error and st.done() == {"a", "b"}
    assert pq.read_table.__module__  # the old table is intact on disk
    monkeypatch.undo()
    assert pq.read_table(tmp_path / "points.parquet").num_rows == 1


def test_in_memory_store_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    st = PointStore(None, SweepSettings())
    st.add(_rec("a"))
    assert st.table().num_rows == 1 and not list(tmp_path.iterdir())


def test_the_schema_types_hold_nulls_and_numbers():
    t = to_table([_rec("a"), {"key": "b"}])
    assert t.num_rows == 2 and str(t.schema.field("stiffness").type) == "double"
    assert sweep_store.arrow_schema().names == t.schema.names


def test_a_record_off_the_schema_is_refused_and_not_kept(tmp_path):
    st = PointStore(tmp_path, SweepSettings())
    st.add(_rec("a"))
    with pytest.raises(Exception):
        st.add(dict(_rec("b"), indirect_kg="heavy"))
    assert st.done() == {"a"} and st.table().num_rows == 1  # the store still works
    assert st.table(keys=["a", "zzz"]).num_rows == 1 and st.table(keys=[]).num_rows == 0


def test_one_driver_per_output_directory(tmp_path):
    st = PointStore(tmp_path, SweepSettings())
    with pytest.raises(ParameterError, match="another sweep is writing"):
        PointStore(tmp_path, SweepSettings())
    st.close()
    PointStore(tmp_path, SweepSettings()).close()  # free again


def test_integer_and_float_settings_are_one_setting():
    assert SweepSettings(tol=1).fingerprint() == SweepSettings(tol=1.0).fingerprint()
