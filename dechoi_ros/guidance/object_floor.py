"""Keep the object out of the floor after sampling: untilt it where its lowest point would sink under z = 0.

The trajectory generator's projection (:mod:`dechoi_ros.guidance.paths`) keeps the object's *centroid* no lower
than where an object in its start orientation touches the floor, but the action generator draws the object's
*rotation*, and a tall object it tilts (a clothes stand, a tripod, a floor lamp) then dips a leg or a corner
under the floor: 1,232 frames more than 1 cm under it in Table 1's 333 windows, up to 7.4 cm (issue 23), where
the ground truth has none.

Per frame, the rotation relative to the window's first frame, ``R_t``, is split into its heading (the rotation
about z nearest to it, ``Z_t``) and its tilt ``Z_t^T R_t``; the tilt is scaled down along its geodesic,
``R_t(s) = Z_t exp((1 - s) log(Z_t^T R_t))``, by the smallest ``s`` on a grid that brings the object's lowest
point to the floor. At ``s = 1`` the object stands as it started, turned to its heading, which the start pose
and the centroid projection keep on or above the floor; only if even that is under it (a centroid too low, the
TG projection off) is the centroid raised by the rest. ``s`` is dilated and smoothed over neighbouring frames,
so the correction ramps in and out instead of snapping. Frame 0 (a condition) is never changed, and frames that
are already above the floor keep their rotation bit for bit.
"""
from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

from dechoi_ros.data.features import nearest_rotation
from dechoi_ros.data.layout import OBJ_POS, OBJ_ROT
from dechoi_ros.errors import DechoiError

#: m: how far under z = 0 the lowest object point may be before the rotation is corrected
FLOOR_SLACK = 0.0
#: grid of tilt reductions tried per frame (0 = as generated, 1 = untilted)
LEVELS = 21
#: frames each side over which a correction is dilated and then averaged
RAMP = 4
#: sinking frames searched together (their candidates' heights, CHUNK x LEVELS x points, stay a few MB)
CHUNK = 16


