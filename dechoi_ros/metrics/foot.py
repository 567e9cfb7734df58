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
        from sklearn.cluster import DBSCAN  # heavy import, only when clustering

        labels = DBSCAN(eps=DBSCAN_EPS, min_samples=DBSCAN_MIN_SAMPLES).fit(static[:, None]).labels_
        medians = [np.median(static[labels == lab]) for lab in np.unique(labels) if lab >= 0]
        if medians:
            return float(min(medians))
    return float(heights.min())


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
