"""The windows a results table is computed on: ground-truth features plus what generation and the
metrics need (BPS, body shape, object pose at the first frame, mesh stem, instruction).

Table 1 uses the first window of every test sequence (``mode="first"``), as CHOIS.
A fixture file keeps a few such windows (features quantised and delta-coded) so the
table runner is tested without the dataset.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dechoi_ros.data.layout import FEATURE_DIM, POSITION_CHANNELS
from dechoi_ros.errors import DataFileError
from dechoi_ros.evaluation.windows import dequantize_series, quantize_series, read_npz
from dechoi_ros.settings import repo_relative

TESTSET_FORMAT = "dechoi-eval-windows-1"
_ARRAYS = ("features", "bps", "betas", "trans2joint", "obj_rot0", "obj_scale")
_STRINGS = ("obj_mesh", "text", "seq_name")
#: Fixture quantisation: 0.1 mm for positions, 3e-5 for rotation entries.
_POS_STEP, _ROT_STEP = 1e-4, 1.0 / 32768


@dataclass
class TestWindows:
    """N windows: ``features`` (N, T, 216) in metres (unnormalised, canonical frame) and their metadata."""

    __test__ = False  # not a pytest class

    features: np.ndarray
    bps: np.ndarray
    betas: np.ndarray
    trans2joint: np.ndarray
    obj_rot0: np.ndarray
    obj_scale: np.ndarray
    obj_mesh: list[str]
    text: list[str]
    seq_name: list[str]
    data_dir: str | None = None
    source: str = ""
    rest_offsets: np.ndarray | None = None   # (N, 24, 3) skeleton offsets (for guidance); None in fixtures

    def __post_init__(self) -> None:
        n = len(self.features)
        if np.shape(self.features)[2:] != (FEATURE_DIM,):
            raise DataFileError(f"test windows: features must be (N, T, {FEATURE_DIM}), got {np.shape(self.features)}")
        for key in _ARRAYS[1:] + _STRINGS:
            if len(getattr(self, key)) != n:
                raise DataFileError(f"test windows: {key} has {len(getattr(self, key))} entries for {n} windows")
        self.obj_mesh, self.text, self.seq_name = (list(map(str, getattr(self, k))) for k in _STRINGS)

    def __len__(self) -> int:
        return len(self.features)

    def meta(self, i: int) -> dict:
        """Per-window values :func:`dechoi_ros.evaluation.geometry.sequence_arrays` reads."""
        return {"betas": self.betas[i], "trans2joint": self.trans2joint[i], "obj_rot0": self.obj_rot0[i],
                "obj_scale": float(self.obj_scale[i])}

    def subset(self, index) -> "TestWindows":
        idx = np.asarray(index, dtype=np.int64)
        kw = {k: np.asarray(getattr(self, k))[idx] for k in _ARRAYS}
        kw.update({k: [getattr(self, k)[i] for i in idx] for k in _STRINGS})
        offsets = None if self.rest_offsets is None else np.asarray(self.rest_offsets)[idx]
        return TestWindows(**kw, data_dir=self.data_dir, source=self.source, rest_offsets=offsets)

    @classmethod
    def from_data_dir(cls, data_dir: str | Path, split: str = "test", mode: str = "first") -> "TestWindows":
        """Windows of a split from the dataset's window cache (built if missing)."""
        from dechoi_ros.data.dataset import load_window_cache

        c = load_window_cache(data_dir, split, mode)
        return cls(**{k: c[k] for k in _ARRAYS}, **{k: list(c[k]) for k in _STRINGS}, data_dir=str(data_dir),
                   source=f"{repo_relative(data_dir)} ({split}, {mode} windows)",
                   rest_offsets=c["rest_offsets"] if "rest_offsets" in c else None)

    # ------------------------------------------------------------------ fixture file
    def save_fixture(self, path: str | Path) -> Path:
        step = np.full(FEATURE_DIM, _ROT_STEP)
        step[list(POSITION_CHANNELS)] = _POS_STEP
        first, delta = quantize_series(self.features, step)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        extra = {k: np.asarray(getattr(self, k), np.float32) for k in _ARRAYS[2:]}
        np.savez_compressed(path, format=np.asarray(TESTSET_FORMAT), first=first, delta=delta, step=step,
                            bps=np.asarray(self.bps, np.float16), **extra,
                            **{k: np.asarray(getattr(self, k), dtype=str) for k in _STRINGS})
        return path

    @classmethod
    def load_fixture(cls, path: str | Path) -> "TestWindows":
        d = read_npz(path, TESTSET_FORMAT)
        features = dequantize_series(d["first"], d["delta"], d["step"])
        return cls(features=features, bps=d["bps"].astype(np.float32),
                   **{k: d[k].astype(np.float32) for k in _ARRAYS[2:]}, **{k: list(d[k]) for k in _STRINGS},
                   data_dir=None, source=f"fixture {Path(path).name}")
