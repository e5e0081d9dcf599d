"""Where a sweep's points go: ``OUT/points.parquet``, one row per point, rewritten per point.

The table is small (a row per DLCC, each of which takes seconds to minutes), so after
every finished point the whole table is written to a temporary file and renamed over
``points.parquet``: a reader, or a rerun after a crash or Ctrl-C, always finds a complete
table with every point finished so far. The point's path at its DLCC is saved first, to
``OUT/paths/<point>.npz/.json`` (:meth:`cable_robot.solvers.result.TrajectoryResult.save`),
so a row never names a missing path. ``OUT/sweep.json`` records the settings the points
were computed with; a rerun with other settings is refused rather than mixing the two.
One driver at a time writes into ``OUT`` (an ``flock`` on ``OUT/.sweep.lock``).
"""

from __future__ import annotations

import dataclasses
import datetime
import fcntl
import json
import os
from pathlib import Path

from ...atomic import atomic_path, write_json_atomic
from ...errors import ParameterError

#: Columns of the table: (name, arrow type name). The study table's fields plus the point.
SCHEMA = (
    ("key", "string"), ("robot", "string"), ("robot_id", "string"), ("robot_file", "string"),
    ("model", "string"), ("stiffness", "float64"), ("tf", "float64"), ("boundary", "string"),
    ("status", "string"), ("error", "string"),
    ("indirect_kg", "float64"), ("indirect_upper_kg", "float64"), ("indirect_status", "string"),
    ("indirect_message", "string"), ("indirect_tries", "int64"), ("indirect_nodes", "int64"),
    ("indirect_epsilon", "float64"), ("indirect_accuracy", "float64"), ("indirect_min_tension_N", "float64"),
    ("indirect_peak_torque_ratio", "float64"), ("indirect_wall_s", "float64"),
    ("direct_kg", "float64"), ("direct_status", "string"), ("direct_N", "int64"),
    ("direct_last_change", "float64"), ("direct_min_tension_N", "float64"), ("direct_wall_s", "float64"),
    ("relative_difference", "float64"), ("static_capacity_kg", "float64"),
    ("path_method", "string"), ("path_file", "string"), ("search_json", "string"),
    ("tension_definition", "string"), ("direct_torque_only_kg", "float64"), ("min_tension_bound_N", "float64"), ("max_tension_bound_N", "float64"),
    ("start", "list<float64>"), ("goal", "list<float64>"), ("goal_static_capacity_kg", "float64"), ("start_kg", "float64"),
    ("settings", "string"), ("attempt", "int64"), ("worker", "string"), ("wall_s", "float64"),
    ("finished_at", "string"),
)


def arrow_schema():
    """The table's :class:`pyarrow.Schema`."""
    import pyarrow as pa

    def kind(name: str):
        return pa.list_(kind(name[5:-1])) if name.startswith("list<") else getattr(pa, name)()

    return pa.schema([(name, kind(k)) for name, k in SCHEMA])


def to_table(records):
    """A :class:`pyarrow.Table` of ``records`` (dicts; missing fields are null)."""
    import pyarrow as pa

    names = [n for n, _ in SCHEMA]
    return pa.Table.from_pylist([{n: r.get(n) for n in names} for r in records], schema=arrow_schema())


