"""Human body pose <-> sensor_msgs/JointState and trajectory_msgs/JointTrajectory.

Naming (DESIGN.md, "ROS 2 interface"): each of the 22 SMPL-X body joints
(:data:`BODY_JOINTS`, pelvis first) has three "joints" ``<joint>_rx``,
``<joint>_ry``, ``<joint>_rz``: the components of its axis-angle rotation in
radians.  ``pelvis_r*`` is the global root orientation (SMPL-X
``root_orient``); the others are local to their parent (SMPL-X ``pose_body``).
An array ``(22, 3)`` row j is joint j; flattened ``(66,)`` it is in
:data:`JOINT_STATE_NAMES` order.

Reading is strict, because a silently dropped or misnamed joint would move a
limb: every one of the 66 names exactly once (any order), no other names,
lengths that match, finite values.  Trajectory velocities are finite
differences of the axis-angle components (``np.gradient`` in time, central
inside, one-sided at the ends): that is the true angular velocity only for
small rotations or a fixed axis, and it jumps where an axis-angle wraps
around pi; a consumer wanting exact angular velocities should differentiate
rotations itself.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from dechoi_ros.body.skeleton import JOINT_NAMES, NUM_ROT_JOINTS
from dechoi_ros.errors import MessageError
from msg_adapters.stamps import (check_names, duration_to_ns, finite_array, float_sequence, make_header,
                                 ns_to_duration, positive_scalar, seconds_to_ns)

BODY_JOINTS: tuple[str, ...] = tuple(JOINT_NAMES[:NUM_ROT_JOINTS])
JOINT_STATE_NAMES: tuple[str, ...] = tuple(f"{j}_{axis}" for j in BODY_JOINTS for axis in ("rx", "ry", "rz"))
_INDEX = {name: i for i, name in enumerate(JOINT_STATE_NAMES)}


def _listing(names) -> str:
    names = list(names)
    head = ", ".join(repr(n) for n in names[:3])
    return head + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def name_order(names, field: str) -> np.ndarray:
    """Index into ``names`` of each of the 66 :data:`JOINT_STATE_NAMES` (strict: all present, no others)."""
    names = check_names(names, field)
    present = set(names)
    missing = [n for n in JOINT_STATE_NAMES if n not in present]
    if missing:
        raise MessageError(f"{field} is missing {len(missing)} joint names: {_listing(missing)}")
    unknown = [n for n in names if n not in _INDEX]
    if unknown:
        raise MessageError(f"{field} has unknown joint names: {_listing(unknown)}")
    where = {n: i for i, n in enumerate(names)}
    return np.array([where[n] for n in JOINT_STATE_NAMES], dtype=np.int64)


def _check_values(values, names: list[str], field: str, allow_empty: bool) -> np.ndarray | None:
    """A float array of len(names) (or None when empty and allowed); non-finite entries are named by joint."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0 and allow_empty:
        return None
    if values.shape != (len(names),):
        raise MessageError(f"{field} has {values.size} values but there are {len(names)} names")
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        raise MessageError(f"{field}[{i}] ({names[i]!r}) must be finite, got {values[i]}")
    return values


def as_axis_angles(aa, field: str = "axis_angles", leading: tuple[int | None, ...] = ()) -> np.ndarray:
    """``(..., 22, 3)`` or ``(..., 66)`` axis-angles -> finite ``(..., 22, 3)``."""
    arr = finite_array(aa, field)
    lead = len(leading)
    if arr.shape[lead:] == (NUM_ROT_JOINTS * 3,):
        arr = arr.reshape(*arr.shape[:lead], NUM_ROT_JOINTS, 3)
    if arr.ndim != lead + 2 or arr.shape[lead:] != (NUM_ROT_JOINTS, 3) or any(
            w is not None and w != n for w, n in zip(leading, arr.shape)):
        lead_s = "".join(("N" if w is None else str(w)) + ", " for w in leading)
        raise MessageError(f"{field} has shape {arr.shape}, expected ({lead_s}22, 3) or ({lead_s}66)")
    return arr


def axis_angles_to_joint_state(aa, stamp: Time | float | None = None, frame_id: str = "") -> JointState:
    """A JointState of one body pose ``(22, 3)`` / ``(66,)``: position filled, velocity and effort empty."""
    arr = as_axis_angles(aa)
    return JointState(header=make_header(frame_id, stamp), name=list(JOINT_STATE_NAMES),
                      position=float_sequence(arr))


def joint_state_to_axis_angles(msg: JointState) -> np.ndarray:
    """``(22, 3)`` axis-angles of a JointState (names in any order; strict, see the module docstring)."""
    order = name_order(msg.name, "JointState.name")
    names = list(msg.name)
    position = _check_values(msg.position, names, "JointState.position", allow_empty=False)
    _check_values(msg.velocity, names, "JointState.velocity", allow_empty=True)
    _check_values(msg.effort, names, "JointState.effort", allow_empty=True)
    return position[order].reshape(NUM_ROT_JOINTS, 3)


def axis_angles_to_joint_trajectory(aa, fps: float, frame_id: str, stamp: Time | float | None = None,
                                    velocities: bool = True) -> JointTrajectory:
    """A JointTrajectory of ``(T, 22, 3)`` (or ``(T, 66)``) axis-angles, point i at ``i / fps``.

    With ``velocities`` each point carries finite-difference rates (rad/s, approximate: module docstring).
    """
    arr = as_axis_angles(aa, leading=(None,)).reshape(-1, NUM_ROT_JOINTS * 3)
    fps = positive_scalar(fps, "fps")
    vel = None
    if velocities:
        vel = np.gradient(arr, 1.0 / fps, axis=0) if len(arr) > 1 else np.zeros_like(arr)
    msg = JointTrajectory(header=make_header(frame_id, stamp), joint_names=list(JOINT_STATE_NAMES))
    for i, row in enumerate(arr):
        point = JointTrajectoryPoint(positions=float_sequence(row),
                                     time_from_start=ns_to_duration(seconds_to_ns(i / fps), "time_from_start"))
        if vel is not None:
            point.velocities = float_sequence(vel[i])
        msg.points.append(point)
    return msg


def check_times(ns: list[int], field: str) -> np.ndarray:
    """``(T,)`` seconds of integer-nanosecond times that must be >= 0 and strictly increasing."""
    t = np.array(ns, dtype=np.int64)
    if t.size and t[0] < 0:
        raise MessageError(f"{field}[0].time_from_start must not be negative, got {t[0] * 1e-9} s")
    steps = np.diff(t)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        raise MessageError(f"{field}[{i}].time_from_start ({t[i] * 1e-9} s) is not after the previous point's "
                           f"({t[i - 1] * 1e-9} s): times must be strictly increasing")
    return t * 1e-9


def joint_trajectory_to_axis_angles(msg: JointTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """``(axis-angles (T, 22, 3), times (T,) seconds from start)`` of a JointTrajectory (strict)."""
    order = name_order(msg.joint_names, "JointTrajectory.joint_names")
    names = list(msg.joint_names)
    out = np.zeros((len(msg.points), NUM_ROT_JOINTS * 3))
    ns = []
    for i, point in enumerate(msg.points):
        field = f"JointTrajectory.points[{i}]"
        out[i] = _check_values(point.positions, names, field + ".positions", allow_empty=False)[order]
        for part in ("velocities", "accelerations", "effort"):
            _check_values(getattr(point, part), names, f"{field}.{part}", allow_empty=True)
        ns.append(duration_to_ns(point.time_from_start, field + ".time_from_start"))
    return out.reshape(-1, NUM_ROT_JOINTS, 3), check_times(ns, "JointTrajectory.points")
