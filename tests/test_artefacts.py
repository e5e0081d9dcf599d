"""Verified cache artefacts (codegen/artefacts.py): sidecar records, install, quarantine,
locks, the temporary-cache fallback and healing on a failed load.

Every test works on plain files in its own tmp_path (the temporary cache too, through
``tempfile.tempdir``), never on the shared cache; tests/test_cache_faults.py drives the
same machinery through real compiles.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import stat
import tempfile
import threading
import time
from pathlib import Path

import fcntl
import pytest

from cable_robot.codegen import artefacts
from cable_robot.errors import BuildError


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch) -> Path:
    """A private temporary directory standing in for ``<tmp>``: the fallback cache goes there."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    return tmp_path / "tmp" / f"cable_robot-{os.getuid()}"


def _installed(tmp_path: Path, data: bytes = b"artefact", name: str = "lib.so") -> Path:
    src = tmp_path / "build" / name
    src.parent.mkdir(exist_ok=True)
    src.write_bytes(data)
    return artefacts.install(src, tmp_path / "cache" / name, compiler="cc", inputs={"flags": ["-O2"]})


def test_install_moves_the_artefact_then_records_hash_size_and_inputs(tmp_path):
    target = _installed(tmp_path, b"\x7fELF payload")
    assert target == tmp_path / "cache" / "lib.so" and target.read_bytes() == b"\x7fELF payload"
    assert not (tmp_path / "build" / "lib.so").exists()
    rec = json.loads(artefacts.sidecar(target).read_text())
    assert artefacts.sidecar(target).name == "lib.so.json" and artefacts.read_record(target) == rec
    assert rec["sha256"] == hashlib.sha256(b"\x7fELF payload").hexdigest() and rec["size"] == 12
    assert rec["compiler"] == "cc" and rec["inputs"] == {"flags": ["-O2"]}
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", rec["built"])
    assert artefacts.verify(target) is None


def test_install_across_file_systems_copies_next_to_the_target_and_keeps_the_mode(tmp_path, monkeypatch):
    src = tmp_path / "lib.so"
    src.write_bytes(b"code")
    src.chmod(0o750)
    real = os.replace

    def cross_device(a, b):
        if Path(a) == src:
            raise OSError(errno.EXDEV, "Invalid cross-device link")
        return real(a, b)

    monkeypatch.setattr(artefacts.os, "replace", cross_device)
    target = artefacts.install(src, tmp_path / "cache" / "lib.so")
    assert target.read_bytes() == b"code" and stat.S_IMODE(target.stat().st_mode) == 0o750
    assert artefacts.verify(target) is None
    assert sorted(p.name for p in target.parent.iterdir()) == [".lock", "lib.so", "lib.so.json"]  # no temporary


def test_install_passes_on_other_os_errors_and_records_nothing(tmp_path, monkeypatch):
    src = tmp_path / "lib.so"
    src.write_bytes(b"code")

    def denied(a, b):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(artefacts.os, "replace", denied)
    with pytest.raises(PermissionError):
        artefacts.install(src, tmp_path / "cache" / "lib.so")
    assert not artefacts.sidecar(tmp_path / "cache" / "lib.so").exists()


def test_verify_says_what_is_wrong(tmp_path):
    path = _installed(tmp_path, b"abcd")
    rec = artefacts.read_record(path)
    side = artefacts.sidecar(path)
    cases = [
        (lambda: side.unlink(), "no checksum record"),
        (lambda: side.write_text("{not json"), "unreadable checksum record: "),
        (lambda: side.write_text("[1, 2]"), "malformed checksum record"),
        (lambda: side.write_text(json.dumps({**rec, "sha256": 5})), "malformed checksum record"),
        (lambda: side.write_text(json.dumps({**rec, "size": 5})), "size 4 B, recorded 5 B"),
        (lambda: side.write_text(json.dumps({**rec, "sha256": "0" * 64})), "sha256 mismatch"),
    ]
    for damage, reason in cases:
        side.write_text(json.dumps(rec))
        damage()
        got = artefacts.verify(path)
        assert got is not None and got.startswith(reason), (reason, got)
    side.write_text(json.dumps(rec))
    assert artefacts.verify(path) is None
    side.write_text("[1, 2]")
    assert artefacts.read_record(path) is None  # a record must be a JSON object
    side.unlink()
    assert artefacts.read_record(path) is None


