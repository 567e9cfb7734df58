"""Floor estimation and foot sliding, following the CHOIS evaluation code (which follows HuMoR).

Definitions (all in metres, z up):

* A toe (joints 10, 11) is *static* at frame t when ``||p[t+1] - p[t]|| < 0.005`` (3D, one
  frame at 30 fps); the last frame reuses the last displacement, as CHOIS does.
* The heights of all static toe samples (both toes pooled) are clustered in 1D with
  ``sklearn.cluster.DBSCAN(eps=0.005, min_samples=3)``; the floor is the median height of
  the cluster whose median is lowest. ``H_feet`` is that floor height relative to z = 0.
* DBSCAN noise (documented difference from CHOIS): samples DBSCAN labels as noise (-1)
  belong to no cluster and are left out. CHOIS loops over ``np.unique(labels)``, which
  includes -1, so its noise samples form one more "cluster" whose median can become the
  floor (e.g. a few low, isolated static samples).
* Fallback (documented difference from CHOIS): when there are no static samples (a window
  with no static toe, e.g. walking throughout), or DBSCAN labels every sample as noise, the
  floor is the minimum toe height over the sequence. CHOIS returns 0.0 without static
  samples, i.e. it assumes the true floor; the minimum toe height is a floor the feet
  actually reach, so it is the better estimate of a generated motion's own floor.
* Units: ``foot_sliding`` returns metres per frame; the tables show FS in **cm per frame**
  (CHOIS's code multiplies the same quantity by 1000: mm per frame).
"""
from __future__ import annotations

import numpy as np

from dechoi_ros.body.skeleton import LEFT_ANKLE, LEFT_TOE, NUM_JOINTS, RIGHT_ANKLE, RIGHT_TOE
from dechoi_ros.metrics._checks import as_array

STATIC_SPEED = 0.005  # m per frame
DBSCAN_EPS = 0.005  # m
DBSCAN_MIN_SAMPLES = 3
ANKLE_HEIGHT = 0.08  # m, H for the ankles
TOE_HEIGHT = 0.04  # m, H for the toes
#: (joint index, H) pairs the foot-sliding metric averages over.
SLIDING_JOINTS: tuple[tuple[int, float], ...] = (
    (LEFT_ANKLE, ANKLE_HEIGHT), (RIGHT_ANKLE, ANKLE_HEIGHT),
    (LEFT_TOE, TOE_HEIGHT), (RIGHT_TOE, TOE_HEIGHT),
)


def floor_height(toe_positions: np.ndarray) -> float:
    """Estimated floor height H_feet (m) from toe joints of shape (T, 2, 3).

    Static toe samples (speed below 0.005 m/frame) are clustered by height with DBSCAN
    (eps 0.005 m, min_samples 3); the floor is the lowest cluster's median. Without any
    cluster the floor is the minimum toe height (see the module docstring).
    """
    toes = as_array(toe_positions, "toe_positions", (None, 2, 3))
    if toes.shape[0] == 0:
        return float("nan")
    heights = toes[:, :, 2]  # (T, 2)
    if toes.shape[0] >= 2:
        speed = np.linalg.norm(np.diff(toes, axis=0), axis=-1)  # (T-1, 2)
        speed = np.concatenate([speed, speed[-1:]], axis=0)  # (T, 2), last frame repeated
        static = heights[speed < STATIC_SPEED]
    else:
        static = np.empty(0)
    if static.size:
        labels = dbscan_1d(static, DBSCAN_EPS, DBSCAN_MIN_SAMPLES)
        medians = [np.median(static[labels == lab]) for lab in np.unique(labels) if lab >= 0]
        if medians:
            return float(min(medians))
    return float(heights.min())


