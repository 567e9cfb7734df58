"""120-frame windows of sequences.

Training uses every window at stride 30 (``mode="stride"``); evaluation uses the
first window of each test sequence (``mode="first"``). A sequence shorter than
120 frames gives one window padded by repeating its last frame (the real data
has a few short takes; the synthetic sequences are at least 120 frames long).
"""
from __future__ import annotations

import numpy as np

from dechoi_ros.data.layout import TRAIN_STRIDE, WINDOW

MODES = ("stride", "first")


def window_starts(num_frames: int, mode: str = "stride", length: int = WINDOW, stride: int = TRAIN_STRIDE) -> list[int]:
    """Start frames of the windows of a sequence."""
    if mode not in MODES:
        raise ValueError(f"unknown window mode {mode!r}; expected one of {MODES}")
    if mode == "first" or num_frames <= length:
        return [0]
    return list(range(0, num_frames - length + 1, stride))


def take_window(array: np.ndarray, start: int, length: int = WINDOW) -> np.ndarray:
    """Frames ``start:start+length`` of a per-frame array, padded with the last frame if short."""
    out = np.asarray(array)[start:start + length]
    if len(out) < length:
        pad = np.repeat(out[-1:], length - len(out), axis=0)
        out = np.concatenate([out, pad], axis=0)
    return out