def heading_rotation(rot: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about z nearest (Frobenius) to ``rot`` (..., 3, 3)."""
    yaw = np.arctan2(rot[..., 1, 0] - rot[..., 0, 1], rot[..., 0, 0] + rot[..., 1, 1])
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(rot.shape, dtype=np.float64)
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


#: hulls of recent point sets by their bytes' digest: an object's points are the same for every window of it
_HULLS: OrderedDict[bytes, np.ndarray] = OrderedDict()
_HULLS_KEPT = 32


def _hull(points: np.ndarray) -> np.ndarray:
    """The vertices of the points' convex hull (all the points when there is no 3D hull): every minimum of a
    linear function over the points, such as the height after a rotation, is reached at one of them. Kept for
    the last few point sets (Qhull took 2-3 ms a call, a tenth of a guided request's foot planting)."""
    if len(points) <= 64:
        return points
    points = np.ascontiguousarray(points)
    digest = hashlib.blake2b(f"{points.dtype.str}{points.shape}".encode(), digest_size=16)
    digest.update(points.tobytes())
    key = digest.digest()
    if key in _HULLS:
        _HULLS.move_to_end(key)
        return _HULLS[key]
    try:
        hull = points[ConvexHull(points).vertices]
    except (QhullError, ValueError):  # flat or degenerate point sets
        hull = points
    hull.setflags(write=False)
    _HULLS[key] = hull
    while len(_HULLS) > _HULLS_KEPT:
        _HULLS.popitem(last=False)
    return hull


def _heights(rot: np.ndarray, points_t: np.ndarray) -> np.ndarray:
    """(..., N): z of ``R p`` for rotations (..., 3, 3) and points (3, N), one BLAS matmul on the z rows."""
    rows = np.ascontiguousarray(rot[..., 2, :]).reshape(-1, 3)
    return (rows @ points_t).reshape(*rot.shape[:-2], points_t.shape[1])


def ground_object(features_metric: np.ndarray, points_centred: np.ndarray, slack: float = FLOOR_SLACK,
                  levels: int = LEVELS, ramp: int = RAMP) -> np.ndarray:
    """Features (T, 216) in metres with the object's tilt reduced where it would sink under the floor.

    ``points_centred`` (N, 3): the object's surface points in its first-frame (canonical) orientation, centred
    at the centroid (``window_sample(...)["object_points"]``; not the BPS points, which miss the bottom of
    objects taller than the BPS unit ball). See the module docstring. The heights are taken over the vertices of
    the points' convex hull (where any rotated set has its lowest point) and the tilt levels of up to ``CHUNK``
    sinking frames at once: the per-frame search over every point, the same result, 20x faster.
    """
    f = np.asarray(features_metric, np.float64).copy()
    pts = np.asarray(points_centred, np.float64)
    if f.ndim != 2 or f.shape[1] < OBJ_ROT.stop or pts.ndim != 2 or pts.shape[1] != 3:
        raise DechoiError(f"ground_object: features (T, 216) and points (N, 3) expected, got {f.shape}, {pts.shape}")
    t = len(f)
    if t < 2:
        return f
    rot = nearest_rotation(f[:, OBJ_ROT].reshape(t, 3, 3))
    centroid_z = f[:, OBJ_POS][:, 2]
    pts_t = np.ascontiguousarray(_hull(pts).T)  # the lowest point of a rotated set is one of its hull's vertices
    lowest = centroid_z + _heights(rot, pts_t).min(axis=1)  # only the z row of R p is needed
    sinking = lowest < -slack
    sinking[0] = False  # the start frame is a condition
    if not sinking.any():
        return f
    heading = heading_rotation(rot)
    tilt = Rotation.from_matrix(np.einsum("tji,tjk->tik", heading, rot)).as_rotvec()  # Z^T R
    grid = np.linspace(0.0, 1.0, max(2, int(levels)))
    need = np.zeros(t)
    for start in range(0, int(sinking.sum()), CHUNK):  # the sinking frames' grids of candidates, CHUNK at a time
        sink = np.nonzero(sinking)[0][start:start + CHUNK]
        reduced = Rotation.from_rotvec(((1.0 - grid)[None, :, None] * tilt[sink][:, None, :]).reshape(-1, 3))
        cands = heading[sink][:, None] @ reduced.as_matrix().reshape(len(sink), len(grid), 3, 3)  # (S, L, 3, 3)
        low = centroid_z[sink][:, None] + _heights(cands, pts_t).min(axis=-1)  # (S, L)
        ok = low >= -slack
        need[sink] = np.where(ok.any(axis=1), grid[ok.argmax(axis=1)], 1.0)  # the first level clearing the floor
    width = 2 * int(ramp) + 1
    s = uniform_filter1d(maximum_filter1d(need, width, mode="nearest"), width, mode="nearest")
    s = np.maximum(s, need)  # the average never undoes the correction a frame needs
    s[0] = 0.0
    changed = s > 0
    new_rot = rot.copy()
    idx = np.nonzero(changed)[0]
    new_rot[idx] = np.einsum("tij,tjk->tik", heading[idx],
                             Rotation.from_rotvec((1.0 - s[idx])[:, None] * tilt[idx]).as_matrix())
    f[idx, OBJ_ROT] = new_rot[idx].reshape(-1, 9)
    # last resort: the centroid itself too low for the untilted object
    low = centroid_z + _heights(new_rot, pts_t).min(axis=1)
    lift = np.where(np.arange(t) > 0, np.maximum(0.0, -slack - low), 0.0)
    if lift.any():
        f[:, OBJ_POS.start + 2] += lift
    return f


def ground_object_batch(features_metric: np.ndarray, points_centred: np.ndarray, **kwargs) -> np.ndarray:
    """:func:`ground_object` over a batch: features (B, T, 216), points (B, N, 3)."""
    f = np.asarray(features_metric, np.float64)
    pts = np.asarray(points_centred, np.float64)
    if f.ndim != 3 or pts.ndim != 3 or len(f) != len(pts):
        raise DechoiError(f"ground_object_batch: features (B, T, 216) and points (B, N, 3) expected, got "
                          f"{f.shape}, {pts.shape}")
    return np.stack([ground_object(f[b], pts[b], **kwargs) for b in range(len(f))])
