"""Sanity figures every trustworthy text-motion evaluator must show on real (ground-truth) data.

* R-precision (top-3, batches of 32) of matched motion-text pairs: well above
  chance (3/32 = 0.094); it should be at least 0.7 on the test subjects.
* The same with the texts shuffled among the motions: back to chance.
* FID between two random halves of the real data (mean over splits): near 0, well below the FID of
  one half against the other half's motions with their frames shuffled in time (same sample sizes,
  so the same small-sample bias), and below FID(real, time-shuffled real).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from dechoi_ros.evaluation.embed import embed_motions, embed_texts
from dechoi_ros.evaluation.windows import EvaluatorWindows
from dechoi_ros.metrics import diversity, fid, r_precision
from dechoi_ros.metrics.features import R_PREC_BATCH, R_PREC_TOP_K
from dechoi_ros.models.evaluator import MotionTextEvaluator

CHANCE_R_PRECISION = R_PREC_TOP_K / R_PREC_BATCH


def time_shuffled(joints: np.ndarray, seed: int = 0) -> np.ndarray:
    """Every window's frames in a random order (same poses, destroyed motion)."""
    rng = np.random.default_rng(seed)
    out = np.empty_like(joints)
    for i in range(len(joints)):
        out[i] = joints[i][rng.permutation(joints.shape[1])]
    return out


def mean_r_precision(text_emb: np.ndarray, motion_emb: np.ndarray, repeats: int = 10, seed: int = 0) -> float:
    """R-precision averaged over ``repeats`` different batch shufflings (less noise on small sets)."""
    return float(np.mean([r_precision(text_emb, motion_emb, seed=seed + r) for r in range(repeats)]))


def evaluator_sanity(model: MotionTextEvaluator, windows: EvaluatorWindows, text_encoder=None, bank=None,
                     repeats: int = 10, seed: int = 0) -> dict[str, Any]:
    """The sanity figures on ``windows`` (ground-truth motions and their instructions)."""
    motion = embed_motions(model, windows.joints)
    text = embed_texts(model, windows.texts, text_encoder, bank)
    rng = np.random.default_rng(seed)
    shuffled_text = text[rng.permutation(len(text))]
    shuffled_time = embed_motions(model, time_shuffled(windows.joints, seed))
    halves, shuffled_halves = [], []
    for _ in range(repeats):  # mean over random splits: one split of a small set is noisy
        order = rng.permutation(len(motion))
        a, b = order[: len(order) // 2], order[len(order) // 2:]
        halves.append(fid(motion[a], motion[b]))
        shuffled_halves.append(fid(motion[a], shuffled_time[b]))  # same sample sizes: same small-sample bias
    return {
        "windows": len(windows),
        "chance_r_precision": CHANCE_R_PRECISION,
        "r_precision": mean_r_precision(text, motion, repeats, seed),
        "r_precision_shuffled_text": mean_r_precision(shuffled_text, motion, repeats, seed),
        "fid_half_vs_half": float(np.mean(halves)),
        "fid_half_vs_time_shuffled_half": float(np.mean(shuffled_halves)),
        "fid_real_vs_time_shuffled": fid(motion, shuffled_time),
        "diversity_real": diversity(motion, seed=seed),
    }
