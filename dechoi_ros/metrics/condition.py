"""Condition matching: how well a prediction honours the start and goal object positions.

The start frame and the goal centroid are *conditions* of every generator here: they are
replaced into the x0 estimate at every denoising step and into the final sample, so the
delivered motions have T_s = T_e = 0 by construction (up to float round-off of the
normalisation). What the networks themselves predict for them is measured on their own
last-step x0 estimate, before that replacement (``DecHOIPipeline.generate(network_x0=...)``,
``Generator.sample(raw_x0=...)``), with the same definitions: :func:`start_end_object_errors`
gives the table's ``T_s net`` / ``T_e net`` (the path-planning network: the TG, or the
CHOIS-style network's object channels) and ``T_s AG-obj`` / ``T_e AG-obj`` (the action
generator's object-position channels).
"""
from __future__ import annotations

import numpy as np

from dechoi_ros.metrics._checks import as_array, same_shape


def start_end_object_error(pred_obj_centroid: np.ndarray,
                           gt_obj_centroid: np.ndarray) -> tuple[float, float]:
    """Return ``(T_s, T_e)`` in metres.

    ``T_s = ||c_pred[0] - c_gt[0]||`` and ``T_e = ||c_pred[T-1] - c_gt[T-1]||`` (Euclidean,
    3D) for object centroids of shape (T, 3). The start and goal are the conditions the
    generator is given, so these measure condition matching (CHOIS start/end COM error).
    """
    pred = as_array(pred_obj_centroid, "pred_obj_centroid", (None, 3))
    gt = as_array(gt_obj_centroid, "gt_obj_centroid", (None, 3))
    same_shape(pred, gt, "pred_obj_centroid", "gt_obj_centroid")
    if pred.shape[0] == 0:
        return float("nan"), float("nan")
    err = np.linalg.norm(pred[[0, -1]] - gt[[0, -1]], axis=-1)
    return float(err[0]), float(err[1])


def start_end_object_errors(pred_obj_centroid: np.ndarray, gt_obj_centroid: np.ndarray) -> np.ndarray:
    """(N, 2) ``(T_s, T_e)`` in metres of N windows: :func:`start_end_object_error` batched over
    (N, T, 3) centroids (NaN rows for T = 0)."""
    pred = as_array(pred_obj_centroid, "pred_obj_centroid", (None, None, 3))
    gt = as_array(gt_obj_centroid, "gt_obj_centroid", (None, None, 3))
    same_shape(pred, gt, "pred_obj_centroid", "gt_obj_centroid")
    if pred.shape[1] == 0:
        return np.full((pred.shape[0], 2), np.nan)
    return np.linalg.norm(pred[:, [0, -1]] - gt[:, [0, -1]], axis=-1)
