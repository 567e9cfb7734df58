"""Reader and writer for FullBodyManipulation (OMOMO) processed files.

Folder layout (the public release; the synthetic generator writes the same)::

    DIR/train_diffusion_manip_seq_joints24.p     joblib dict: index -> record
    DIR/test_diffusion_manip_seq_joints24.p
    DIR/captured_objects/<stem>_cleaned_simplified.obj
    DIR/omomo_text_anno_json_data/<seq_name>.json   {"<seq_name>": "instruction"}

``<stem>`` is the record's ``obj_mesh`` key when present (synthetic data keeps
one mesh per object variant) and its ``obj_name`` otherwise (the real data).
vacuum and mop (two-part objects) are skipped, as in the paper.

**Security:** the ``.p`` split files are joblib *pickles*: loading one runs whatever code it holds. Point
the loader only at files you trust (the official release, or folders this tool wrote). A folder written by
``dechoi data synth`` carries ``dataset_manifest.json`` (written last, with the sha256 of every file); a split
file that matches it loads silently, one that does not is refused (changed or half-written), and a split
file without a manifest (e.g. the real release) loads with a warning.
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Iterable

import numpy as np

from dechoi_ros.data.records import Sequence, mesh_stem, subject_id, validate_record
from dechoi_ros.errors import DataFileError

SPLIT_FILES = {
    "train": "train_diffusion_manip_seq_joints24.p",
    "test": "test_diffusion_manip_seq_joints24.p",
}
MESH_DIR = "captured_objects"
MESH_SUFFIX = "_cleaned_simplified.obj"
TEXT_DIR = "omomo_text_anno_json_data"
SKIPPED_OBJECTS = ("vacuum", "mop")
MANIFEST_FILE = "dataset_manifest.json"
MANIFEST_FORMAT = "dechoi-dataset-1"
TRAIN_SUBJECTS = tuple(range(1, 16))
TEST_SUBJECTS = (16, 17)


def split_path(data_dir: str | Path, split: str) -> Path:
    if split not in SPLIT_FILES:
        raise DataFileError(f"unknown split {split!r}; expected one of {sorted(SPLIT_FILES)}")
    return Path(data_dir) / SPLIT_FILES[split]


def split_of_subject(subject: int) -> str:
    """``train`` for subjects 1-15, ``test`` for 16-17."""
    return "test" if subject in TEST_SUBJECTS else "train"


def read_text(data_dir: str | Path, seq_name: str) -> str | None:
    """The instruction of a sequence, or None when it has no annotation file."""
    path = Path(data_dir) / TEXT_DIR / f"{seq_name}.json"
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise DataFileError(f"{path}: unreadable text annotation ({err})") from None
    if isinstance(data, str):
        return data
    if isinstance(data, dict):
        if seq_name in data:
            return str(data[seq_name])
        for value in data.values():
            if isinstance(value, str):
                return value
    if isinstance(data, list) and data and isinstance(data[0], str):
        return data[0]
    raise DataFileError(f"{path}: no instruction string found")


def read_manifest(data_dir: str | Path) -> dict | None:
    """The folder's ``dataset_manifest.json`` (None when there is none); DataFileError when malformed."""
    path = Path(data_dir) / MANIFEST_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise DataFileError(f"{path}: unreadable dataset manifest ({err})") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT or not isinstance(data.get("files"), dict):
        raise DataFileError(f"{path}: not a dechoi dataset manifest")
    return data


def write_manifest(data_dir: str | Path, extra: dict | None = None) -> Path:
    """Hash every file of a dataset folder into ``dataset_manifest.json`` (atomically; call it last)."""
    from dechoi_ros.io_safety import atomic_write_json, file_digest

    data_dir = Path(data_dir)
    files = {}
    for path in sorted(data_dir.rglob("*")):
        rel = path.relative_to(data_dir).as_posix()
        if path.is_file() and rel != MANIFEST_FILE and not path.name.startswith("."):
            files[rel] = {"sha256": file_digest(path).split(":", 1)[1], "bytes": path.stat().st_size}
    return atomic_write_json(data_dir / MANIFEST_FILE, {"format": MANIFEST_FORMAT, **(extra or {}), "files": files},
                             indent=1)


_WARNED: set[str] = set()


def _check_source(path: Path) -> None:
    """Verify a split file against the folder's manifest, or warn once that it is an unverified pickle."""
    from dechoi_ros.io_safety import file_digest

    manifest = read_manifest(path.parent)
    if manifest is None:
        key = str(path.resolve())
        if key not in _WARNED:
            _WARNED.add(key)
            warnings.warn(f"{path} is a pickle (joblib) file and has no dechoi manifest: loading it can run code, "
                          f"so load only files you trust", stacklevel=3)
        return
    entry = manifest["files"].get(path.name)
    if not isinstance(entry, dict) or file_digest(path) != f"sha256:{entry.get('sha256')}":
        raise DataFileError(f"{path}: does not match {MANIFEST_FILE} (changed or half-written); "
                            f"regenerate the dataset or delete the manifest if you changed it on purpose")


