"""Shape checks shared by the metric functions, raising one-line DechoiErrors."""
from __future__ import annotations

import numpy as np

from dechoi_ros.errors import DechoiError


def as_array(value: object, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return ``value`` as a float64 array, checking its shape (``None`` = any size)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise DechoiError(f"{name}: expected shape {want}, got {arr.shape}")
    return arr


def same_shape(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    """Raise unless ``a`` and ``b`` have the same shape."""
    if a.shape != b.shape:
        raise DechoiError(f"{name_a} has shape {a.shape} but {name_b} has shape {b.shape}")
