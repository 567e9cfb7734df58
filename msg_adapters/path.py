"""numpy paths <-> nav_msgs/Path, with the time of each pose in its stamp.

Timing: ``array_to_path(..., dt=dt)`` stamps pose i at ``header.stamp + i * dt``
(rounded to the nanosecond per pose, so no error accumulates), so a consumer knows when each pose is meant to be
reached; the planner encodes the plan's start time this way, and
:func:`path_times` reads the offsets back.  Without ``dt`` every pose carries
the header stamp (offsets all 0).

Orientation: ``(T, 7)`` input keeps its quaternions.  ``(T, 2)`` / ``(T, 3)``
positions get the yaw of the path direction in the xy plane: pose i faces the
segment i -> i+1, the last pose keeps the previous yaw, a segment with no xy
length (standing still, or a vertical step) keeps the yaw before it (or takes
the first later one at the start), and a path with no xy motion at all (one
point included) gets the identity.  Missing z is 0.

Every pose's header carries the path's frame_id; when reading, a pose whose
frame_id is non-empty and differs from the path's is rejected, because its
position would be read in the wrong frame.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import Header

from dechoi_ros.errors import MessageError
from msg_adapters.poses import array_to_pose, poses_to_array, positions_to_poses
from msg_adapters.stamps import (as_time, check_frame_id, finite_array, ns_to_time, positive_scalar, seconds_to_ns,
                                 time_to_ns)

_MIN_SEGMENT = 1e-9


def path_yaws(positions: np.ndarray) -> np.ndarray | None:
    """``(T,)`` yaw of each point along the xy direction of travel (module docstring), or None if it never moves."""
    xy = np.asarray(positions, dtype=np.float64)[:, :2]
    if len(xy) < 2:
        return None
    seg = np.diff(xy, axis=0)
    valid = np.linalg.norm(seg, axis=1) > _MIN_SEGMENT
    if not valid.any():
        return None
    seg_yaw = np.arctan2(seg[:, 1], seg[:, 0])
    # carry the last valid segment's yaw forward, and the first valid one backward to the start
    idx = np.where(valid, np.arange(len(seg)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(valid))
    yaws = seg_yaw[idx]
    return np.append(yaws, yaws[-1])


def _yaw_quaternions(yaws: np.ndarray) -> np.ndarray:
    q = np.zeros((len(yaws), 4))
    q[:, 2], q[:, 3] = np.sin(yaws / 2), np.cos(yaws / 2)
    return q


def array_to_path(points, frame_id: str, stamp: Time | float | None = None, dt: float | None = None) -> Path:
    """A nav_msgs/Path of ``(T, 2) | (T, 3) | (T, 7)`` points; with ``dt`` pose i is stamped header + i * dt."""
    arr = finite_array(points, "points")
    poses = positions_to_poses(arr, "points")
    if arr.ndim == 2 and arr.shape[1] in (2, 3):
        yaws = path_yaws(poses[:, :3])
        if yaws is not None:
            poses[:, 3:] = _yaw_quaternions(yaws)
    frame_id = check_frame_id(frame_id)
    base = as_time(stamp)
    base_ns = time_to_ns(base)
    dt = 0.0 if dt is None else positive_scalar(dt, "dt")
    msg = Path(header=Header(frame_id=frame_id, stamp=base))
    msg.poses = [PoseStamped(header=Header(frame_id=frame_id,
                                           stamp=ns_to_time(base_ns + seconds_to_ns(i * dt), "pose stamp")),
                             pose=array_to_pose(row, "points")) for i, row in enumerate(poses)]
    return msg


def _check_frames(msg: Path) -> None:
    frame = msg.header.frame_id
    for i, ps in enumerate(msg.poses):
        if ps.header.frame_id and ps.header.frame_id != frame:
            raise MessageError(f"Path.poses[{i}].header.frame_id is {ps.header.frame_id!r}, "
                               f"but the path's frame is {frame!r}")


def path_to_array(msg: Path) -> np.ndarray:
    """``(T, 7)`` poses of a Path (quaternions normalized; ``(0, 7)`` when empty)."""
    _check_frames(msg)
    return poses_to_array([ps.pose for ps in msg.poses], "Path.poses[{i}].pose")


def path_positions(msg: Path) -> np.ndarray:
    """``(T, 3)`` positions of a Path (orientations validated and dropped)."""
    return path_to_array(msg)[:, :3]


def path_times(msg: Path) -> np.ndarray:
    """``(T,)`` seconds of each pose stamp relative to the header stamp (0 for poses stamped like the header)."""
    base = time_to_ns(msg.header.stamp, "Path.header.stamp")
    return np.array([(time_to_ns(ps.header.stamp, f"Path.poses[{i}].header.stamp") - base) * 1e-9
                     for i, ps in enumerate(msg.poses)], dtype=np.float64)