def test_sha256_is_memoised_by_path_inode_size_and_mtime(tmp_path):
    path = tmp_path / "blob"
    path.write_bytes(b"first")
    first = artefacts.sha256_file(path)
    st = path.stat()
    with open(path, "r+b") as f:  # the same inode and size, the old mtime: the memo answers
        f.write(b"other")
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert artefacts.sha256_file(path) == first == hashlib.sha256(b"first").hexdigest()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert artefacts.sha256_file(path) == hashlib.sha256(b"other").hexdigest()


def test_quarantine_moves_a_corrupt_artefact_and_its_record_aside(tmp_path):
    path = _installed(tmp_path)
    assert artefacts.quarantine(path) is None and path.exists()  # intact on the recheck: left alone
    dest = artefacts.quarantine(path, recheck=False)
    assert re.fullmatch(r"lib\.so\.corrupt-\d{8}T\d{6}Z", dest.name) and dest.parent == path.parent
    assert dest.read_bytes() == b"artefact" and not path.exists()
    assert artefacts.sidecar(dest).exists() and not artefacts.sidecar(path).exists()
    assert artefacts.quarantine(path, recheck=False) is None  # gone


def test_quarantine_on_recheck_moves_an_artefact_without_a_record(tmp_path):
    path = tmp_path / "lonely.so"
    path.write_bytes(b"x")
    dest = artefacts.quarantine(path)
    assert dest is not None and dest.read_bytes() == b"x" and not path.exists()


def test_a_build_lock_held_elsewhere_is_waited_for_and_said_once(tmp_path):
    target = tmp_path / "cache" / "lib.so"
    said, inside = [], threading.Event()
    with artefacts.build_lock(target, said.append):  # uncontended: silent
        pass
    assert said == [] and (tmp_path / "cache" / ".lib.so.build.lock").exists()
    fd = os.open(tmp_path / "cache" / ".lib.so.build.lock", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)  # another holder (flock locks belong to the open file)

    def build():
        with artefacts.build_lock(target, said.append):
            inside.set()

    worker = threading.Thread(target=build)
    worker.start()
    try:
        deadline = time.monotonic() + 10.0
        while not said and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        assert not inside.is_set()
        assert said == ["cable-robot: another process is compiling lib.so; waiting for it"]
    finally:
        os.close(fd)
        worker.join(timeout=10)
    assert inside.is_set() and len(said) == 2 and re.fullmatch(r"cable-robot: waited \d+\.\d s for lib\.so", said[1])


def test_the_fallback_cache_is_a_private_directory_of_this_user(tmp_cache):
    got = artefacts.fallback_cache()
    assert got == tmp_cache and got.is_dir() and stat.S_IMODE(got.stat().st_mode) & 0o077 == 0
    got.chmod(0o777)
    with pytest.raises(BuildError, match="is not a private directory of this user") as info:
        artefacts.fallback_cache()
    assert info.value.value == str(tmp_cache) and "Set CABLE_ROBOT_CACHE" in str(info.value)
    got.rmdir()
    got.write_text("a file")
    with pytest.raises(BuildError, match="Neither the cache nor the temporary cache"):
        artefacts.fallback_cache()


def test_writable_makes_the_directory_and_leaves_no_probe(tmp_path):
    assert artefacts.writable(tmp_path / "a" / "b") and list((tmp_path / "a" / "b").iterdir()) == []
    (tmp_path / "file").write_text("")
    assert not artefacts.writable(tmp_path / "file" / "cache")


