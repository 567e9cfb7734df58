"""Body pose <-> sensor_msgs/JointState and trajectory_msgs/JointTrajectory (msg_adapters.joints)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

sensor_msgs = pytest.importorskip("sensor_msgs.msg", reason="sensor_msgs (ros-jazzy wheels) is not installed")

from builtin_interfaces.msg import Duration  # noqa: E402

from dechoi_ros.body.skeleton import JOINT_NAMES  # noqa: E402
from dechoi_ros.errors import MessageError  # noqa: E402
from msg_adapters.joints import (BODY_JOINTS, JOINT_STATE_NAMES, axis_angles_to_joint_state,  # noqa: E402
                                 axis_angles_to_joint_trajectory, joint_state_to_axis_angles,
                                 joint_trajectory_to_axis_angles)
from msg_adapters.stamps import stamp_key  # noqa: E402

angles = st.floats(-np.pi, np.pi, allow_nan=False)
poses = arrays(np.float64, (22, 3), elements=angles)


def test_naming_follows_design():
    assert BODY_JOINTS == tuple(JOINT_NAMES[:22]) and BODY_JOINTS[0] == "pelvis"
    assert len(JOINT_STATE_NAMES) == 66 == len(set(JOINT_STATE_NAMES))
    assert JOINT_STATE_NAMES[:4] == ("pelvis_rx", "pelvis_ry", "pelvis_rz", "left_hip_rx")
    assert JOINT_STATE_NAMES[-1] == "right_wrist_rz"


@settings(max_examples=50, deadline=None)
@given(aa=poses, perm=st.permutations(range(66)))
def test_joint_state_round_trip_in_any_name_order(aa, perm):
    msg = axis_angles_to_joint_state(aa, stamp=2.5, frame_id="base")
    assert list(msg.name) == list(JOINT_STATE_NAMES) and len(msg.velocity) == 0 and len(msg.effort) == 0
    assert stamp_key(msg.header) == (2, 500_000_000) and msg.header.frame_id == "base"
    np.testing.assert_array_equal(joint_state_to_axis_angles(msg), aa)
    shuffled = sensor_msgs.JointState(name=[msg.name[i] for i in perm], position=[msg.position[i] for i in perm],
                                      velocity=[0.0] * 66)
    np.testing.assert_array_equal(joint_state_to_axis_angles(shuffled), aa)


def test_flat_input_is_in_name_order():
    flat = np.arange(66) * 0.01
    msg = axis_angles_to_joint_state(flat)
    assert msg.position[JOINT_STATE_NAMES.index("left_hip_ry")] == pytest.approx(0.04)
    np.testing.assert_array_equal(joint_state_to_axis_angles(msg), flat.reshape(22, 3))


def state(names=JOINT_STATE_NAMES, position=None, **kw):
    names = list(names)
    return sensor_msgs.JointState(name=names, position=[0.1] * len(names) if position is None else position, **kw)


@pytest.mark.parametrize("msg, field", [
    (state(JOINT_STATE_NAMES[1:]), "JointState.name is missing 1 joint names: 'pelvis_rx'"),
    (state(JOINT_STATE_NAMES[5:]), "missing 5 joint names: 'pelvis_rx', 'pelvis_ry', 'pelvis_rz' and 2 more"),
    (state(JOINT_STATE_NAMES + ("pelvis_rx",)), "JointState.name has duplicate names: 'pelvis_rx'"),
    (state(JOINT_STATE_NAMES + ("jaw_rx",)), "JointState.name has unknown joint names: 'jaw_rx'"),
    (state(position=[0.0] * 65), "JointState.position has 65 values but there are 66 names"),
    (state(velocity=[0.0] * 3), "JointState.velocity has 3 values but there are 66 names"),
    (state(effort=[0.0] * 67), "JointState.effort has 67 values but there are 66 names"),
    (state(position=[0.0] * 10 + [float("nan")] + [0.0] * 55), r"JointState.position\[10\] \('spine1_ry'\)"),
    (state(velocity=[float("inf")] + [0.0] * 65), r"JointState.velocity\[0\] \('pelvis_rx'\) must be finite"),
])
def test_joint_state_rejections_name_the_field(msg, field):
    with pytest.raises(MessageError, match=field):
        joint_state_to_axis_angles(msg)


def test_writers_reject_bad_arrays():
    with pytest.raises(MessageError, match=r"axis_angles has shape \(21, 3\)"):
        axis_angles_to_joint_state(np.zeros((21, 3)))
    with pytest.raises(MessageError, match=r"axis_angles\[3, 1\] must be finite"):
        axis_angles_to_joint_state(np.where(np.arange(66).reshape(22, 3) == 10, np.nan, 0.0))
    with pytest.raises(MessageError, match="axis_angles has shape"):
        axis_angles_to_joint_trajectory(np.zeros((22, 3)), 30, "map")
    with pytest.raises(MessageError, match="fps must be positive"):
        axis_angles_to_joint_trajectory(np.zeros((2, 22, 3)), 0, "map")
    with pytest.raises(MessageError, match="fps must be finite"):
        axis_angles_to_joint_trajectory(np.zeros((2, 22, 3)), float("inf"), "map")


@settings(max_examples=50, deadline=None)
@given(aa=st.integers(1, 8).flatmap(lambda t: arrays(np.float64, (t, 22, 3), elements=angles)),
       fps=st.sampled_from([10.0, 30.0, 29.97]), velocities=st.booleans())
def test_joint_trajectory_round_trip(aa, fps, velocities):
    msg = axis_angles_to_joint_trajectory(aa, fps, "map", stamp=7.0, velocities=velocities)
    assert list(msg.joint_names) == list(JOINT_STATE_NAMES) and msg.header.frame_id == "map"
    assert all(len(p.velocities) == (66 if velocities else 0) for p in msg.points)
    back, times = joint_trajectory_to_axis_angles(msg)
    np.testing.assert_array_equal(back, aa)
    np.testing.assert_allclose(times, np.arange(len(aa)) / fps, atol=1e-9)


def test_trajectory_velocities_are_rates_of_the_components():
    t = np.arange(6) / 30.0
    aa = np.zeros((6, 22, 3))
    aa[:, 5, 2] = 0.5 * t  # right_knee_rz turns at 0.5 rad/s
    msg = axis_angles_to_joint_trajectory(aa, 30.0, "map")
    col = JOINT_STATE_NAMES.index("right_knee_rz")
    np.testing.assert_allclose([p.velocities[col] for p in msg.points], 0.5, atol=1e-9)
    assert all(max(abs(v) for i, v in enumerate(p.velocities) if i != col) == 0 for p in msg.points)
    single = axis_angles_to_joint_trajectory(aa[:1], 30.0, "map")
    assert list(single.points[0].velocities) == [0.0] * 66


def test_trajectory_in_permuted_name_order():
    aa = np.random.default_rng(0).normal(size=(3, 22, 3))
    msg = axis_angles_to_joint_trajectory(aa, 30.0, "map", velocities=False)
    perm = np.random.default_rng(1).permutation(66)
    msg.joint_names = [msg.joint_names[i] for i in perm]
    for p in msg.points:
        p.positions = [p.positions[i] for i in perm]
    np.testing.assert_array_equal(joint_trajectory_to_axis_angles(msg)[0], aa)


def trajectory():
    return axis_angles_to_joint_trajectory(np.zeros((3, 22, 3)), 30.0, "map")


def test_trajectory_rejections_name_the_field():
    msg = trajectory()
    msg.points[2].time_from_start = Duration(sec=0, nanosec=33_333_333)
    with pytest.raises(MessageError, match=r"JointTrajectory.points\[2\].time_from_start.*strictly increasing"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.points[0].time_from_start = Duration(sec=-1)
    with pytest.raises(MessageError, match=r"points\[0\].time_from_start must not be negative"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.points[1].positions = [0.0] * 65
    with pytest.raises(MessageError, match=r"JointTrajectory.points\[1\].positions has 65 values but there are 66"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.points[1].accelerations = [0.0] * 2
    with pytest.raises(MessageError, match=r"points\[1\].accelerations has 2 values"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.points[2].velocities = [float("nan")] * 66
    with pytest.raises(MessageError, match=r"points\[2\].velocities\[0\] \('pelvis_rx'\) must be finite"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.points[0].positions = [0.0] * 65 + [float("inf")]
    with pytest.raises(MessageError, match=r"points\[0\].positions\[65\] \('right_wrist_rz'\) must be finite"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.joint_names = ["x"] + list(msg.joint_names[1:])
    with pytest.raises(MessageError, match="JointTrajectory.joint_names is missing 1 joint names: 'pelvis_rx'"):
        joint_trajectory_to_axis_angles(msg)
    msg = trajectory()
    msg.joint_names = list(msg.joint_names[:-1]) + ["pelvis_rx"]
    with pytest.raises(MessageError, match="JointTrajectory.joint_names has duplicate names: 'pelvis_rx'"):
        joint_trajectory_to_axis_angles(msg)


def test_empty_trajectory():
    msg = trajectory()
    msg.points = []
    aa, times = joint_trajectory_to_axis_angles(msg)
    assert aa.shape == (0, 22, 3) and times.shape == (0,)
