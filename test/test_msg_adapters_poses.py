"""geometry_msgs Pose / PoseStamped / PoseArray <-> numpy (msg_adapters.poses)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

geometry_msgs = pytest.importorskip("geometry_msgs.msg", reason="geometry_msgs (ros-jazzy wheels) is not installed")

from scipy.spatial.transform import Rotation  # noqa: E402

from dechoi_ros.errors import DechoiError, MessageError  # noqa: E402
from msg_adapters.poses import (array_to_pose, array_to_pose_array, array_to_pose_stamped,  # noqa: E402
                                pose_array_to_array, pose_stamped_to_array, pose_to_array, pose_to_position_rotation,
                                position_rotation_to_pose)
from msg_adapters.stamps import seconds_to_time, stamp_key  # noqa: E402

coords = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 1e-3)
poses7 = st.builds(lambda p, q: np.concatenate([p, q]), arrays(np.float64, 3, elements=coords), quats)


def same_rotation(q1, q2, atol=1e-9):
    """Quaternions q and -q are one rotation: compare the matrices."""
    return np.allclose(Rotation.from_quat(q1).as_matrix(), Rotation.from_quat(q2).as_matrix(), atol=atol)


def pose_msg(x=0.0, y=0.0, z=0.0, qx=0.0, qy=0.0, qz=0.0, qw=1.0):
    return geometry_msgs.Pose(position=geometry_msgs.Point(x=x, y=y, z=z),
                              orientation=geometry_msgs.Quaternion(x=qx, y=qy, z=qz, w=qw))


def test_message_error_is_a_dechoi_error():
    assert issubclass(MessageError, DechoiError)


@settings(max_examples=50, deadline=None)
@given(a=poses7)
def test_pose_round_trip(a):
    msg = array_to_pose(a)
    q = msg.orientation
    assert np.isclose(np.linalg.norm([q.x, q.y, q.z, q.w]), 1.0)  # messages carry unit quaternions
    back = pose_to_array(msg)
    np.testing.assert_array_equal(back[:3], a[:3])
    assert np.isclose(np.linalg.norm(back[3:]), 1.0)
    assert same_rotation(back[3:], a[3:])


def test_reading_normalizes_the_quaternion():
    back = pose_to_array(pose_msg(qz=2.0, qw=2.0))
    np.testing.assert_allclose(back[3:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)])


@settings(max_examples=50, deadline=None)
@given(p=arrays(np.float64, 3, elements=coords), rotvec=arrays(np.float64, 3, elements=st.floats(-3, 3)))
def test_position_rotation_round_trip(p, rotvec):
    matrix = Rotation.from_rotvec(rotvec).as_matrix()
    for rotation in (matrix, rotvec):
        pos, rot = pose_to_position_rotation(position_rotation_to_pose(p, rotation))
        np.testing.assert_array_equal(pos, p)
        np.testing.assert_allclose(rot, matrix, atol=1e-9)


def test_position_rotation_rejects_what_is_not_a_rotation():
    with pytest.raises(MessageError, match="rotation is not a rotation matrix"):
        position_rotation_to_pose([0, 0, 0], 2 * np.eye(3))
    with pytest.raises(MessageError, match="rotation is not a rotation matrix"):
        position_rotation_to_pose([0, 0, 0], np.diag([1.0, 1.0, -1.0]))  # a mirror
    with pytest.raises(MessageError, match="rotation has shape"):
        position_rotation_to_pose([0, 0, 0], np.zeros(4))
    with pytest.raises(MessageError, match="position has shape"):
        position_rotation_to_pose([0, 0], np.eye(3))
    with pytest.raises(MessageError, match="rotation.*finite"):
        position_rotation_to_pose([0, 0, 0], [np.nan, 0, 0])


def test_pose_stamped_carries_frame_and_stamp():
    msg = array_to_pose_stamped([1, 2, 3, 0, 0, 0, 1], "map", stamp=12.25)
    assert msg.header.frame_id == "map" and stamp_key(msg.header) == (12, 250_000_000)
    np.testing.assert_array_equal(pose_stamped_to_array(msg), [1, 2, 3, 0, 0, 0, 1])
    stamp = seconds_to_time(3.5)
    assert stamp_key(array_to_pose_stamped([0, 0, 0, 0, 0, 0, 1], "odom", stamp).header) == (3, 500_000_000)
    assert stamp_key(array_to_pose_stamped([0, 0, 0, 0, 0, 0, 1], "odom").header) == (0, 0)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(0, 8), data=st.data())
def test_pose_array_round_trip(n, data):
    a = np.array([data.draw(poses7) for _ in range(n)]).reshape(n, 7)
    msg = array_to_pose_array(a, "map")
    assert msg.header.frame_id == "map" and len(msg.poses) == n
    back = pose_array_to_array(msg)
    assert back.shape == (n, 7)
    np.testing.assert_array_equal(back[:, :3], a[:, :3])
    for q1, q2 in zip(back[:, 3:], a[:, 3:]):
        assert same_rotation(q1, q2)


@settings(max_examples=50, deadline=None)
@given(pts=st.integers(0, 6).flatmap(lambda n: arrays(np.float64, (n, 2), elements=coords)))
def test_pose_array_of_positions_fills_z_and_identity(pts):
    back = pose_array_to_array(array_to_pose_array(pts, "map"))
    np.testing.assert_array_equal(back[:, :2], pts)
    np.testing.assert_array_equal(back[:, 2], 0.0)
    np.testing.assert_array_equal(back[:, 3:], np.tile([0, 0, 0, 1.0], (len(pts), 1)))
    xyz = np.column_stack([pts, np.arange(len(pts))])
    np.testing.assert_array_equal(pose_array_to_array(array_to_pose_array(xyz, "map"))[:, :3], xyz)


def test_empty_pose_array():
    assert pose_array_to_array(geometry_msgs.PoseArray()).shape == (0, 7)


@pytest.mark.parametrize("bad, field", [
    (pose_msg(y=float("nan")), r"PoseArray.poses\[1\].position.y must be finite"),
    (pose_msg(qw=float("inf")), r"PoseArray.poses\[1\].orientation.w must be finite"),
    (pose_msg(qw=0.0), r"PoseArray.poses\[1\].orientation quaternion has zero norm"),
])
def test_pose_array_rejects_bad_poses(bad, field):
    msg = geometry_msgs.PoseArray(poses=[pose_msg(), bad])
    with pytest.raises(MessageError, match=field):
        pose_array_to_array(msg)


def test_pose_readers_reject_bad_poses():
    with pytest.raises(MessageError, match="pose.position.x must be finite"):
        pose_to_array(pose_msg(x=float("nan")))
    with pytest.raises(MessageError, match="pose.orientation quaternion has zero norm"):
        pose_to_position_rotation(pose_msg(qw=0.0))
    with pytest.raises(MessageError, match="PoseStamped.pose.orientation quaternion has zero norm"):
        pose_stamped_to_array(geometry_msgs.PoseStamped(pose=pose_msg(qw=0.0)))


def test_pose_writers_reject_bad_input():
    with pytest.raises(MessageError, match="pose has shape"):
        array_to_pose([0, 0, 0])
    with pytest.raises(MessageError, match="pose.*must be finite"):
        array_to_pose([0, np.inf, 0, 0, 0, 0, 1])
    with pytest.raises(MessageError, match="pose.*quaternion has zero norm"):
        array_to_pose([0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(MessageError, match="poses has shape"):
        array_to_pose_array(np.zeros((3, 4)), "map")
    with pytest.raises(MessageError, match=r"poses\[1, 0\] must be finite"):
        array_to_pose_array([[0, 0], [np.nan, 0]], "map")
    with pytest.raises(MessageError, match="frame_id must be a str"):
        array_to_pose_stamped([0, 0, 0, 0, 0, 0, 1], None)
    with pytest.raises(MessageError, match="stamp must not be negative"):
        array_to_pose_stamped([0, 0, 0, 0, 0, 0, 1], "map", stamp=-1.0)