def test_an_unwritable_cache_falls_back_to_the_temporary_cache_with_one_warning(tmp_path, tmp_cache, capfd):
    assert artefacts.writable_root(tmp_path / "ok", "models") == tmp_path / "ok"
    assert (tmp_path / "ok" / "models").is_dir()
    (tmp_path / "file").write_text("")
    bad = tmp_path / "file" / "cache"
    assert artefacts.writable_root(bad, "models") == tmp_cache
    assert artefacts.writable_root(bad) == tmp_cache
    err = capfd.readouterr().err.splitlines()
    assert err == [f"cable-robot: warning: cache {bad} is not writable; using the temporary cache {tmp_cache}"]


def test_an_unwritable_temporary_cache_itself_is_a_build_error(tmp_cache, monkeypatch):
    monkeypatch.setattr(artefacts, "writable", lambda directory: False)
    with pytest.raises(BuildError, match="The temporary cache .* is not writable. Set CABLE_ROBOT_CACHE"):
        artefacts.writable_root(artefacts.fallback_cache())


# ---- heal_on_load_failure ------------------------------------------------------------------
class Artefact:
    """``obtain`` of :func:`heal_on_load_failure`: installs a fresh artefact at each call
    (in ``root``, else the usual cache) and records the roots asked for."""

    def __init__(self, cache: Path):
        self.cache, self.roots = cache, []

    def __call__(self, root):
        self.roots.append(root)
        src = self.cache.parent / f"build-{len(self.roots)}"
        src.write_bytes(f"build {len(self.roots)}".encode())
        return artefacts.install(src, (root or self.cache) / "thing.so")


def _use(failures: int):
    """A loader that fails its first ``failures`` calls."""
    calls = []

    def use(path):
        calls.append(path)
        if len(calls) <= failures:
            raise OSError(f"cannot open {path.name}: invalid ELF header\nsecond line")
        return path.read_bytes()

    return use


def test_an_artefact_that_loads_is_used_as_it_is(tmp_path, capfd):
    obtain = Artefact(tmp_path / "cache")
    assert artefacts.heal_on_load_failure(obtain, _use(0), "compiled thing") == b"build 1"
    assert obtain.roots == [None] and capfd.readouterr().err == ""


def test_an_artefact_that_fails_to_load_is_quarantined_rebuilt_and_reported(tmp_path, capfd):
    obtain = Artefact(tmp_path / "cache")
    assert artefacts.heal_on_load_failure(obtain, _use(1), "compiled thing") == b"build 2"
    assert obtain.roots == [None, None]
    (moved,) = (tmp_path / "cache").glob("thing.so.corrupt-*[0-9]Z")
    assert moved.read_bytes() == b"build 1"
    err = capfd.readouterr().err.splitlines()
    assert err == [f"cable-robot: cached compiled thing thing.so was corrupt (load failed: cannot open thing.so: "
                   f"invalid ELF header); moved to {moved.name} and rebuilt"]


def test_a_read_only_cache_is_healed_in_the_temporary_cache(tmp_path, tmp_cache, monkeypatch, capfd):
    def read_only(path, *, recheck=True):
        raise PermissionError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(artefacts, "quarantine", read_only)
    obtain = Artefact(tmp_path / "cache")
    assert artefacts.heal_on_load_failure(obtain, _use(1), "compiled thing") == b"build 2"
    assert obtain.roots == [None, tmp_cache]
    assert f"was corrupt (load failed: cannot open thing.so: invalid ELF header); rebuilt in {tmp_cache}" \
        in capfd.readouterr().err


def test_a_rebuild_that_does_not_load_either_is_a_build_error(tmp_path):
    obtain = Artefact(tmp_path / "cache")
    with pytest.raises(BuildError, match=r"The rebuilt compiled thing .*thing\.so does not load either "
                                         r"\(cannot open thing\.so: invalid ELF header\)") as info:
        artefacts.heal_on_load_failure(obtain, _use(2), "compiled thing")
    assert info.value.value == str(tmp_path / "cache" / "thing.so") and "reinstall" in str(info.value)
