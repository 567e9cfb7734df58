"""Displacement errors of trajectory predictions (the Social-GAN / Social-STGCNN convention)."""
from __future__ import annotations

import numpy as np


def ade(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Average displacement error per agent: mean over steps of ``||pred - truth||``.

    ``pred`` and ``truth`` are ``(..., T, 2)``; the result drops the last two axes.
    """
    return np.linalg.norm(np.asarray(pred) - np.asarray(truth), axis=-1).mean(-1)


def fde(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Final displacement error per agent: ``||pred[-1] - truth[-1]||``."""
    return np.linalg.norm(np.asarray(pred)[..., -1, :] - np.asarray(truth)[..., -1, :], axis=-1)


def best_of_k(samples: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent minimum ADE and FDE over ``k`` samples.

    ``samples`` ``(k, N, T, 2)``, ``truth`` ``(N, T, 2)``; returns two ``(N,)``
    arrays.  As in the reference evaluation the two minima are taken
    independently (the best-ADE sample need not be the best-FDE one).
    """
    samples = np.asarray(samples)
    truth = np.asarray(truth)[None]
    return ade(samples, truth).min(0), fde(samples, truth).min(0)
