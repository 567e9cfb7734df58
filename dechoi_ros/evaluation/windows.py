"""Evaluator-ready windows: joint positions in metres plus the instruction of each window.

They come from a dataset's window cache (unnormalised features of the canonical
frame; joint positions are channels 12:84) or from a small fixture file. The
fixture stores joints quantised to 0.1 mm and delta-coded over time as int16, so
a few dozen windows fit in a few hundred KB and tests run without the dataset.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dechoi_ros.body.skeleton import NUM_JOINTS
from dechoi_ros.data.layout import JOINT_POS
from dechoi_ros.errors import DataFileError

FIXTURE_FORMAT = "dechoi-evaluator-windows-1"
#: Quantisation step of the fixture's joint positions (metres).
FIXTURE_STEP = 1e-4


@dataclass
class EvaluatorWindows:
    """``joints`` (N, T, 24, 3) float32 metres (canonical frame), ``texts`` and ``seq_names`` (N)."""

    joints: np.ndarray
    texts: list[str]
    seq_names: list[str]

    def __post_init__(self) -> None:
        self.joints = np.asarray(self.joints, dtype=np.float32)
        if self.joints.ndim != 4 or self.joints.shape[2:] != (NUM_JOINTS, 3):
            raise DataFileError(f"evaluator windows: joints must be (N, T, {NUM_JOINTS}, 3), got {self.joints.shape}")
        if not (len(self.texts) == len(self.seq_names) == len(self.joints)):
            raise DataFileError("evaluator windows: joints, texts and seq_names differ in length")
        self.texts, self.seq_names = [str(t) for t in self.texts], [str(s) for s in self.seq_names]

    def __len__(self) -> int:
        return len(self.joints)

    @property
    def subjects(self) -> np.ndarray:
        """Subject number of each window (from ``subN_object_take``)."""
        from dechoi_ros.data.records import subject_id

        return np.asarray([subject_id(s) for s in self.seq_names], dtype=np.int64)

    def subset(self, index) -> "EvaluatorWindows":
        idx = np.asarray(index)
        if idx.dtype == bool:
            idx = np.nonzero(idx)[0]
        return EvaluatorWindows(self.joints[idx], [self.texts[i] for i in idx], [self.seq_names[i] for i in idx])

    @classmethod
    def from_features(cls, features_metric: np.ndarray, texts, seq_names) -> "EvaluatorWindows":
        """From (N, T, 216) features with positions in metres."""
        f = np.asarray(features_metric, dtype=np.float32)
        return cls(f[..., JOINT_POS].reshape(*f.shape[:2], NUM_JOINTS, 3), list(texts), list(seq_names))

    @classmethod
    def from_data_dir(cls, data_dir: str | Path, split: str = "train", mode: str = "stride") -> "EvaluatorWindows":
        """All windows of a split from the dataset's window cache (built if missing)."""
        from dechoi_ros.data.dataset import load_window_cache

        cache = load_window_cache(data_dir, split, mode)
        return cls.from_features(cache["features"], cache["text"], cache["seq_name"])

    @classmethod
    def concat(cls, parts: list["EvaluatorWindows"]) -> "EvaluatorWindows":
        """One set from several (e.g. several generated datasets)."""
        if not parts:
            raise DataFileError("evaluator windows: nothing to concatenate")
        return cls(np.concatenate([p.joints for p in parts]), [t for p in parts for t in p.texts],
                   [s for p in parts for s in p.seq_names])

    # ------------------------------------------------------------------ fixture file
    def save_fixture(self, path: str | Path) -> Path:
        """Write the compact int16 delta-coded fixture (``np.savez_compressed``)."""
        first, delta = quantize_series(self.joints, FIXTURE_STEP)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, format=np.asarray(FIXTURE_FORMAT), first=first, delta=delta,
                            texts=np.asarray(self.texts, dtype=str), seq_names=np.asarray(self.seq_names, dtype=str),
                            step=np.asarray(FIXTURE_STEP))
        return path

    @classmethod
    def load_fixture(cls, path: str | Path) -> "EvaluatorWindows":
        data = read_npz(path, FIXTURE_FORMAT)
        joints = dequantize_series(data["first"], data["delta"], float(data["step"]))
        return cls(joints, list(data["texts"]), list(data["seq_names"]))


def quantize_series(x: np.ndarray, step) -> tuple[np.ndarray, np.ndarray]:
    """(N, T, ...) floats -> first frame (int32) and frame-to-frame deltas (int16) in units of ``step``.

    ``step`` is a scalar or broadcasts against one frame. Smooth motion has small
    deltas, which ``np.savez_compressed`` packs well.
    """
    q = np.round(np.asarray(x, np.float64) / step).astype(np.int64)
    delta = np.diff(q, axis=1)
    if np.abs(delta).max(initial=0) > np.iinfo(np.int16).max:
        raise DataFileError("fixture: a value changes by more than 32767 quantisation steps in one frame")
    return q[:, 0].astype(np.int32), delta.astype(np.int16)


def dequantize_series(first: np.ndarray, delta: np.ndarray, step) -> np.ndarray:
    """Inverse of :func:`quantize_series` (float32)."""
    first = np.asarray(first, np.int64)[:, None]
    q = np.concatenate([first, first + np.cumsum(np.asarray(delta, np.int64), axis=1)], axis=1)
    return (q * np.asarray(step, np.float64)).astype(np.float32)


def read_npz(path: str | Path, fmt: str) -> dict[str, np.ndarray]:
    """All arrays of a fixture file whose ``format`` entry is ``fmt``; DataFileError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: fixture not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as err:
        raise DataFileError(f"{path}: unreadable fixture ({err})") from None
    if str(arrays.get("format", "")) != fmt:
        raise DataFileError(f"{path}: not a {fmt} file")
    return arrays
