"""numpy <-> trajectory_msgs/MultiDOFJointTrajectory and the predicted-obstacles contract (msg_adapters.multidof)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

trajectory_msgs = pytest.importorskip("trajectory_msgs.msg", reason="trajectory_msgs (ros-jazzy wheels) missing")

from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import Transform, Twist  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from dechoi_ros.errors import MessageError  # noqa: E402
from msg_adapters.multidof import (MultiDOF, array_to_multidof, multidof_to_array,  # noqa: E402
                                   multidof_to_predictions, predictions_to_multidof)
from msg_adapters.stamps import stamp_key  # noqa: E402


def random_transforms(rng, k, t):
    tf = np.empty((k, t, 7))
    tf[..., :3] = rng.uniform(-5, 5, size=(k, t, 3))
    tf[..., 3:] = Rotation.random(k * t, random_state=rng).as_quat().reshape(k, t, 4)
    return tf


@settings(max_examples=50, deadline=None)
@given(k=st.integers(1, 4), t=st.integers(1, 6), dt=st.floats(1e-3, 1.0), twists=st.booleans(),
       seed=st.integers(0, 2**31))
def test_round_trip(k, t, dt, twists, seed):
    rng = np.random.default_rng(seed)
    tf = random_transforms(rng, k, t)
    vel = rng.normal(size=(k, t, 6)) if twists else None
    acc = rng.normal(size=(k, t, 6)) if twists else None
    names = [f"j{i}" for i in range(k)]
    msg = array_to_multidof(tf, names, dt, "map", stamp=4.0, velocities=vel, accelerations=acc)
    assert isinstance(msg, trajectory_msgs.MultiDOFJointTrajectory) and len(msg.points) == t
    assert stamp_key(msg.header) == (4, 0) and msg.header.frame_id == "map"
    back = multidof_to_array(msg)
    assert isinstance(back, MultiDOF) and back.names == names
    np.testing.assert_array_equal(back.transforms[..., :3], tf[..., :3])
    r1 = Rotation.from_quat(back.transforms[..., 3:].reshape(-1, 4)).as_matrix()
    r2 = Rotation.from_quat(tf[..., 3:].reshape(-1, 4)).as_matrix()
    np.testing.assert_allclose(r1, r2, atol=1e-12)
    np.testing.assert_allclose(back.times, np.arange(t) * dt, atol=1e-9)
    if twists:
        np.testing.assert_array_equal(back.velocities, vel)
        np.testing.assert_array_equal(back.accelerations, acc)
    else:
        assert back.velocities is None and back.accelerations is None
        assert all(len(p.velocities) == 0 and len(p.accelerations) == 0 for p in msg.points)


def test_result_is_frozen():
    back = multidof_to_array(array_to_multidof(np.tile([0, 0, 0, 0, 0, 0, 1.0], (1, 2, 1)), ["a"], 0.1, "map"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        back.names = ["b"]


def test_writer_normalizes_quaternions():
    msg = array_to_multidof(np.array([[[0, 0, 0, 0, 0, 3.0, 4.0]]]), ["a"], 0.1, "map")
    q = msg.points[0].transforms[0].rotation
    np.testing.assert_allclose([q.z, q.w], [0.6, 0.8])


@pytest.mark.parametrize("kwargs, field", [
    ({"transforms": np.zeros((2, 3, 6))}, r"transforms has shape \(2, 3, 6\)"),
    ({"joint_names": ["a"]}, "joint_names has 1 names, expected 2"),
    ({"joint_names": ["a", "a"]}, "joint_names has duplicate names: 'a'"),
    ({"dt": 0.0}, "dt must be positive"),
    ({"velocities": np.zeros((2, 2, 6))}, r"velocities has shape \(2, 2, 6\), expected \(2, 3, 6\)"),
    ({"accelerations": np.full((2, 3, 6), np.inf)}, r"accelerations\[0, 0, 0\] must be finite"),
    ({"transforms": np.zeros((2, 3, 7))}, r"transforms\[0, 0\] quaternion has zero norm"),
    ({"frame_id": 3}, "frame_id must be a str"),
])
def test_writer_rejections(kwargs, field):
    args = {"transforms": np.tile([0, 0, 0, 0, 0, 0, 1.0], (2, 3, 1)), "joint_names": ["a", "b"], "dt": 0.1,
            "frame_id": "map"}
    args.update(kwargs)
    with pytest.raises(MessageError, match=field):
        array_to_multidof(**args)


def message(k=2, t=3, twists=True):
    tf = np.tile([0, 0, 0, 0, 0, 0, 1.0], (k, t, 1))
    z = np.zeros((k, t, 6)) if twists else None
    return array_to_multidof(tf, [f"j{i}" for i in range(k)], 0.1, "map", velocities=z, accelerations=z)


def test_reader_rejections_name_the_field():
    msg = message()
    msg.points[1].transforms = msg.points[1].transforms[:1]
    with pytest.raises(MessageError, match=r"points\[1\].transforms has 1 entries, expected 2"):
        multidof_to_array(msg)
    msg = message()
    msg.points[2].velocities = []  # velocities at some points only
    with pytest.raises(MessageError, match=r"points\[2\].velocities has 0 entries, expected 2"):
        multidof_to_array(msg)
    msg = message()
    msg.points[0].accelerations = [Twist()] * 3
    with pytest.raises(MessageError, match=r"points\[0\].accelerations has 3 entries, expected 2"):
        multidof_to_array(msg)
    msg = message()
    msg.joint_names = ["j0", "j0"]
    with pytest.raises(MessageError, match="joint_names has duplicate names: 'j0'"):
        multidof_to_array(msg)
    msg = message()
    msg.points[2].transforms[1].translation.y = float("nan")
    with pytest.raises(MessageError, match=r"points\[2\].transforms\[1\].translation.y must be finite"):
        multidof_to_array(msg)
    msg = message()
    msg.points[1].transforms[0] = Transform()
    msg.points[1].transforms[0].rotation.w = 0.0
    with pytest.raises(MessageError, match=r"points\[1\].transforms\[0\].rotation quaternion has zero norm"):
        multidof_to_array(msg)
    msg = message()
    msg.points[1].velocities[1].angular.z = float("inf")
    with pytest.raises(MessageError, match=r"points\[1\].velocities\[1\].angular.z must be finite"):
        multidof_to_array(msg)
    msg = message()
    msg.points[2].time_from_start = Duration(sec=0, nanosec=100_000_000)
    with pytest.raises(MessageError, match=r"points\[2\].time_from_start .* strictly increasing"):
        multidof_to_array(msg)


def test_reader_normalizes_and_accepts_no_points():
    msg = message(twists=False)
    msg.points[0].transforms[0].rotation.w = 2.0
    assert multidof_to_array(msg).transforms[0, 0, 6] == 1.0
    msg.points = []
    back = multidof_to_array(msg)
    assert back.transforms.shape == (2, 0, 7) and back.times.shape == (0,) and back.velocities is None


# ---- predicted obstacles -----------------------------------------------------------------------------
def random_covs(rng, k, p):
    a = rng.normal(size=(k, p, 2, 2)) * 0.3
    return a @ a.transpose(0, 1, 3, 2)


@settings(max_examples=50, deadline=None)
@given(k=st.integers(0, 4), p=st.integers(1, 8), with_covs=st.booleans(), seed=st.integers(0, 2**31),
       dt=st.floats(0.05, 1.0))
def test_predictions_round_trip(k, p, with_covs, seed, dt):
    rng = np.random.default_rng(seed)
    means = rng.uniform(-10, 10, size=(k, p, 2))
    covs = random_covs(rng, k, p) if with_covs else None
    ids = [int(i) for i in rng.choice(1000, size=k, replace=False)]
    msg = predictions_to_multidof(means, covs, ids, dt, "map", stamp=1.0)
    assert list(msg.joint_names) == [f"person_{i}" for i in ids]
    got_ids, got_means, got_covs = multidof_to_predictions(msg)
    assert got_ids == ids
    np.testing.assert_array_equal(got_means, means)
    np.testing.assert_allclose(got_covs, covs if with_covs else np.zeros((k, p, 2, 2)), rtol=0, atol=1e-15)
    data = multidof_to_array(msg)
    np.testing.assert_array_equal(data.transforms[..., 2], 0.0)  # z = 0
    np.testing.assert_array_equal(data.transforms[..., 3:], np.broadcast_to([0, 0, 0, 1.0], (k, p, 4)))
    if k:  # (with no counterpart there are no twists to carry)
        np.testing.assert_array_equal(data.accelerations[..., 3:], 0.0)  # angular = 0
    np.testing.assert_allclose(data.times, np.arange(p) * dt, atol=1e-9)


def test_prediction_velocities_are_metres_per_second():
    dt = 0.4
    means = np.stack([np.column_stack([0.5 * np.arange(5) * dt, -np.arange(5) * dt])])  # (0.5, -1) m/s
    data = multidof_to_array(predictions_to_multidof(means, None, [7], dt, "map"))
    np.testing.assert_allclose(data.velocities[0, :, :2], np.tile([0.5, -1.0], (5, 1)), atol=1e-12)
    np.testing.assert_array_equal(data.velocities[..., 2:], 0.0)
    single = multidof_to_array(predictions_to_multidof(means[:, :1], None, [7], dt, "map"))
    np.testing.assert_array_equal(single.velocities, 0.0)


def test_spread_is_carried_in_the_accelerations():
    covs = np.array([[[[0.04, 0.01], [0.01, 0.09]]]])
    msg = predictions_to_multidof(np.zeros((1, 1, 2)), covs, [3], 0.4, "map")
    a = msg.points[0].accelerations[0].linear
    assert (a.x, a.y, a.z) == (0.04, 0.09, 0.01)


def test_a_message_without_accelerations_is_a_point_prediction():
    msg = array_to_multidof(np.tile([1, 2, 0, 0, 0, 0, 1.0], (2, 3, 1)), ["person_1", "person_-4"], 0.4, "map")
    ids, means, covs = multidof_to_predictions(msg)
    assert ids == [1, -4] and means.shape == (2, 3, 2) and not covs.any()


@pytest.mark.parametrize("cov, field", [
    ([[-0.01, 0.0], [0.0, 0.1]], "not a covariance"),
    ([[0.01, 0.2], [0.2, 0.01]], "not a covariance"),
    ([[0.01, 0.0], [0.005, 0.01]], "not symmetric"),
])
def test_predictions_reject_bad_covariances(cov, field):
    covs = np.zeros((1, 2, 2, 2))
    covs[0, 1] = cov
    with pytest.raises(MessageError, match=rf"covs\[0\]\[1\].*{field}"):
        predictions_to_multidof(np.zeros((1, 2, 2)), covs, [5], 0.4, "map")


def test_bad_covariances_in_messages_are_rejected():
    msg = predictions_to_multidof(np.zeros((2, 3, 2)), None, [1, 2], 0.4, "map")
    msg.points[2].accelerations[1].linear.z = 0.5  # cov_xy without variances
    with pytest.raises(MessageError, match=r"points\[2\].accelerations\[1\] .* is not a covariance"):
        multidof_to_predictions(msg)
    msg = predictions_to_multidof(np.zeros((2, 3, 2)), None, [1, 2], 0.4, "map")
    msg.points[0].accelerations[0].linear.y = -1e-3
    with pytest.raises(MessageError, match=r"points\[0\].accelerations\[0\] .* is not a covariance"):
        multidof_to_predictions(msg)
    ok = np.array([[[[1.0, 1.0], [1.0, 1.0]]]])  # a degenerate (line) spread is still a covariance
    assert multidof_to_predictions(predictions_to_multidof(np.zeros((1, 1, 2)), ok, [1], 0.4, "map"))[2].any()


def test_prediction_name_and_id_rejections():
    msg = predictions_to_multidof(np.zeros((2, 3, 2)), None, [1, 2], 0.4, "map")
    msg.joint_names = ["person_1", "robot_2"]
    with pytest.raises(MessageError, match=r"joint_names\[1\] is 'robot_2', expected person_<integer track id>"):
        multidof_to_predictions(msg)
    msg.joint_names = ["person_1", "person_01"]
    with pytest.raises(MessageError, match="one track id twice"):
        multidof_to_predictions(msg)
    with pytest.raises(MessageError, match="ids has 1 entries, expected 2"):
        predictions_to_multidof(np.zeros((2, 3, 2)), None, [1], 0.4, "map")
    with pytest.raises(MessageError, match="duplicate names: 'person_1'"):
        predictions_to_multidof(np.zeros((2, 3, 2)), None, [1, 1], 0.4, "map")
    with pytest.raises(MessageError, match=r"ids\[0\] must be an int"):
        predictions_to_multidof(np.zeros((1, 3, 2)), None, ["a"], 0.4, "map")
    with pytest.raises(MessageError, match=r"means\[0, 2, 1\] must be finite"):
        predictions_to_multidof(np.where(np.arange(6).reshape(1, 3, 2) == 5, np.nan, 0), None, [1], 0.4, "map")
    with pytest.raises(MessageError, match=r"covs has shape \(1, 3, 2\)"):
        predictions_to_multidof(np.zeros((1, 3, 2)), np.zeros((1, 3, 2)), [1], 0.4, "map")
