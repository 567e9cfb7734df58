"""Where things live: shipped assets, user-provided model files, caches and datasets.

Every path can be overridden with an environment variable so that a user with
the real SMPL-X / FullBodyManipulation / ETH-UCY files points to them without
editing code.
"""
from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
ASSETS_DIR = PACKAGE_DIR / "assets"
REPO_DIR = PACKAGE_DIR.parent

#: Environment variable naming a real SMPL-X model file (``SMPLX_NEUTRAL.npz`` or ``.pkl``).
SMPLX_MODEL_ENV = "DECHOI_SMPLX_MODEL"
#: Environment variable naming the ETH/UCY leave-one-out root (folders eth, hotel, univ, zara1, zara2).
ETH_UCY_ENV = "DECHOI_ETH_UCY"
#: Environment variable naming a writable cache folder.
CACHE_ENV = "DECHOI_CACHE"


def cache_dir() -> Path:
    """A writable folder for derived artefacts (SDF grids, text-embedding caches); one-line DechoiError when
    ``$DECHOI_CACHE`` (or the default) is a file or cannot be created or written."""
    from dechoi_ros.errors import DechoiError

    path = Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "dechoi_ros").expanduser()
    key = str(path)
    if key in _CHECKED:
        return path
    if path.exists() and not path.is_dir():
        raise DechoiError(f"cache folder {path} (${CACHE_ENV}) is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DechoiError(f"cannot create cache folder {path} (${CACHE_ENV}): {err.strerror or err}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise DechoiError(f"cache folder {path} (${CACHE_ENV}) is not writable")
    _CHECKED.add(key)
    return path


_CHECKED: set[str] = set()


def eth_ucy_root() -> Path:
    """The ETH/UCY data root: ``$DECHOI_ETH_UCY`` or ``../shared/data/eth_ucy`` beside the checkout."""
    env = os.environ.get(ETH_UCY_ENV)
    if env:
        return Path(env)
    return REPO_DIR.parent / "shared" / "data" / "eth_ucy"


#: What :func:`repo_relative` writes in place of the system's temporary folder.
TMP_PLACEHOLDER = "<tmp>"


def repo_relative(path: str | os.PathLike) -> str:
    """``path`` as it should appear in a committed report: relative to the repository root (posix separators)
    when it lies inside the checkout, ``<tmp>/...`` when it lies in the system's temporary folder (a scratch
    location of the machine that made the report), otherwise the path as given.

    Relative inputs are taken relative to the current folder. Nothing is read from disk except to resolve
    symbolic links, so a path that no longer exists is handled the same way."""
    import tempfile

    text = os.fspath(path)
    if not text:
        return text
    absolute = Path(os.path.abspath(os.path.expanduser(text)))
    candidates = [absolute]
    try:
        resolved = absolute.resolve()
    except (OSError, RuntimeError):
        resolved = absolute
    if resolved != absolute:
        candidates.append(resolved)
    for candidate in candidates:
        for root in (REPO_DIR, Path(os.path.abspath(REPO_DIR))):
            try:
                rel = candidate.relative_to(root)
            except ValueError:
                continue
            return rel.as_posix() if rel.parts else "."
    tmp_roots = {Path(os.path.abspath(tempfile.gettempdir())), Path("/tmp")}
    for candidate in candidates:
        for root in sorted(tmp_roots, key=lambda r: -len(r.parts)):
            try:
                rel = candidate.relative_to(root)
            except ValueError:
                continue
            return f"{TMP_PLACEHOLDER}/{rel.as_posix()}" if rel.parts else TMP_PLACEHOLDER
    return text


def repo_relative_text(text: str) -> str:
    """Free text (a command line, a note) with every absolute path inside the checkout written relative to it
    and every path in the temporary folder as ``<tmp>/...``, as :func:`repo_relative` writes one path."""
    import re
    import tempfile

    if not text:
        return text
    roots = [(str(REPO_DIR), "")]
    for tmp in {os.path.abspath(tempfile.gettempdir()), "/tmp"}:
        roots.append((tmp, TMP_PLACEHOLDER + "/"))
    # longest roots first, so a checkout inside /tmp is made relative, not <tmp>/...
    for root, repl in sorted(roots, key=lambda r: -len(r[0])):
        pattern = re.compile(r"(?<![\w./-])" + re.escape(root.rstrip("/")) + r"(?:/|(?=[^\w.-])|$)")
        text = pattern.sub(lambda m, r=repl: r if m.group(0).endswith("/") else (r.rstrip("/") or "."), text)
    return text


def smplx_model_path() -> Path | None:
    """A user's real SMPL-X model file, if ``$DECHOI_SMPLX_MODEL`` names one."""
    env = os.environ.get(SMPLX_MODEL_ENV)
    return Path(env) if env else None
