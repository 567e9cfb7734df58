"""Sequence records: the FullBodyManipulation processed-file keys, validated.

A record is a plain ``dict`` (so the real joblib files load unchanged) with the
keys of :data:`dechoi_ros.data.layout.RECORD_KEYS`:

===============  ============  ==============================================
key              shape         meaning
===============  ============  ==============================================
seq_name         str           ``sub16_largebox_003``: subject, object, take
betas            (1, 16)       body shape
gender           str           ``neutral`` / ``male`` / ``female``
trans            (T, 3)        body-model translation (= pelvis + trans2joint)
root_orient      (T, 3)        pelvis global axis-angle, z-up world
pose_body        (T, 63)       axis-angle of joints 1-21 relative to parents
rest_offsets     (24, 3)       rest joint minus rest parent (model frame)
trans2joint      (3,)          minus the rest pelvis
obj_trans        (T, 3, 1)     object translation
obj_rot          (T, 3, 3)     object rotation
obj_scale        (T,)          object scale
obj_name         str           catalog name (``largebox``)
text             str           the instruction
===============  ============  ==============================================

Synthetic records add ``obj_mesh`` (mesh file stem in ``captured_objects``),
``obj_style`` / ``obj_variation_seed`` (to rebuild the exact procedural mesh),
``family`` (action family) and ``contact`` (T,) bool (both hands on the object).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from dechoi_ros.errors import DataFileError

Sequence = dict[str, Any]

#: Expected trailing shapes; ``T`` is the number of frames (shared by all per-frame keys).
ARRAY_SHAPES: dict[str, tuple] = {
    "betas": (1, 16),
    "trans": ("T", 3),
    "root_orient": ("T", 3),
    "pose_body": ("T", 63),
    "rest_offsets": (24, 3),
    "trans2joint": (3,),
    "obj_trans": ("T", 3, 1),
    "obj_rot": ("T", 3, 3),
    "obj_scale": ("T",),
}
STRING_KEYS = ("seq_name", "gender", "obj_name")


def num_frames(record: Sequence) -> int:
    """Number of frames of a record."""
    return int(np.asarray(record["trans"]).shape[0])


def subject_id(seq_name: str) -> int:
    """Subject number from ``sub16_largebox_003`` (raises ValueError if malformed)."""
    head = seq_name.split("_", 1)[0]
    if not head.startswith("sub"):
        raise ValueError(f"sequence name {seq_name!r} does not start with subN_")
    return int(head[3:])


def object_name_from_seq(seq_name: str) -> str:
    """Object name from ``sub16_largebox_003``."""
    parts = seq_name.split("_")
    return "_".join(parts[1:-1]) if len(parts) >= 3 else parts[-1]


def validate_record(record: Sequence, source: str = "<record>") -> Sequence:
    """Check keys, shapes and finiteness; return a copy with numpy float arrays.

    Raises :class:`DataFileError` naming ``source`` and the offending key.
    """
    if not isinstance(record, dict):
        raise DataFileError(f"{source}: record is a {type(record).__name__}, expected a dict")
    out = dict(record)
    for key in STRING_KEYS[:1]:
        if key not in out:
            raise DataFileError(f"{source}: record lacks key {key!r}")
    name = str(out["seq_name"])
    where = f"{source} [{name}]"
    if "obj_name" not in out or out["obj_name"] is None:
        out["obj_name"] = object_name_from_seq(name)
    out.setdefault("gender", "neutral")
    out.setdefault("text", "")
    out["seq_name"] = name
    out["gender"] = str(out["gender"])
    out["obj_name"] = str(out["obj_name"])
    out["text"] = str(out["text"])
    frames = None
    for key, shape in ARRAY_SHAPES.items():
        if key not in out:
            raise DataFileError(f"{where}: record lacks key {key!r}")
        try:
            arr = np.asarray(out[key], dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise DataFileError(f"{where}: key {key!r} is not numeric ({err})") from None
        if key == "obj_trans" and arr.ndim == 2:
            arr = arr[..., None]
        if key == "betas" and arr.ndim == 1:
            arr = arr[None]
        if key == "trans2joint" and arr.shape == (1, 3):
            arr = arr[0]
        if arr.ndim != len(shape):
            raise DataFileError(f"{where}: key {key!r} has shape {arr.shape}, expected {shape}")
        for got, want in zip(arr.shape, shape):
            if want == "T":
                frames = got if frames is None else frames
                if got != frames:
                    raise DataFileError(f"{where}: key {key!r} has {got} frames, others have {frames}")
            elif key == "betas" and got >= 10 and want == 16:
                continue
            elif got != want:
                raise DataFileError(f"{where}: key {key!r} has shape {arr.shape}, expected {shape}")
        if not np.all(np.isfinite(arr)):
            raise DataFileError(f"{where}: key {key!r} has non-finite values")
        out[key] = arr
    if frames is None or frames < 1:
        raise DataFileError(f"{where}: record has no frames")
    if "contact" in out and out["contact"] is not None:
        contact = np.asarray(out["contact"]).astype(bool)
        if contact.shape != (frames,):
            raise DataFileError(f"{where}: key 'contact' has shape {contact.shape}, expected ({frames},)")
        out["contact"] = contact
    return out


def object_vertices(record: Sequence, vertices: np.ndarray, frames=None) -> np.ndarray:
    """Per-frame object vertices ``obj_scale * obj_rot @ v + obj_trans`` -> (T, V, 3)."""
    rot = np.asarray(record["obj_rot"], dtype=np.float64)
    trans = np.asarray(record["obj_trans"], dtype=np.float64).reshape(-1, 3)
    scale = np.asarray(record["obj_scale"], dtype=np.float64).reshape(-1)
    if frames is not None:
        rot, trans, scale = rot[frames], trans[frames], scale[frames]
    v = np.asarray(vertices, dtype=np.float64)
    return scale[:, None, None] * np.einsum("tij,vj->tvi", rot, v) + trans[:, None, :]


def mesh_stem(record: Sequence) -> str:
    """File stem of the record's mesh in ``captured_objects`` (``obj_mesh`` or ``obj_name``)."""
    return str(record.get("obj_mesh") or record["obj_name"])