def dbscan_1d(values: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """The labels ``sklearn.cluster.DBSCAN(eps, min_samples).fit(values[:, None]).labels_`` gives, for 1D values.

    Why: the floor estimate runs on every generated window (foot planting, the metrics), and sklearn's general
    n-dimensional DBSCAN (a neighbour tree, input validation) took milliseconds for a hundred heights. In 1D a
    sort does it: a core value has at least ``min_samples`` values (itself included) within ``eps``; cores
    within ``eps`` of each other form one cluster; a non-core value within ``eps`` of a core joins that core's
    cluster, and one between two clusters joins the cluster sklearn expands first (the one whose first core in
    input order comes first, as its loop over the samples does). Labels are numbered in that order too;
    noise is -1. ``test/test_metrics_foot.py`` checks it against sklearn.
    """
    x = np.asarray(values, np.float64).reshape(-1)
    n = x.size
    labels = np.full(n, -1, np.int64)
    if n == 0:
        return labels
    order = np.argsort(x, kind="stable")
    xs = x[order]
    # neighbours within eps (inclusive, as sklearn's radius query): [lo, hi) in sorted order
    lo = np.searchsorted(xs, xs - eps, side="left")
    hi = np.searchsorted(xs, xs + eps, side="right")
    core = (hi - lo) >= min_samples
    if not core.any():
        return labels
    core_pos = np.nonzero(core)[0]
    # consecutive cores (in sorted order) closer than eps are one cluster; any core between two is consecutive
    new = np.concatenate([[True], xs[core_pos[1:]] - xs[core_pos[:-1]] > eps])
    comp_of_core = np.cumsum(new) - 1
    comps = int(comp_of_core[-1]) + 1
    seed = np.full(comps, n, np.int64)  # each cluster's first core in input order
    np.minimum.at(seed, comp_of_core, order[core_pos])
    rank = np.empty(comps, np.int64)
    rank[np.argsort(seed, kind="stable")] = np.arange(comps)  # sklearn numbers clusters in that order
    comp = np.full(n, -1, np.int64)
    comp[core_pos] = comp_of_core
    # every value: the nearest core at or before it and at or after it (sorted order), if within eps
    idx = np.arange(n)
    prev_core = np.maximum.accumulate(np.where(core, idx, -1))
    next_core = np.minimum.accumulate(np.where(core, idx, n)[::-1])[::-1]
    out = np.full(n, -1, np.int64)
    best = np.full(n, np.iinfo(np.int64).max)
    for near in (prev_core, next_core):
        ok = (near >= 0) & (near < n)
        near_c = np.where(ok, near, 0)
        ok &= np.abs(xs[near_c] - xs) <= eps
        cand = np.where(ok, comp[near_c], -1)
        better = ok & (np.where(cand >= 0, seed[np.maximum(cand, 0)], n) < best)
        out = np.where(better, cand, out)
        best = np.where(better, seed[np.maximum(cand, 0)], best)
    labels[order] = np.where(out >= 0, rank[np.maximum(out, 0)], -1)
    return labels


def foot_sliding(joints: np.ndarray, floor_z: float) -> float:
    """Foot sliding FS (m per frame; reported in cm per frame) of joints (T, 24, 3) over a floor at ``floor_z``.

    For each of the ankles (7, 8; H = 0.08 m) and toes (10, 11; H = 0.04 m), with heights
    ``z_t = p_t.z - floor_z`` and horizontal displacements ``d_t = ||p_{t+1}.xy - p_t.xy||``::

        FS_j = (1 / T) * sum_{t < T-1, z_t < H} d_t * (2 - 2 ** (z_t / H))

    and FS is the mean of FS_j over the four joints. The weight is not clipped for
    z_t < 0: it then lies in (1, 2), so a foot below the floor counts up to twice as much
    as one touching it. This is exactly CHOIS' ``compute_foot_sliding_for_smpl`` (its
    ``abs`` is a no-op because the weight is positive whenever z_t < H), divided by T
    (not T - 1) as there, without its x1000 and without mutating the input.
    """
    jp = as_array(joints, "joints", (None, NUM_JOINTS, 3))
    num_frames = jp.shape[0]
    if num_frames < 2:
        return 0.0
    idx = [j for j, _ in SLIDING_JOINTS]
    limit = np.asarray([h for _, h in SLIDING_JOINTS])  # (4,)
    feet = jp[:, idx]  # (T, 4, 3)
    z = feet[:-1, :, 2] - float(floor_z)  # (T-1, 4)
    disp = np.linalg.norm(np.diff(feet[:, :, :2], axis=0), axis=-1)  # (T-1, 4)
    weight = np.where(z < limit, 2.0 - np.exp2(np.minimum(z / limit, 1.0)), 0.0)
    per_joint = (disp * weight).sum(axis=0) / num_frames
    return float(per_joint.mean())
