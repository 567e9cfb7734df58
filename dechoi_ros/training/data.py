"""The trainer's view of a dataset folder: train/validation windows, statistics, instructions.

Training reads every stride-30 window of the training subjects; the validation
loss uses the stride windows of the test subjects. Positions are normalised
with the training statistics (:mod:`dechoi_ros.data.normalization`), whose
affine map is handed to the generators so checkpoints can de-normalise alone.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from dechoi_ros.data.layout import FEATURE_DIM
from dechoi_ros.errors import DataFileError
from dechoi_ros.training.batches import WindowTensors


@dataclass
class TrainingData:
    train: WindowTensors
    val: WindowTensors | None
    feat_lo: torch.Tensor
    feat_hi: torch.Tensor
    meta: dict[str, Any]


def normalization_bounds(normalizer) -> tuple[torch.Tensor, torch.Tensor]:
    """The feature values that -1 and +1 de-normalise to, per channel (the generators' ``feat_lo``/``feat_hi``)."""
    lo = normalizer.denormalize(-torch.ones(FEATURE_DIM, dtype=torch.float64)).float()
    hi = normalizer.denormalize(torch.ones(FEATURE_DIM, dtype=torch.float64)).float()
    return lo, hi


def window_tensors(dataset) -> WindowTensors:
    """Training fields of a :class:`~dechoi_ros.data.dataset.WindowDataset` (already in memory there)."""
    n = len(dataset)
    cache = dataset.cache
    return WindowTensors(dataset.features.float(), dataset.bps.float(), torch.arange(n),
                         torch.as_tensor(cache["rest_offsets"], dtype=torch.float32),
                         [str(t) for t in cache["text"]])


def load_training_data(data_dir: str | Path) -> TrainingData:
    """Windows of ``data_dir`` (a FullBodyManipulation-layout folder, real or synthetic)."""
    from dechoi_ros.data.dataset import WindowDataset, load_stats
    from dechoi_ros.data.fbm_loader import split_path

    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise DataFileError(f"training data folder {data_dir} does not exist")
    stats = load_stats(data_dir)
    train = window_tensors(WindowDataset(data_dir, "train", "stride", stats))
    val = None
    if split_path(data_dir, "test").exists():
        val = window_tensors(WindowDataset(data_dir, "test", "stride", stats))
    lo, hi = normalization_bounds(stats)
    meta = {"data_dir": str(data_dir.resolve()), "train_windows": len(train),
            "val_windows": 0 if val is None else len(val),
            "train_texts": len(set(train.texts)), "train_sequences_note": "stride-30 windows of subjects 1-15",
            "val_note": "stride-30 windows of the test subjects 16-17"}
    return TrainingData(train, val, lo, hi, meta)
