"""Per-axis min-max normalisation of the position channels to [-1, 1] (rotations untouched).

Statistics come from the training windows and are saved as json beside the
data (``normalization_stats.json``) so training, sampling and evaluation use
the same numbers.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dechoi_ros.data.layout import FEATURE_DIM, POSITION_CHANNELS
from dechoi_ros.errors import DataFileError

STATS_FILE = "normalization_stats.json"
_EPS = 1e-6


@dataclass
class Normalizer:
    """min/max per position channel (len(POSITION_CHANNELS),)."""

    minimum: np.ndarray
    maximum: np.ndarray
    channels: tuple[int, ...] = POSITION_CHANNELS
    #: sha256 of the training split file the statistics came from ("" when unknown)
    source: str = ""

    @classmethod
    def fit(cls, features: np.ndarray) -> "Normalizer":
        """Statistics over all frames of (..., 216) features."""
        flat = np.asarray(features, np.float64).reshape(-1, FEATURE_DIM)[:, list(POSITION_CHANNELS)]
        return cls(flat.min(axis=0), flat.max(axis=0))

    def _scale(self, like):
        lo = np.asarray(self.minimum, np.float64)
        rng = np.maximum(np.asarray(self.maximum, np.float64) - lo, _EPS)
        if hasattr(like, "detach"):  # torch
            import torch

            return (torch.as_tensor(lo, dtype=like.dtype, device=like.device),
                    torch.as_tensor(rng, dtype=like.dtype, device=like.device))
        return lo.astype(np.asarray(like).dtype), rng.astype(np.asarray(like).dtype)

    def normalize(self, features):
        """Position channels -> [-1, 1]; numpy or torch (..., 216), same type out."""
        lo, rng = self._scale(features)
        out = features.clone() if hasattr(features, "clone") else np.array(features, copy=True)
        ch = list(self.channels)
        out[..., ch] = 2.0 * (features[..., ch] - lo) / rng - 1.0
        return out

    def denormalize(self, features):
        """Inverse of :meth:`normalize`."""
        lo, rng = self._scale(features)
        out = features.clone() if hasattr(features, "clone") else np.array(features, copy=True)
        ch = list(self.channels)
        out[..., ch] = (features[..., ch] + 1.0) * 0.5 * rng + lo
        return out

    def save(self, path: str | Path, source: str | None = None) -> Path:
        """Write the statistics as json (atomically); ``source`` ties them to a split file's digest."""
        from dechoi_ros.io_safety import atomic_write_json

        path = Path(path)
        if path.is_dir():
            path = path / STATS_FILE
        if source is not None:
            self.source = source
        data = {"channels": list(self.channels), "min": self.minimum.tolist(), "max": self.maximum.tolist()}
        if self.source:
            data["source"] = self.source
        return atomic_write_json(path, data, indent=1)

    @classmethod
    def load(cls, path: str | Path) -> "Normalizer":
        path = Path(path)
        if path.is_dir():
            path = path / STATS_FILE
        try:
            data = json.loads(path.read_text())
            mn, mx = np.asarray(data["min"], np.float64), np.asarray(data["max"], np.float64)
            channels = tuple(int(c) for c in data["channels"])
            source = str(data.get("source", ""))
        except FileNotFoundError:
            raise DataFileError(f"{path}: normalization statistics not found") from None
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
            raise DataFileError(f"{path}: malformed normalization statistics ({err})") from None
        if channels != tuple(POSITION_CHANNELS) or mn.shape != (len(channels),) or mx.shape != mn.shape:
            raise DataFileError(f"{path}: statistics do not match the 216-d feature layout")
        if not (np.all(np.isfinite(mn)) and np.all(np.isfinite(mx))):
            raise DataFileError(f"{path}: normalization statistics have non-finite values")
        return cls(mn, mx, channels, source)
