"""Condition matching: how well a prediction honours the start and goal object positions."""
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
