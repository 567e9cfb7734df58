"""dechoi_ros.io_safety: atomic writes, run locks, writable folders, safe stems and printable text."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dechoi_ros import io_safety
from dechoi_ros.errors import DechoiError


def test_atomic_writes_replace_whole_files_and_leave_no_temporaries(tmp_path):
    path = tmp_path / "sub" / "a.json"
    io_safety.atomic_write_json(path, {"a": 1})
    io_safety.atomic_write_json(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 2}
    io_safety.atomic_savez(tmp_path / "x.npz", a=np.arange(3))
    with np.load(tmp_path / "x.npz") as z:
        assert z["a"].tolist() == [0, 1, 2]
    io_safety.atomic_torch_save({"w": 1}, tmp_path / "w.pt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub", "w.pt", "x.npz"]
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["a.json"]


def test_a_failing_writer_leaves_the_old_file(tmp_path):
    path = tmp_path / "keep.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with io_safety.atomic_path(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert path.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_temp_names_keep_the_suffix_for_format_sniffing_writers(tmp_path):
    tmp = io_safety.temp_name(tmp_path / "a.gif")
    assert tmp.suffix == ".gif" and tmp.name.startswith(".a.tmp-")


def test_write_errors_are_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(DechoiError, match="in the way"):
        io_safety.atomic_write_text(tmp_path / "file" / "a.txt", "x")
    with pytest.raises(DechoiError, match="is a file"):
        io_safety.ensure_writable_dir(tmp_path / "file")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores modes
            pytest.skip("running as root")
        with pytest.raises(DechoiError, match="not writable"):
            io_safety.ensure_writable_dir(ro)
    finally:
        ro.chmod(0o700)


def test_run_lock_excludes_a_live_holder_and_takes_over_a_dead_one(tmp_path):
    with io_safety.RunLock(tmp_path, "test run"):
        assert (tmp_path / ".dechoi.lock").read_text() == str(os.getpid())
        holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        try:
            (tmp_path / "b").mkdir()
            (tmp_path / "b" / ".dechoi.lock").write_text(str(holder.pid))
            with pytest.raises(DechoiError, match=f"pid {holder.pid}"):
                io_safety.RunLock(tmp_path / "b", "test run").acquire()
        finally:
            holder.kill()
            holder.wait()
        with io_safety.RunLock(tmp_path / "b", "test run"):  # the holder died: stale lock
            pass
    assert not (tmp_path / ".dechoi.lock").exists()


def test_file_digest_changes_with_the_content(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"a")
    first = io_safety.file_digest(p)
    p.write_bytes(b"bb")
    assert first.startswith("sha256:") and io_safety.file_digest(p) != first


@given(st.text(max_size=40))
def test_safe_stem_never_leaves_its_folder(name):
    try:
        stem = io_safety.safe_stem(name)
    except DechoiError as err:
        assert "\n" not in str(err)
        return
    assert "/" not in stem and "\\" not in stem and not stem.startswith(".") and stem not in ("", "..")


@given(st.text(max_size=40))
def test_printable_has_no_control_characters(text):
    out = io_safety.printable(text)
    assert not any(ord(c) < 32 or ord(c) == 127 for c in out)
    out.encode("utf-8")  # no unpaired surrogates left


def test_check_text_refuses_escapes_and_broken_utf8():
    assert io_safety.check_text("Lift the box.", "instruction") == "Lift the box."
    for bad in ("Lift \x1b[31mthe box", "a\x00b", "bad \udcff byte"):
        with pytest.raises(DechoiError):
            io_safety.check_text(bad, "instruction")