class PointStore:
    """The finished points of a sweep in ``out`` (or in memory when ``out`` is None).

    Args:
        out: Output directory (created), or None to keep the points in memory only.
        settings: The sweep's settings (a frozen dataclass with ``fingerprint()``).

    The settings go to ``OUT/sweep.json`` with the first point stored, not before: a sweep
    that stores nothing (its cluster was never reached) leaves no settings to refuse a
    rerun with.

    Raises:
        ParameterError: ``out`` holds points computed with other settings, its table or
            settings file cannot be read, or another sweep is writing into it.
    """

    def __init__(self, out: Path | None, settings) -> None:
        self.out = None if out is None else Path(out)
        self.fingerprint = settings.fingerprint()
        self._records: dict[str, dict] = {}
        self.write_error: str | None = None
        self._lock = None
        if self.out is None:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = _exclusive(self.out / ".sweep.lock")
        self._settings = {"fingerprint": self.fingerprint, "settings": dataclasses.asdict(settings)}
        try:
            self._records = self._read()
            if self._records:  # stored points: they must be of these settings
                self._check_settings(settings)
        except BaseException:
            self.close()
            raise

    @property
    def manifest_path(self) -> Path:
        """``OUT/sweep.json``: the settings of the stored points, written with the first one."""
        return self.out / "sweep.json"

    def _read(self) -> dict[str, dict]:
        """The stored points, by key.

        Raises:
            ParameterError: ``points.parquet`` is not a readable sweep table.
        """
        if not self.table_path.exists():
            return {}
        import pyarrow.parquet as pq

        try:
            rows = pq.read_table(self.table_path).to_pylist()
            return {r["key"]: r for r in rows}
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a bad file
            why = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            raise ParameterError(f"{self.table_path} is not a readable sweep table ({why}); move it aside (e.g. "
                                 f"mv {self.table_path} {self.table_path}.bad) to start afresh, or give a new --out",
                                 value=str(self.table_path), name="out") from None

    def _check_settings(self, settings) -> None:
        """Refuse to add to points computed with other settings.

        Raises:
            ParameterError: ``sweep.json`` holds other settings, or is no readable JSON.
        """
        if not self.manifest_path.is_file():
            return
        try:
            old = json.loads(self.manifest_path.read_text())
            assert isinstance(old, dict)
        except (ValueError, AssertionError, UnicodeDecodeError) as exc:
            raise ParameterError(f"{self.manifest_path} is not readable JSON ({exc}); it names the settings of the "
                                 f"points in {self.table_path}: restore it, or give a new --out",
                                 value=str(self.manifest_path), name="out") from None
        if old.get("fingerprint") != self.fingerprint:
            new = dataclasses.asdict(settings)
            diff = ", ".join(f"{k} {old.get('settings', {}).get(k)!r} there, {v!r} now"
                             for k, v in new.items() if old.get("settings", {}).get(k) != v)
            raise ParameterError(f"{self.out} holds sweep points computed with other settings ({diff}); "
                                 "rerun with the same settings to resume it, or give a new --out",
                                 value=str(self.out), name="out")

    @property
    def table_path(self) -> Path:
        """``OUT/points.parquet``."""
        return self.out / "points.parquet"

    def done(self, *, retry_failed: bool = False) -> set[str]:
        """Keys of the points already finished.

        Args:
            retry_failed: Leave out the points recorded as failed (to compute them again).
        """
        return {k for k, r in self._records.items() if not (retry_failed and r.get("status") == "failed")}

    def records(self) -> list[dict]:
        """Every finished point's record, in the order they finished."""
        return list(self._records.values())

    def table(self, keys=None):
        """The finished points as a :class:`pyarrow.Table` (only those in ``keys``, if given)."""
        wanted = None if keys is None else set(keys)
        rows = self.records() if wanted is None else [r for r in self.records() if r["key"] in wanted]
        return to_table(rows)

    def add(self, record: dict, path=None, slug: str | None = None) -> dict:
        """Keep one finished point: its path first, then the table (both atomically).

        Args:
            record: The point's record (:func:`cable_robot.app.sweep.worker.run_point`).
            path: Its path at the DLCC (a TrajectoryResult) or None.
            slug: File stem of the path.

        A failed write keeps the record in memory and sets :attr:`write_error` (cleared by
        the next write that succeeds).

        Returns:
            The record as stored (with ``path_file`` and ``finished_at``).

        Raises:
            pyarrow.ArrowException: The record does not fit the schema (nothing is kept).
        """
        record = dict(record, finished_at=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"))
        if self.out is not None and path is not None and slug:
            try:
                path.save(self.out / "paths", slug)
                record["path_file"] = f"paths/{slug}.json"
            except OSError as exc:
                self.write_error = f"cannot write the path of {record['key']} into {self.out / 'paths'}: {exc}"
        records = dict(self._records)
        records[record["key"]] = record
        table = to_table(records.values())  # before anything changes: a bad record raises here, and is not kept
        self._records = records
        if self.out is not None:
            import pyarrow.parquet as pq

            try:
                # the settings first: a table on disk always has the manifest of its settings
                write_json_atomic(self.manifest_path, self._settings)
                with atomic_path(self.table_path) as tmp:
                    pq.write_table(table, tmp)
                self.write_error = None  # the table on disk is complete again
            except OSError as exc:  # kept in memory: the caller reports it after printing the table
                self.write_error = f"cannot write {self.table_path}: {exc}"
        return record

    def close(self) -> None:
        """Release ``out`` for another sweep."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None


def _exclusive(path: Path) -> int:
    """Hold an exclusive ``flock`` on ``path`` for this store's life (one driver per ``out``).

    Raises:
        ParameterError: Another sweep holds it.
    """
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ParameterError(f"another sweep is writing into {path.parent}; wait for it to finish, or give a new "
                             "--out", value=str(path.parent), name="out") from None
    return fd
