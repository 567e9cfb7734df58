"""Feature-space metrics of a motion-text evaluator (Guo et al. 2022 protocol)."""
from __future__ import annotations

import warnings

import numpy as np
from scipy import linalg

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics._checks import as_array, same_shape

R_PREC_BATCH = 32
R_PREC_TOP_K = 3
DIVERSITY_PAIRS = 300


def r_precision(text_emb: np.ndarray, motion_emb: np.ndarray, top_k: int = R_PREC_TOP_K,
                batch_size: int = R_PREC_BATCH, seed: int = 0) -> float:
    """R-precision (top-k): how often a motion ranks in the top k for its own text.

    Pairs (text_i, motion_i) of shape (N, D) are shuffled with ``seed`` and split into
    batches of ``batch_size`` (32); an incomplete last batch is dropped, as Guo et al.'s
    loader does (a single batch of N is used when N < batch_size). In each batch the
    motions are ranked by Euclidean distance to each text; the score is the fraction of
    texts whose own motion has fewer than ``top_k`` other motions at least as close. Ties
    count against the match, so collapsed (identical) motion features score 0, not 1.
    Chance level is ``top_k / batch_size`` (3/32 by default).
    """
    text = as_array(text_emb, "text_emb", (None, None))
    motion = as_array(motion_emb, "motion_emb", (None, None))
    same_shape(text, motion, "text_emb", "motion_emb")
    num = text.shape[0]
    if num < 2 or top_k < 1:
        raise DechoiError(f"r_precision: need at least 2 pairs and top_k >= 1, got N={num}, top_k={top_k}")
    bsz = min(batch_size, num)
    order = np.random.default_rng(seed).permutation(num)[: (num // bsz) * bsz].reshape(-1, bsz)
    t, m = text[order], motion[order]  # (nb, B, D)
    sq = (np.square(t).sum(-1)[:, :, None] + np.square(m).sum(-1)[:, None, :]
          - 2.0 * np.einsum("bid,bjd->bij", t, m))  # squared distances, (nb, B, B)
    own = np.diagonal(sq, axis1=1, axis2=2)[:, :, None]
    ahead = (sq <= own).sum(axis=-1) - 1  # other motions at least as close as the matching one
    return float((ahead < top_k).mean())


def fid(features_a: np.ndarray, features_b: np.ndarray, eps: float = 1e-6) -> float:
    """Frechet distance between Gaussians fitted to two feature sets (N_a, D), (N_b, D).

    ``FID = ||mu_a - mu_b||^2 + tr(S_a) + tr(S_b) - 2 tr(sqrtm(S_a S_b))`` with sample
    covariances (``np.cov``, N - 1). If ``sqrtm`` is not finite (or scipy warns that the
    product is singular), ``eps * I`` is added to both covariances, as in the reference
    implementation; the real part of the square root is used.
    """
    a = as_array(features_a, "features_a", (None, None))
    b = as_array(features_b, "features_b", (None, a.shape[1]))
    if a.shape[0] < 2 or b.shape[0] < 2:
        raise DechoiError(f"fid: need at least 2 samples per set, got {a.shape[0]} and {b.shape[0]}")
    mu_a, mu_b = a.mean(0), b.mean(0)
    cov_a = np.atleast_2d(np.cov(a, rowvar=False))
    cov_b = np.atleast_2d(np.cov(b, rowvar=False))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", linalg.LinAlgWarning)
        covmean = linalg.sqrtm(cov_a @ cov_b)
    if caught or not np.all(np.isfinite(covmean)):  # singular product: regularise
        offset = np.eye(cov_a.shape[0]) * eps
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", linalg.LinAlgWarning)
            covmean = linalg.sqrtm((cov_a + offset) @ (cov_b + offset))
    diff = mu_a - mu_b
    value = diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2.0 * np.trace(np.real(covmean))
    return float(value)


def diversity(features: np.ndarray, num_pairs: int = DIVERSITY_PAIRS, seed: int = 0) -> float:
    """DIV: mean Euclidean distance between ``num_pairs`` random pairs of features (N, D).

    Two index sets of size ``num_pairs`` are drawn with ``seed`` (without replacement when
    N >= num_pairs, as Guo et al.; with replacement otherwise) and paired element-wise.
    """
    f = as_array(features, "features", (None, None))
    num = f.shape[0]
    if num < 2 or num_pairs < 1:
        raise DechoiError(f"diversity: need at least 2 features and 1 pair, got N={num}, pairs={num_pairs}")
    rng = np.random.default_rng(seed)
    replace = num < num_pairs
    first = rng.choice(num, num_pairs, replace=replace)
    second = rng.choice(num, num_pairs, replace=replace)
    return float(np.linalg.norm(f[first] - f[second], axis=-1).mean())
