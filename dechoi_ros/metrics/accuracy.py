"""Differences from the ground truth: MPJPE, root and object translation, object rotation."""
from __future__ import annotations

import numpy as np

from dechoi_ros.body.skeleton import NUM_JOINTS, PELVIS
from dechoi_ros.metrics._checks import as_array, same_shape


def mpjpe(pred_joints: np.ndarray, gt_joints: np.ndarray) -> float:
    """Root-relative mean per-joint position error (m) over (T, 24, 3) joints.

    ``MPJPE = mean_{t, j} ||(p_tj - p_t0) - (g_tj - g_t0)||`` with joint 0 the pelvis, so a
    global translation of the prediction does not change it (CHOIS ``mpjpe``).
    """
    pred = as_array(pred_joints, "pred_joints", (None, NUM_JOINTS, 3))
    gt = as_array(gt_joints, "gt_joints", (None, NUM_JOINTS, 3))
    same_shape(pred, gt, "pred_joints", "gt_joints")
    rel_p = pred - pred[:, PELVIS:PELVIS + 1]
    rel_g = gt - gt[:, PELVIS:PELVIS + 1]
    return float(np.linalg.norm(rel_p - rel_g, axis=-1).mean())


def _mean_distance(pred: np.ndarray, gt: np.ndarray, name: str) -> float:
    p = as_array(pred, f"pred_{name}", (None, 3))
    g = as_array(gt, f"gt_{name}", (None, 3))
    same_shape(p, g, f"pred_{name}", f"gt_{name}")
    return float(np.linalg.norm(p - g, axis=-1).mean())


def root_translation_error(pred_root: np.ndarray, gt_root: np.ndarray) -> float:
    """T_root (m): ``mean_t ||r_pred[t] - r_gt[t]||`` of root (pelvis) positions (T, 3)."""
    return _mean_distance(pred_root, gt_root, "root")


def object_translation_error(pred_obj_pos: np.ndarray, gt_obj_pos: np.ndarray) -> float:
    """T_obj (m): ``mean_t ||c_pred[t] - c_gt[t]||`` of object positions (T, 3).

    CHOIS computes it on the object centroid (centre of mass of the vertices), which is
    what :func:`dechoi_ros.metrics.sequence.evaluate_sequence` passes.
    """
    return _mean_distance(pred_obj_pos, gt_obj_pos, "obj_pos")


def object_rotation_error(pred_rot: np.ndarray, gt_rot: np.ndarray) -> float:
    """O_obj (unitless): ``mean_t ||R_pred[t] R_gt[t]^T - I||_F`` over (T, 3, 3) rotations.

    For a relative rotation by angle theta this is
    ``sqrt(6 - 2 tr(R)) = sqrt(2) sqrt(3 - tr R) = 2 sqrt(2) |sin(theta / 2)|``, in [0, 2 sqrt 2].
    (CHOIS uses ``inv(R_gt)``, equal to ``R_gt^T`` for rotations.)
    """
    rp = as_array(pred_rot, "pred_rot", (None, 3, 3))
    rg = as_array(gt_rot, "gt_rot", (None, 3, 3))
    same_shape(rp, rg, "pred_rot", "gt_rot")
    rel = np.einsum("tij,tkj->tik", rp, rg) - np.eye(3)
    return float(np.sqrt(np.square(rel).sum(axis=(1, 2))).mean())
