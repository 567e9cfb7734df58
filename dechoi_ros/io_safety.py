"""Safe file writes and run folders: nothing half-written is ever taken as valid, nothing finished is lost.

* :func:`atomic_path` / :func:`atomic_write_bytes` / :func:`atomic_write_text` / :func:`atomic_write_json` /
  :func:`atomic_savez` / :func:`atomic_torch_save`: write to a temporary file in the destination folder,
  flush and ``fsync`` it, then ``os.replace`` it onto the destination. A kill or a full disk leaves the old
  file (or none) and a ``.STEM.tmp-PID.SUFFIX`` leftover, never a truncated ``NAME``.
* :func:`file_digest` (sha256, memoised per size and mtime) ties derived files to their sources.
* :class:`RunLock`: an ``O_EXCL`` lock file naming its owner's pid, so two runs cannot write one folder at
  once (a lock whose pid is gone is stale and taken over).
* :func:`ensure_writable_dir`: create an output folder and prove it is writable *before* long work starts.
* :func:`safe_stem`: a file stem that stays inside its folder. :func:`printable`: a user string with control
  and escape characters made visible, for echoing to a terminal.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import unicodedata
from pathlib import Path
from typing import Any, Callable, Iterator

from dechoi_ros.errors import DechoiError

TMP_MARK = ".tmp-"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _mkdir(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise DechoiError(f"cannot create folder {folder}: a file of that name is in the way") from None
    except OSError as err:
        raise DechoiError(f"cannot create folder {folder}: {err.strerror or err}") from None


def temp_name(path: Path) -> Path:
    """The temporary sibling of ``path`` that atomic writes use: hidden, names the pid, keeps the suffix
    (``out/a.gif`` -> ``out/.a.tmp-PID.gif``) so writers that pick a format by extension still work."""
    return path.with_name(f".{path.stem}{TMP_MARK}{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | Path, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends without error, move it onto ``path``.

    The writer inside the block may open the temporary path by name (numpy, torch, imageio, PIL...). On an
    error the temporary file is removed and the destination is untouched. OSErrors (full disk, no
    permission) become one-line :class:`DechoiError`s naming the destination.
    """
    path = Path(path)
    _mkdir(path.parent)
    tmp = temp_name(path)
    try:
        yield tmp
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
        if fsync:
            _fsync_dir(path.parent)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(err, OSError):
            raise DechoiError(f"cannot write {path}: {err.strerror or err}") from None
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_write_json(path: str | Path, obj: Any, **dump_kwargs: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, **dump_kwargs))


def atomic_savez(path: str | Path, compressed: bool = False, **arrays: Any) -> Path:
    """``np.savez`` (or ``savez_compressed``) to ``path`` atomically (``path`` should end in ``.npz``)."""
    import numpy as np

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:  # a file object: numpy would append ".npz" to a bare temp name
            (np.savez_compressed if compressed else np.savez)(fh, **arrays)
    return Path(path)


def atomic_torch_save(obj: Any, path: str | Path) -> Path:
    import torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


def atomic_write_with(path: str | Path, writer: Callable[[Path], Any]) -> Path:
    """Call ``writer(tmp_path)`` and move the result onto ``path`` atomically."""
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)


# ------------------------------------------------------------------ digests
_DIGESTS: dict[tuple[str, int, int], str] = {}


def file_digest(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes, memoised per (path, size, mtime) within a process."""
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _DIGESTS:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        _DIGESTS[key] = "sha256:" + h.hexdigest()
    return _DIGESTS[key]


# --------------------------------------------------------------------- locks
def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's live process
        return True
    return True


class RunLock:
    """An exclusive lock file ``folder/.dechoi.lock`` holding the owner's pid (see the module docstring).

    ``RunLock(folder, what="training run")`` as a context manager; raises a one-line DechoiError when a live
    process holds it. ``wait_s`` polls for that long before giving up (for short critical sections).
    """

    NAME = ".dechoi.lock"

    def __init__(self, folder: str | Path, what: str = "run", wait_s: float = 0.0) -> None:
        self.folder, self.what, self.wait_s = Path(folder), what, float(wait_s)
        self.path = self.folder / self.NAME
        self._held = False

    def _try(self) -> int | None:
        """None when acquired, else the pid of the live holder."""
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _pid_alive(pid):
                    return pid
                with contextlib.suppress(OSError):  # stale: its owner died (SIGKILL) or it is empty
                    self.path.unlink()
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            self._held = True
            return None
        return -1

    def acquire(self) -> "RunLock":
        import time

        _mkdir(self.folder)
        deadline = time.monotonic() + self.wait_s
        while True:
            holder = self._try()
            if holder is None:
                return self
            if time.monotonic() >= deadline:
                raise DechoiError(f"{self.folder} is in use by another {self.what} (pid {holder}); "
                                  f"wait for it to finish or pick another folder")
            time.sleep(0.05)

    def release(self) -> None:
        if self._held:
            with contextlib.suppress(OSError):
                self.path.unlink()
            self._held = False

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


# ------------------------------------------------------------ output folders
def ensure_writable_dir(folder: str | Path, what: str = "output folder") -> Path:
    """Create ``folder`` if needed and prove it accepts a file; a one-line DechoiError otherwise."""
    folder = Path(folder).expanduser()
    if folder.exists() and not folder.is_dir():
        raise DechoiError(f"{what} {folder} is a file, not a folder")
    _mkdir(folder)
    try:
        fd, probe = tempfile.mkstemp(prefix=".dechoi-write-test-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise DechoiError(f"{what} {folder} is not writable: {err.strerror or err}") from None
    return folder


def ensure_writable_file(path: str | Path, what: str = "output file") -> Path:
    """``path``'s folder is writable and ``path`` is not a folder (checked before long work)."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise DechoiError(f"{what} {path} is a folder, not a file")
    ensure_writable_dir(path.parent if str(path.parent) else Path("."), f"folder of {what}")
    return path


_STEM_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.+")


def safe_stem(name: str, what: str = "--name") -> str:
    """``name`` as a file stem inside its folder: letters, digits, ``_ - . +``; no path, no leading dot."""
    if (not isinstance(name, str) or not name or len(name) > 128 or name.startswith(".")
            or any(c not in _STEM_OK for c in name)):
        raise DechoiError(f"{what} must be a plain file stem (letters, digits, _ - . +, at most 128, no leading "
                          f"dot, no folders), got {printable(str(name))!r}")
    return name


def printable(text: str) -> str:
    """``text`` with control, escape and unpaired-surrogate characters shown as ``\\xNN`` / ``\\uNNNN``."""
    out = []
    for ch in str(text):
        cat = unicodedata.category(ch)
        if cat in ("Cc", "Cs", "Cf") and ch not in " ":
            out.append(f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return "".join(out)


def check_text(value: str, what: str) -> str:
    """``value`` is valid UTF-8 text without control characters (whitespace other than space is allowed)."""
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise DechoiError(f"{what} is not valid UTF-8: {printable(value)!r}") from None
    bad = [ch for ch in value if unicodedata.category(ch) in ("Cc", "Cf") and ch not in "\t\n\r "]
    if bad:
        raise DechoiError(f"{what} has control characters: {printable(value)!r}")
    return value


def remove_leftovers(folder: str | Path) -> int:
    """Delete this tool's ``.STEM.tmp-PID.SUFFIX`` leftovers of dead processes in ``folder``; returns the count."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in folder.glob(f".*{TMP_MARK}*"):
        try:
            pid = int(p.name.rsplit(TMP_MARK, 1)[1].split(".")[0])
        except ValueError:
            continue
        if not _pid_alive(pid) and p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
    return n