def load_split(data_dir: str | Path, split: str, with_text: bool = True) -> list[Sequence]:
    """All records of a split, validated, vacuum/mop skipped, ``text`` filled from the json files.

    A record without an instruction (no ``text`` key and no annotation file) is an error, never ``""``.
    """
    import joblib

    path = split_path(data_dir, split)
    if not path.exists():
        raise DataFileError(f"{path}: data file not found")
    _check_source(path)
    try:
        raw = joblib.load(path)
    except Exception as err:  # joblib/pickle raise many types on corrupt input
        raise DataFileError(f"{path}: not a readable joblib file ({type(err).__name__}: {err})") from None
    if isinstance(raw, dict):
        items = [raw[k] for k in sorted(raw, key=lambda k: (str(type(k)), k))]
    elif isinstance(raw, list):
        items = raw
    else:
        raise DataFileError(f"{path}: expected a dict index -> record, got {type(raw).__name__}")
    records = []
    for item in items:
        rec = validate_record(item, str(path))
        if rec["obj_name"] in SKIPPED_OBJECTS:
            continue
        if with_text and not rec.get("text"):
            text = read_text(data_dir, rec["seq_name"])
            if not text or not str(text).strip():
                where = Path(data_dir) / TEXT_DIR / f"{rec['seq_name']}.json"
                raise DataFileError(f"{path}: sequence {rec['seq_name']} has no instruction "
                                    f"({where} {'is empty' if text is not None else 'is missing'})")
            rec["text"] = text
        records.append(rec)
    return records


def mesh_path(data_dir: str | Path, record_or_stem: Sequence | str) -> Path:
    stem = record_or_stem if isinstance(record_or_stem, str) else mesh_stem(record_or_stem)
    return Path(data_dir) / MESH_DIR / f"{stem}{MESH_SUFFIX}"


def load_object_mesh(data_dir: str | Path, record_or_stem: Sequence | str):
    """The trimesh of a record's object (cached per path within a process)."""
    return _load_mesh_cached(str(mesh_path(data_dir, record_or_stem)))


_MESH_CACHE: dict[tuple, object] = {}


def _load_mesh_cached(path: str):
    if not Path(path).exists():
        raise DataFileError(f"{path}: object mesh not found")
    st = Path(path).stat()
    key = (path, st.st_size, st.st_mtime_ns)  # a rewritten file is read again, never served stale
    if key not in _MESH_CACHE:
        import trimesh

        try:
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as err:
            raise DataFileError(f"{path}: unreadable mesh ({type(err).__name__}: {err})") from None
        if not hasattr(mesh, "vertices") or len(mesh.vertices) == 0:
            raise DataFileError(f"{path}: mesh has no vertices")
        _MESH_CACHE[key] = mesh
    return _MESH_CACHE[key]


def _plain(record: Sequence) -> dict:
    """A record with float32 arrays (as the real files) and plain python strings."""
    out = {}
    for key, value in record.items():
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            out[key] = value.astype(np.float32)
        else:
            out[key] = value
    return out


def write_split(data_dir: str | Path, split: str, records: Iterable[Sequence], write_text: bool = True) -> Path:
    """Write records as a FullBodyManipulation joblib file (+ one text json per sequence)."""
    import joblib

    from dechoi_ros.io_safety import atomic_path, atomic_write_json

    data_dir = Path(data_dir)
    records = list(records)
    path = split_path(data_dir, split)
    with atomic_path(path) as tmp:
        joblib.dump({i: _plain(rec) for i, rec in enumerate(records)}, tmp)
    if write_text:
        for rec in records:  # a record without text gets no file: a missing instruction stays visible
            if rec.get("text"):
                atomic_write_json(data_dir / TEXT_DIR / f"{rec['seq_name']}.json", {rec["seq_name"]: rec["text"]})
    return path


def write_mesh(data_dir: str | Path, stem: str, mesh) -> Path:
    """Write one object mesh as ``captured_objects/<stem>_cleaned_simplified.obj``."""
    from dechoi_ros.io_safety import atomic_path

    path = mesh_path(data_dir, stem)
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type="obj")
    return path


def write_dataset(data_dir: str | Path, records: Iterable[Sequence], meshes: dict[str, object]) -> dict[str, Path]:
    """Split records by subject (1-15 train, 16-17 test) and write files and meshes."""
    records = list(records)
    out = {}
    for split in ("train", "test"):
        chosen = [r for r in records if split_of_subject(subject_id(r["seq_name"])) == split]
        if chosen:
            out[split] = write_split(data_dir, split, chosen)
    for stem, mesh in meshes.items():
        write_mesh(data_dir, stem, mesh)
    return out
