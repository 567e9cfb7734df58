"""numpy <-> nav_msgs/Path (msg_adapters.path) and the stamp helpers (msg_adapters.stamps)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

nav_msgs = pytest.importorskip("nav_msgs.msg", reason="nav_msgs (ros-jazzy wheels) is not installed")

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from dechoi_ros.errors import MessageError  # noqa: E402
from msg_adapters.path import array_to_path, path_positions, path_times, path_to_array  # noqa: E402
from msg_adapters.stamps import (duration_to_seconds, same_stamp, seconds_to_duration, seconds_to_time,  # noqa: E402
                                 stamp_key, time_to_seconds)

coords = st.floats(-100, 100, allow_nan=False, allow_infinity=False)


def yaw_of(q):
    return Rotation.from_quat(q).as_euler("xyz")[2]


# ---- stamps ----------------------------------------------------------------------------------------
@settings(max_examples=50, deadline=None)
@given(s=st.floats(0, 2e9, allow_nan=False))
def test_time_round_trip(s):
    t = seconds_to_time(s)
    assert 0 <= t.nanosec < 1_000_000_000
    assert abs(time_to_seconds(t) - s) <= 5e-10 + abs(s) * 1e-15


@settings(max_examples=50, deadline=None)
@given(s=st.floats(-1e6, 1e6, allow_nan=False))
def test_duration_round_trip_negative_included(s):
    d = seconds_to_duration(s)
    assert 0 <= d.nanosec < 1_000_000_000
    assert abs(duration_to_seconds(d) - s) <= 5e-10 + abs(s) * 1e-15


@pytest.mark.parametrize("s, msg", [(-0.5, "must not be negative"), (float("nan"), "must be finite"),
                                    (float("inf"), "must be finite"), (3e9, "outside the Time range")])
def test_seconds_to_time_rejects(s, msg):
    with pytest.raises(MessageError, match=f"stamp.*{msg}"):
        seconds_to_time(s)


def test_stamp_readers_reject_malformed_stamps():
    with pytest.raises(MessageError, match="duration must be finite"):
        seconds_to_duration(float("nan"))
    with pytest.raises(MessageError, match=r"stamp.nanosec must be in \[0, 1e9\)"):
        time_to_seconds(Time(sec=1, nanosec=1_000_000_000))
    with pytest.raises(MessageError, match=r"duration.nanosec must be in \[0, 1e9\)"):
        duration_to_seconds(Duration(sec=1, nanosec=2_000_000_000))


def test_stamp_key_matches_answers_to_requests():
    request = Header(frame_id="map", stamp=Time(sec=17, nanosec=5))
    answer = Header(frame_id="odom", stamp=Time(sec=17, nanosec=5))
    assert stamp_key(request) == (17, 5) == stamp_key(request.stamp)
    assert same_stamp(request, answer)  # frames are not compared
    assert not same_stamp(request, Header(stamp=Time(sec=17, nanosec=6)))
    with pytest.raises(MessageError, match="stamp_key"):
        stamp_key("not a header")


# ---- paths -----------------------------------------------------------------------------------------
@settings(max_examples=50, deadline=None)
@given(pts=st.integers(1, 20).flatmap(lambda t: arrays(np.float64, (t, 3), elements=coords)),
       dt=st.one_of(st.none(), st.floats(1e-3, 2.0)), start=st.floats(0, 1e6))
def test_path_round_trip_with_times(pts, dt, start):
    msg = array_to_path(pts, "map", stamp=start, dt=dt)
    assert isinstance(msg, nav_msgs.Path) and len(msg.poses) == len(pts)
    assert all(ps.header.frame_id == "map" for ps in msg.poses)
    np.testing.assert_array_equal(path_positions(msg), pts)
    back = path_to_array(msg)
    np.testing.assert_allclose(np.linalg.norm(back[:, 3:], axis=1), 1.0)
    expected = np.zeros(len(pts)) if dt is None else np.arange(len(pts)) * dt
    np.testing.assert_allclose(path_times(msg), expected, atol=1e-9)
    if dt is None:
        assert all(same_stamp(ps.header, msg.header) for ps in msg.poses)


@settings(max_examples=50, deadline=None)
@given(pts=st.integers(2, 12).flatmap(lambda t: arrays(np.float64, (t, 2), elements=coords)))
def test_positions_get_the_yaw_of_travel(pts):
    msg = array_to_path(pts, "map")
    back = path_to_array(msg)
    np.testing.assert_array_equal(back[:, 2], 0.0)
    rot = Rotation.from_quat(back[:, 3:])
    heading = rot.apply([1.0, 0.0, 0.0])
    seg = np.diff(pts, axis=0)
    for i, d in enumerate(seg):
        if np.linalg.norm(d) > 1e-6:  # the pose faces the next point
            np.testing.assert_allclose(heading[i, :2], d / np.linalg.norm(d), atol=1e-6)
    np.testing.assert_allclose(heading[-1], heading[-2], atol=1e-12)  # the last pose keeps the previous yaw
    np.testing.assert_allclose(heading[:, 2], 0.0, atol=1e-12)  # yaw only


def test_yaw_rules_for_degenerate_paths():
    one = path_to_array(array_to_path([[1.0, 2.0]], "map"))
    np.testing.assert_array_equal(one[0], [1, 2, 0, 0, 0, 0, 1])  # a single point: identity
    still = path_to_array(array_to_path([[1.0, 2.0, 0.0]] * 3, "map"))
    np.testing.assert_array_equal(still[:, 3:], np.tile([0, 0, 0, 1.0], (3, 1)))
    # a stop in the middle keeps the yaw before it; a stop at the start takes the first movement's
    pts = [[0, 0], [0, 0], [0, 1], [0, 1], [-1, 1]]
    yaws = [yaw_of(q) for q in path_to_array(array_to_path(pts, "map"))[:, 3:]]
    np.testing.assert_allclose(yaws, [np.pi / 2, np.pi / 2, np.pi / 2, np.pi, np.pi], atol=1e-12)


def test_seven_column_points_keep_their_orientation():
    q = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_quat()
    pts = np.array([[0, 0, 0, *q], [1, 0, 0, *q]])
    np.testing.assert_allclose(path_to_array(array_to_path(pts, "map")), pts, atol=1e-15)


def test_empty_path():
    msg = array_to_path(np.zeros((0, 3)), "map", dt=0.1)
    assert path_to_array(msg).shape == (0, 7) and path_times(msg).shape == (0,)


def test_plan_start_time_is_read_back_from_the_stamps():
    # header stamped at the plan start (100 s); a consumer finds each pose's absolute time
    msg = array_to_path(np.zeros((4, 2)), "map", stamp=100.0, dt=1 / 30)
    absolute = time_to_seconds(msg.header.stamp) + path_times(msg)
    np.testing.assert_allclose(absolute, 100 + np.arange(4) / 30, atol=1e-9)
    assert stamp_key(msg.poses[3].header) == (100, 100_000_000)  # exact nanoseconds: 3 / 30 s


@pytest.mark.parametrize("points, kwargs, field", [
    (np.zeros((3, 4)), {}, r"points has shape \(3, 4\)"),
    ([[0, 0], [np.nan, 1]], {}, r"points\[1, 0\] must be finite"),
    (np.zeros((3, 2)), {"dt": 0.0}, "dt must be positive"),
    (np.zeros((3, 2)), {"dt": float("nan")}, "dt must be finite"),
    (np.zeros((3, 2)), {"stamp": -1.0}, "stamp must not be negative"),
    ([[0, 0, 0, 0, 0, 0, 0]], {}, "points.*quaternion has zero norm"),
])
def test_array_to_path_rejects(points, kwargs, field):
    with pytest.raises(MessageError, match=field):
        array_to_path(points, "map", **kwargs)


def test_path_readers_reject_bad_messages():
    msg = array_to_path(np.zeros((3, 2)), "map")
    msg.poses[1].pose.position.z = float("inf")
    with pytest.raises(MessageError, match=r"Path.poses\[1\].pose.position.z must be finite"):
        path_to_array(msg)
    msg = array_to_path(np.zeros((3, 2)), "map")
    msg.poses[2].pose.orientation.w = 0.0
    with pytest.raises(MessageError, match=r"Path.poses\[2\].pose.orientation quaternion has zero norm"):
        path_positions(msg)
    msg = array_to_path(np.zeros((2, 2)), "map")
    msg.poses.append(PoseStamped(header=Header(frame_id="odom")))
    with pytest.raises(MessageError, match=r"Path.poses\[2\].header.frame_id is 'odom'"):
        path_to_array(msg)
    msg.poses[2].header.frame_id = ""  # an empty pose frame means the path's frame
    assert path_to_array(msg).shape == (3, 7)
    msg.poses[0].header.stamp.nanosec = 1_500_000_000
    with pytest.raises(MessageError, match=r"Path.poses\[0\].header.stamp.nanosec"):
        path_times(msg)
