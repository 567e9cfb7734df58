"""geometry_msgs Pose / PoseStamped / PoseArray <-> numpy.

A pose array is ``(7,)`` ``[x, y, z, qx, qy, qz, qw]``: quaternions in ROS order
(scalar last, as scipy's ``Rotation.from_quat``).  Reading a message normalizes
its quaternion (publishers often send slightly non-unit ones) and rejects a
zero-norm one; writing one normalizes too, so messages always carry unit
quaternions.  Nothing non-finite enters or leaves a message.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion
from scipy.spatial.transform import Rotation

from dechoi_ros.errors import MessageError
from msg_adapters.stamps import finite_array, make_header, unit_quaternions

IDENTITY_QUATERNION = np.array([0.0, 0.0, 0.0, 1.0])


def _pose_values(pose: Pose) -> list[float]:
    p, q = pose.position, pose.orientation
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]


def _check_pose_values(values: np.ndarray, field: str) -> np.ndarray:
    """(N, 7) raw pose values -> finite, unit-quaternion poses; errors name ``field[i].position/orientation``."""
    bad = ~np.isfinite(values)
    if bad.any():
        i, c = np.argwhere(bad)[0]
        part = ("position." + "xyz"[c]) if c < 3 else ("orientation." + "xyzw"[c - 3])
        raise MessageError(f"{field.format(i=i)}.{part} must be finite, got {values[i, c]}")
    norm = np.linalg.norm(values[:, 3:], axis=1)
    zero = ~(norm > 1e-12)
    if zero.any():
        i = int(np.argmax(zero))
        raise MessageError(f"{field.format(i=i)}.orientation quaternion has zero norm")
    out = values.copy()
    out[:, 3:] /= norm[:, None]
    return out


def pose_to_array(pose: Pose, field: str = "pose") -> np.ndarray:
    """``(7,)`` ``[x, y, z, qx, qy, qz, qw]`` of a Pose, quaternion normalized."""
    return _check_pose_values(np.array([_pose_values(pose)], dtype=np.float64), field)[0]


def _pose_from_row(row: np.ndarray) -> Pose:
    return Pose(position=Point(x=float(row[0]), y=float(row[1]), z=float(row[2])),
                orientation=Quaternion(x=float(row[3]), y=float(row[4]), z=float(row[5]), w=float(row[6])))


def _check_pose_rows(a, field: str) -> np.ndarray:
    a = finite_array(a, field, (None, 7))
    return np.concatenate([a[:, :3], unit_quaternions(a[:, 3:], field)], axis=1)


def array_to_pose(a, field: str = "pose") -> Pose:
    """A Pose of a ``(7,)`` array ``[x, y, z, qx, qy, qz, qw]`` (quaternion normalized)."""
    row = finite_array(a, field, (7,))
    return _pose_from_row(_check_pose_rows(row[None], field)[0])


def pose_to_position_rotation(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """``(position (3,), rotation matrix (3, 3))`` of a Pose: the form the library's maths uses."""
    a = pose_to_array(pose)
    return a[:3].copy(), Rotation.from_quat(a[3:]).as_matrix()


def rotation_to_quaternion(rotation, field: str = "rotation") -> np.ndarray:
    """``(4,)`` unit quaternion (x, y, z, w) of a ``(3, 3)`` rotation matrix or a ``(3,)`` axis-angle (radians).

    A matrix must be a proper rotation (orthonormal within 1e-4, determinant +1): a scaled or
    mirrored matrix would silently turn into some other rotation.
    """
    r = finite_array(rotation, field)
    if r.shape == (3,):
        return Rotation.from_rotvec(r).as_quat()
    if r.shape == (3, 3):
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-4 or np.linalg.det(r) < 0:
            raise MessageError(f"{field} is not a rotation matrix (orthonormal, determinant +1)")
        return Rotation.from_matrix(r).as_quat()
    raise MessageError(f"{field} has shape {r.shape}, expected (3, 3) matrix or (3,) axis-angle")


def position_rotation_to_pose(position, rotation) -> Pose:
    """A Pose from a ``(3,)`` position and a ``(3, 3)`` rotation matrix or ``(3,)`` axis-angle."""
    p = finite_array(position, "position", (3,))
    return _pose_from_row(np.concatenate([p, rotation_to_quaternion(rotation)]))


def pose_stamped_to_array(msg: PoseStamped) -> np.ndarray:
    """``(7,)`` pose of a PoseStamped (header not read: use :func:`~msg_adapters.stamps.stamp_key`)."""
    return pose_to_array(msg.pose, "PoseStamped.pose")


def array_to_pose_stamped(a, frame_id: str, stamp: Time | float | None = None) -> PoseStamped:
    """A PoseStamped of a ``(7,)`` pose in ``frame_id`` at ``stamp`` (Time, float seconds or None = 0)."""
    return PoseStamped(header=make_header(frame_id, stamp), pose=array_to_pose(a))


def poses_to_array(poses, field: str = "poses") -> np.ndarray:
    """``(N, 7)`` of a sequence of Pose messages (``(0, 7)`` when empty).

    Errors name ``field[i]``, or ``field`` formatted with ``i`` when it holds ``{i}``.
    """
    values = np.array([_pose_values(p) for p in poses], dtype=np.float64).reshape(-1, 7)
    return _check_pose_values(values, field if "{i}" in field else field + "[{i}]")


def pose_array_to_array(msg: PoseArray) -> np.ndarray:
    """``(N, 7)`` poses of a PoseArray (``(0, 7)`` when it is empty), quaternions normalized."""
    return poses_to_array(msg.poses, "PoseArray.poses")


def positions_to_poses(a, field: str) -> np.ndarray:
    """``(N, 7)``, ``(N, 3)`` or ``(N, 2)`` -> ``(N, 7)``: missing z = 0, missing quaternion = identity."""
    a = finite_array(a, field)
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, 7)
    if a.ndim != 2 or a.shape[1] not in (2, 3, 7):
        raise MessageError(f"{field} has shape {a.shape}, expected (N, 7), (N, 3) or (N, 2)")
    n = a.shape[0]
    if a.shape[1] == 7:
        return _check_pose_rows(a, field)
    out = np.zeros((n, 7))
    out[:, : a.shape[1]] = a
    out[:, 3:] = IDENTITY_QUATERNION
    return out


def array_to_pose_array(a, frame_id: str, stamp: Time | float | None = None) -> PoseArray:
    """A PoseArray of ``(N, 7)`` poses or ``(N, 3)`` / ``(N, 2)`` positions (z = 0, identity rotation)."""
    rows = positions_to_poses(a, "poses")
    return PoseArray(header=make_header(frame_id, stamp), poses=[_pose_from_row(r) for r in rows])
