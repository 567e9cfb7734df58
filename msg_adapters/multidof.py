"""numpy <-> trajectory_msgs/MultiDOFJointTrajectory, and the predicted-obstacles contract.

Arrays: ``transforms (K, T, 7)`` ``[x, y, z, qx, qy, qz, qw]`` for K named
"joints" over T points (point i at ``time_from_start = i * dt``);
``velocities`` / ``accelerations`` ``(K, T, 6)`` are Twists ``[linear xyz,
angular xyz]``.  A message either has them at every point (K each) or at none.

Predicted obstacles (topic ``predicted_obstacles``, predictor -> planner; this
is the package's public contract, other predictors may publish it):

- one "joint" per moving counterpart, named ``person_<track id>`` (the id of
  the counterpart in ``obstacle_poses``, an integer);
- point i is the prediction ``header.stamp + i * dt`` (the publisher stamps the
  header with the time of the first predicted step);
- ``transforms[k]``: the predicted mean position (x, y; z = 0, identity
  rotation; readers ignore z and the rotation);
- ``velocities[k].linear``: finite-difference velocity of the means in m/s
  (``np.gradient`` over the points; zero for a single point), angular = 0;
- ``accelerations[k].linear``: NOT an acceleration but ``(var_x, var_y,
  cov_xy)`` in m^2, the Gaussian spread of that step, angular = 0; a
  point-only prediction has zero spread (or omits accelerations entirely).
  A spread must be a covariance: ``var >= 0`` and ``cov_xy^2 <= var_x * var_y
  * (1 + 1e-6)``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, Twist, Vector3
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from dechoi_ros.errors import MessageError
from msg_adapters.joints import check_times
from msg_adapters.stamps import (check_names, duration_to_ns, finite_array, make_header, ns_to_duration,
                                 positive_scalar, seconds_to_ns, unit_quaternions)

PERSON_PREFIX = "person_"
_PERSON_NAME = re.compile(r"person_(-?[0-9]+)")
_COV_REL_TOL = 1e-6
_COV_ABS_TOL = 1e-18  # m^4: lets cov_xy round-off through when both variances are 0


@dataclass(frozen=True)
class MultiDOF:
    """The arrays of a MultiDOFJointTrajectory (see the module docstring for shapes)."""

    transforms: np.ndarray            # (K, T, 7)
    names: list[str]                  # K
    times: np.ndarray                 # (T,) seconds from the header stamp
    velocities: np.ndarray | None     # (K, T, 6)
    accelerations: np.ndarray | None  # (K, T, 6)


def _transform(row: np.ndarray) -> Transform:
    return Transform(translation=Vector3(x=float(row[0]), y=float(row[1]), z=float(row[2])),
                     rotation=Quaternion(x=float(row[3]), y=float(row[4]), z=float(row[5]), w=float(row[6])))


def _twist(row: np.ndarray) -> Twist:
    return Twist(linear=Vector3(x=float(row[0]), y=float(row[1]), z=float(row[2])),
                 angular=Vector3(x=float(row[3]), y=float(row[4]), z=float(row[5])))


def array_to_multidof(transforms, joint_names: list[str], dt: float, frame_id: str,
                      stamp: Time | float | None = None, velocities=None,
                      accelerations=None) -> MultiDOFJointTrajectory:
    """A MultiDOFJointTrajectory of K joints over T points (``time_from_start = i * dt``)."""
    tf = finite_array(transforms, "transforms", (None, None, 7))
    k, t = tf.shape[:2]
    names = check_names(joint_names, "joint_names", expected_count=k)
    tf = np.concatenate([tf[..., :3], unit_quaternions(tf[..., 3:], "transforms")], axis=-1)
    twists = {}
    for key, value in (("velocities", velocities), ("accelerations", accelerations)):
        if value is not None:
            twists[key] = finite_array(value, key, (k, t, 6))
    dt = positive_scalar(dt, "dt")
    msg = MultiDOFJointTrajectory(header=make_header(frame_id, stamp), joint_names=names)
    for i in range(t):
        point = MultiDOFJointTrajectoryPoint(transforms=[_transform(tf[j, i]) for j in range(k)],
                                             time_from_start=ns_to_duration(seconds_to_ns(i * dt), "time_from_start"))
        if "velocities" in twists:
            point.velocities = [_twist(twists["velocities"][j, i]) for j in range(k)]
        if "accelerations" in twists:
            point.accelerations = [_twist(twists["accelerations"][j, i]) for j in range(k)]
        msg.points.append(point)
    return msg


def _finite_block(values: np.ndarray, field: str, parts: tuple[str, ...]) -> None:
    """Raise naming ``field[i][j].part`` for the first non-finite entry of a ``(T, K, C)`` block."""
    bad = ~np.isfinite(values)
    if bad.any():
        i, j, c = np.argwhere(bad)[0]
        raise MessageError(f"{field.format(i=i, j=j)}.{parts[c]} must be finite, got {values[i, j, c]}")


_TF_PARTS = tuple(f"translation.{a}" for a in "xyz") + tuple(f"rotation.{a}" for a in "xyzw")
_TWIST_PARTS = tuple(f"linear.{a}" for a in "xyz") + tuple(f"angular.{a}" for a in "xyz")


def _twists(msg: MultiDOFJointTrajectory, key: str, k: int) -> np.ndarray | None:
    counts = [len(getattr(p, key)) for p in msg.points]
    if not counts or all(c == 0 for c in counts):
        return None
    for i, c in enumerate(counts):
        if c != k:
            raise MessageError(f"MultiDOFJointTrajectory.points[{i}].{key} has {c} entries, expected {k} "
                               f"(one per joint, at every point or at none)")
    values = np.array([[[v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z]
                        for v in getattr(p, key)] for p in msg.points], dtype=np.float64)
    _finite_block(values, f"MultiDOFJointTrajectory.points[{{i}}].{key}[{{j}}]", _TWIST_PARTS)
    return values.transpose(1, 0, 2).copy()


def multidof_to_array(msg: MultiDOFJointTrajectory) -> MultiDOF:
    """The arrays of a MultiDOFJointTrajectory.

    Strict: K transforms at every point, twists at every point or none, unique names, finite values,
    strictly increasing times.
    """
    names = check_names(list(msg.joint_names), "MultiDOFJointTrajectory.joint_names")
    k = len(names)
    ns = []
    for i, point in enumerate(msg.points):
        if len(point.transforms) != k:
            raise MessageError(f"MultiDOFJointTrajectory.points[{i}].transforms has {len(point.transforms)} entries, "
                               f"expected {k} (one per joint name)")
        ns.append(duration_to_ns(point.time_from_start, f"MultiDOFJointTrajectory.points[{i}].time_from_start"))
    times = check_times(ns, "MultiDOFJointTrajectory.points")
    values = np.array([[[f.translation.x, f.translation.y, f.translation.z,
                         f.rotation.x, f.rotation.y, f.rotation.z, f.rotation.w] for f in p.transforms]
                       for p in msg.points], dtype=np.float64).reshape(len(msg.points), k, 7)
    _finite_block(values, "MultiDOFJointTrajectory.points[{i}].transforms[{j}]", _TF_PARTS)
    norm = np.linalg.norm(values[..., 3:], axis=-1)
    if not np.all(norm > 1e-12):
        i, j = np.argwhere(~(norm > 1e-12))[0]
        raise MessageError(f"MultiDOFJointTrajectory.points[{i}].transforms[{j}].rotation quaternion has zero norm")
    values[..., 3:] /= norm[..., None]
    return MultiDOF(transforms=values.transpose(1, 0, 2).copy(), names=names, times=times,
                    velocities=_twists(msg, "velocities", k), accelerations=_twists(msg, "accelerations", k))


# ---- predicted obstacles -------------------------------------------------------------------------
def _check_covariances(var_x: np.ndarray, var_y: np.ndarray, cov_xy: np.ndarray, field: str) -> None:
    """Raise naming ``field`` (formatted with k, i) at the first spread that is not a covariance."""
    bad = (var_x < 0) | (var_y < 0) | (cov_xy**2 > var_x * var_y * (1 + _COV_REL_TOL) + _COV_ABS_TOL)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise MessageError(f"{field.format(k=k, i=i)} (var_x, var_y, cov_xy) = "
                           f"({var_x[k, i]:.6g}, {var_y[k, i]:.6g}, {cov_xy[k, i]:.6g}) is not a covariance "
                           f"(needs var >= 0 and cov_xy^2 <= var_x * var_y)")


def person_name(track_id: int) -> str:
    """The joint name of a counterpart: ``person_<track id>``."""
    return f"{PERSON_PREFIX}{int(track_id)}"


def predictions_to_multidof(means, covs, ids: list[int], dt: float, frame_id: str,
                            stamp: Time | float | None = None) -> MultiDOFJointTrajectory:
    """The predicted-obstacles message (module docstring) of ``means (K, P, 2)`` and ``covs (K, P, 2, 2)`` or None."""
    m = finite_array(means, "means", (None, None, 2))
    k, p = m.shape[:2]
    if isinstance(ids, (str, bytes)) or len(ids) != k:
        raise MessageError(f"ids has {len(ids)} entries, expected {k} (one per track in means)")
    for i, track in enumerate(ids):
        if isinstance(track, bool) or not isinstance(track, (int, np.integer)):
            raise MessageError(f"ids[{i}] must be an int track id, got {track!r}")
    names = check_names([person_name(i) for i in ids], "ids")
    dt = positive_scalar(dt, "dt")
    acc = np.zeros((k, p, 6))
    if covs is not None:
        c = finite_array(covs, "covs", (k, p, 2, 2))
        asym = np.abs(c[..., 0, 1] - c[..., 1, 0]) > 1e-9 * max(1.0, np.abs(c).max(initial=0.0))
        if asym.any():
            kk, ii = np.argwhere(asym)[0]
            raise MessageError(f"covs[{kk}][{ii}] is not symmetric: [0, 1] = {c[kk, ii, 0, 1]:.6g}, "
                               f"[1, 0] = {c[kk, ii, 1, 0]:.6g}")
        _check_covariances(c[..., 0, 0], c[..., 1, 1], c[..., 0, 1], "covs[{k}][{i}]")
        acc[..., 0], acc[..., 1], acc[..., 2] = c[..., 0, 0], c[..., 1, 1], c[..., 0, 1]
    tf = np.zeros((k, p, 7))
    tf[..., :2], tf[..., 6] = m, 1.0
    vel = np.zeros((k, p, 6))
    if p > 1:
        vel[..., :2] = np.gradient(m, dt, axis=1)
    return array_to_multidof(tf, names, dt, frame_id, stamp, velocities=vel, accelerations=acc)


def multidof_to_predictions(msg: MultiDOFJointTrajectory) -> tuple[list[int], np.ndarray, np.ndarray]:
    """``(ids, means (K, P, 2), covs (K, P, 2, 2))`` of a predicted-obstacles message (module docstring)."""
    data = multidof_to_array(msg)
    ids = []
    for j, name in enumerate(data.names):
        match = _PERSON_NAME.fullmatch(name)
        if match is None:
            raise MessageError(f"MultiDOFJointTrajectory.joint_names[{j}] is {name!r}, "
                               f"expected person_<integer track id>")
        ids.append(int(match.group(1)))
    if len(set(ids)) != len(ids):
        raise MessageError("MultiDOFJointTrajectory.joint_names name one track id twice")
    k, p = data.transforms.shape[:2]
    means = data.transforms[..., :2].copy()
    covs = np.zeros((k, p, 2, 2))
    if data.accelerations is not None:
        a = data.accelerations
        _check_covariances(a[..., 0], a[..., 1], a[..., 2], "MultiDOFJointTrajectory.points[{i}].accelerations[{k}]")
        covs[..., 0, 0], covs[..., 1, 1] = a[..., 0], a[..., 1]
        covs[..., 0, 1] = covs[..., 1, 0] = a[..., 2]
    return ids, means, covs
