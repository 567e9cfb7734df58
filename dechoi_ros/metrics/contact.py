"""Hand-object contact labels and their precision, recall, F1 and percentage (CHOIS settings).

Which object points the hands are measured to is the caller's choice. CHOIS uses the mesh
vertices. The evaluation here (:mod:`dechoi_ros.evaluation.geometry`) uses the mesh vertices
plus area-uniform surface samples, because the procedural meshes have large faces: a hand on
the middle of a face can be over 5 cm from every vertex. The tables also state ``F1_vtx``,
the F1 on the mesh vertices alone, which is much lower on these meshes.
"""
from __future__ import annotations

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics._checks import as_array

CONTACT_THRESHOLD = 0.05  # m
#: Upper bound on the elements of one broadcast difference block (memory ~ 8x bytes).
_BLOCK_ELEMENTS = 4_000_000


def hand_object_distance(hand_joints: np.ndarray, object_vertices: np.ndarray) -> np.ndarray:
    """Per frame, the smallest distance (m) from either hand joint to any object vertex.

    ``hand_joints`` is (T, H, 3) (H = 2 for the two hands), ``object_vertices`` (T, N, 3)
    in the same (world) frame. Exact brute force over blocks of frames: with two query
    points a frame, this beats building a KD-tree per frame.
    """
    hands = as_array(hand_joints, "hand_joints", (None, None, 3))
    verts = as_array(object_vertices, "object_vertices", (hands.shape[0], None, 3))
    num_frames, num_hands = hands.shape[:2]
    num_verts = verts.shape[1]
    if num_verts == 0 or num_hands == 0:
        raise DechoiError("hand_object_distance: no object vertices or no hand joints given")
    out = np.empty(num_frames)
    step = max(1, _BLOCK_ELEMENTS // (num_hands * num_verts * 3))
    for start in range(0, num_frames, step):
        h = hands[start:start + step, :, None, :]  # (b, H, 1, 3)
        v = verts[start:start + step, None, :, :]  # (b, 1, N, 3)
        diff = h - v  # (b, H, N, 3)
        sq = np.einsum("bhnk,bhnk->bhn", diff, diff)
        out[start:start + step] = np.sqrt(sq.min(axis=(1, 2)))
    return out


def contact_labels(hand_joints: np.ndarray, object_vertices: np.ndarray,
                   threshold: float = CONTACT_THRESHOLD) -> np.ndarray:
    """bool[T]: frame t is in contact when either hand joint is closer than ``threshold``
    (strictly, as in CHOIS; 5 cm by default) to the nearest object vertex at frame t."""
    return hand_object_distance(hand_joints, object_vertices) < threshold


def contact_precision_recall_f1(pred_labels: np.ndarray,
                                gt_labels: np.ndarray) -> tuple[float, float, float]:
    """Per-sequence contact (precision, recall, F1) of predicted against ground-truth labels.

    ``precision = TP / (TP + FP)``, ``recall = TP / (TP + FN)``,
    ``F1 = 2 P R / (P + R)``; each is 0 where its denominator is 0 (CHOIS convention: a
    prediction without contact has precision 0, a ground truth without contact recall 0).
    """
    pred = np.asarray(pred_labels, dtype=bool)
    gt = np.asarray(gt_labels, dtype=bool)
    if pred.shape != gt.shape or pred.ndim != 1:
        raise DechoiError(f"contact labels: expected two equal 1-D shapes, got {pred.shape} and {gt.shape}")
    tp = int(np.count_nonzero(pred & gt))
    fp = int(np.count_nonzero(pred & ~gt))
    fn = int(np.count_nonzero(~pred & gt))
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2.0 * precision * recall / (precision + recall) if precision + recall else 0.0
    return float(precision), float(recall), float(f1)


def contact_percent(labels: np.ndarray) -> float:
    """C_%: the fraction (0..1) of frames in contact; NaN for an empty sequence."""
    lab = np.asarray(labels, dtype=bool)
    return float(lab.mean()) if lab.size else float("nan")


def travel_before_contact(centroid: np.ndarray, touching: np.ndarray) -> tuple[int, float]:
    """(first frame touching or -1, the object's largest displacement (m) from its start before it).

    ``centroid`` (T, 3) is the object path and ``touching`` bool (T,) whether any body part
    touches it: an object that moves before anyone touches it reads as sliding on its own.
    """
    touching = np.asarray(touching, dtype=bool)
    first = int(np.argmax(touching)) if touching.any() else -1
    before = np.asarray(centroid, np.float64)[: first if first >= 0 else len(touching)]
    travel = float(np.linalg.norm(before - before[0], axis=-1).max()) if len(before) else 0.0
    return first, travel
