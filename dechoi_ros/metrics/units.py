"""Unit handling: every metric works in metres; reports follow the paper in centimetres."""
from __future__ import annotations

import numpy as np

CM_PER_M = 100.0


def to_cm(value_m: float | np.ndarray) -> float | np.ndarray:
    """Convert a distance (scalar or array) from metres to centimetres."""
    arr = np.asarray(value_m, dtype=np.float64) * CM_PER_M
    return float(arr) if arr.ndim == 0 else arr
