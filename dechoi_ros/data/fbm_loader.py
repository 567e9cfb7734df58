"""Reader and writer for FullBodyManipulation (OMOMO) processed files.

Folder layout (the public release; the synthetic generator writes the same)::

    DIR/train_diffusion_manip_seq_joints24.p     joblib dict: index -> record
    DIR/test_diffusion_manip_seq_joints24.p
    DIR/captured_objects/<stem>_cleaned_simplified.obj
    DIR/omomo_text_anno_json_data/<seq_name>.json   {"<seq_name>": "instruction"}

``<stem>`` is the record's ``obj_mesh`` key when present (synthetic data keeps
one mesh per object variant) and its ``obj_name`` otherwise (the real data).
vacuum and mop (two-part objects) are skipped, as in the paper.
"""
from __future__ import annotations

import json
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


def load_split(data_dir: str | Path, split: str, with_text: bool = True) -> list[Sequence]:
    """All records of a split, validated, vacuum/mop skipped, ``text`` filled from the json files."""
    import joblib

    path = split_path(data_dir, split)
    if not path.exists():
        raise DataFileError(f"{path}: data file not found")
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
            rec["text"] = read_text(data_dir, rec["seq_name"]) or ""
        records.append(rec)
    return records


def mesh_path(data_dir: str | Path, record_or_stem: Sequence | str) -> Path:
    stem = record_or_stem if isinstance(record_or_stem, str) else mesh_stem(record_or_stem)
    return Path(data_dir) / MESH_DIR / f"{stem}{MESH_SUFFIX}"


def load_object_mesh(data_dir: str | Path, record_or_stem: Sequence | str):
    """The trimesh of a record's object (cached per path within a process)."""
    return _load_mesh_cached(str(mesh_path(data_dir, record_or_stem)))


_MESH_CACHE: dict[str, object] = {}


def _load_mesh_cached(path: str):
    if path not in _MESH_CACHE:
        import trimesh

        if not Path(path).exists():
            raise DataFileError(f"{path}: object mesh not found")
        try:
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as err:
            raise DataFileError(f"{path}: unreadable mesh ({type(err).__name__}: {err})") from None
        if not hasattr(mesh, "vertices") or len(mesh.vertices) == 0:
            raise DataFileError(f"{path}: mesh has no vertices")
        _MESH_CACHE[path] = mesh
    return _MESH_CACHE[path]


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

    data_dir = Path(data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    records = list(records)
    path = split_path(data_dir, split)
    joblib.dump({i: _plain(rec) for i, rec in enumerate(records)}, path)
    if write_text:
        text_dir = data_dir / TEXT_DIR
        text_dir.mkdir(exist_ok=True)
        for rec in records:
            (text_dir / f"{rec['seq_name']}.json").write_text(json.dumps({rec["seq_name"]: rec.get("text", "")}))
    return path


def write_mesh(data_dir: str | Path, stem: str, mesh) -> Path:
    """Write one object mesh as ``captured_objects/<stem>_cleaned_simplified.obj``."""
    path = mesh_path(data_dir, stem)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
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
