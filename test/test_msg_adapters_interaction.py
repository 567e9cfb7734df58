"""Interaction <-> joint_trajectory / body_trajectory / paths (msg_adapters.interaction)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

trajectory_msgs = pytest.importorskip("trajectory_msgs.msg", reason="trajectory_msgs (ros-jazzy wheels) missing")

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from dechoi_ros.body.kinematics import forward_kinematics, smplx_params_to_local  # noqa: E402
from dechoi_ros.body.skeleton import JOINT_NAMES  # noqa: E402
from dechoi_ros.errors import MessageError  # noqa: E402
from dechoi_ros.synthesis.interaction import Interaction  # noqa: E402
from msg_adapters.interaction import (BODY_TRAJECTORY_NAMES, InteractionMessages, interaction_to_messages,  # noqa: E402
                                      messages_to_interaction)
from msg_adapters.joints import JOINT_STATE_NAMES  # noqa: E402
from msg_adapters.multidof import multidof_to_array  # noqa: E402
from msg_adapters.path import path_positions, path_times  # noqa: E402
from msg_adapters.stamps import stamp_key  # noqa: E402

BOX = trimesh.creation.box((0.4, 0.3, 0.2))


def make_interaction(frames: int = 8, seed: int = 0, fps: int = 30) -> Interaction:
    """A small, self-consistent Interaction: joints are the FK of its axis-angles (no model run)."""
    rng = np.random.default_rng(seed)
    root_orient = rng.normal(size=(frames, 3)) * 0.5
    pose_body = rng.normal(size=(frames, 63)) * 0.3
    rest_offsets = rng.normal(size=(24, 3)) * 0.1
    pelvis = np.linspace([0, 0, 0.9], [1.0, 0.5, 0.9], frames) + rng.normal(size=(frames, 3)) * 0.01
    joints, _ = forward_kinematics(smplx_params_to_local(root_orient, pose_body), pelvis, rest_offsets)
    trans2joint = np.array([0.0, -0.3, 0.02])
    return Interaction(
        instruction="Lift the box.", betas=rng.normal(size=16), root_orient=root_orient, pose_body=pose_body,
        trans=pelvis + trans2joint, joints=joints, obj_trans=np.linspace([1, 0, 0.1], [1.5, 0.5, 0.3], frames),
        obj_rot=Rotation.random(frames, random_state=seed).as_matrix(), obj_vertices=BOX.vertices + [0.1, 0, 0.1],
        obj_faces=BOX.faces, obj_name="largebox", fps=fps, rest_offsets=rest_offsets, trans2joint=trans2joint)


def back_from(msgs: InteractionMessages, item: Interaction, **kw) -> Interaction:
    return messages_to_interaction(msgs.joint_trajectory, msgs.body_trajectory, obj_name=item.obj_name,
                                   obj_vertices=item.obj_vertices, obj_faces=item.obj_faces, betas=item.betas,
                                   rest_offsets=item.rest_offsets, trans2joint=item.trans2joint,
                                   instruction=item.instruction, **kw)


@settings(max_examples=50, deadline=None)
@given(frames=st.integers(1, 6), seed=st.integers(0, 2**31), fps=st.sampled_from([10, 30]))
def test_round_trip(frames, seed, fps):
    item = make_interaction(frames, seed, fps)
    msgs = interaction_to_messages(item, "map", stamp=Time(sec=5, nanosec=7))
    back = back_from(msgs, item, fps=None if frames > 1 else fps)
    for key in ("root_orient", "pose_body", "joints", "obj_trans", "betas", "rest_offsets", "trans2joint"):
        np.testing.assert_array_equal(getattr(back, key), getattr(item, key), err_msg=key)
    np.testing.assert_allclose(back.trans, item.trans, atol=1e-12)
    np.testing.assert_allclose(back.obj_rot, item.obj_rot, atol=1e-12)
    np.testing.assert_array_equal(back.obj_faces, item.obj_faces)
    assert back.fps == fps and back.num_frames == frames
    assert (back.obj_name, back.instruction) == (item.obj_name, item.instruction)
    np.testing.assert_allclose(back.object_centroids(), item.object_centroids(), atol=1e-12)


def test_every_message_carries_the_request_frame_and_stamp():
    item = make_interaction()
    request = Time(sec=41, nanosec=500)
    msgs = interaction_to_messages(item, "world", stamp=request)
    for msg in (msgs.joint_trajectory, msgs.body_trajectory, msgs.human_path, msgs.object_path):
        assert msg.header.frame_id == "world" and stamp_key(msg.header) == (41, 500)
    assert list(msgs.joint_trajectory.joint_names) == list(JOINT_STATE_NAMES)
    assert len(msgs.joint_trajectory.points) == len(msgs.body_trajectory.points) == item.num_frames


def test_body_trajectory_holds_the_object_pose_and_global_joint_rotations():
    item = make_interaction(frames=5)
    body = multidof_to_array(interaction_to_messages(item, "map").body_trajectory)
    assert body.names == ["object"] + list(JOINT_NAMES) == list(BODY_TRAJECTORY_NAMES)
    np.testing.assert_allclose(body.times, np.arange(5) / 30, atol=1e-9)
    # the object is the mesh-origin pose (obj_trans, obj_rot), not the centroid
    np.testing.assert_array_equal(body.transforms[0, :, :3], item.obj_trans)
    np.testing.assert_allclose(Rotation.from_quat(body.transforms[0, :, 3:]).as_matrix(), item.obj_rot, atol=1e-12)
    # joints: positions from item.joints, rotations = the library's forward kinematics
    np.testing.assert_array_equal(body.transforms[1:, :, :3].transpose(1, 0, 2), item.joints)
    _, global_rot = forward_kinematics(smplx_params_to_local(item.root_orient, item.pose_body),
                                       item.joints[:, 0], item.rest_offsets)
    rots = Rotation.from_quat(body.transforms[1:, :, 3:].reshape(-1, 4)).as_matrix().reshape(24, 5, 3, 3)
    np.testing.assert_allclose(rots.transpose(1, 0, 2, 3)[:, :22], global_rot[:, :22], atol=1e-9)
    np.testing.assert_allclose(rots[0], Rotation.from_rotvec(item.root_orient).as_matrix(), atol=1e-12)
    for finger, wrist in (("left_middle1", "left_wrist"), ("right_middle1", "right_wrist")):
        np.testing.assert_allclose(rots[JOINT_NAMES.index(finger)], rots[JOINT_NAMES.index(wrist)], atol=1e-12)


def test_paths_are_pelvis_and_object_centroid_at_frame_times():
    item = make_interaction(frames=6, fps=30)
    msgs = interaction_to_messages(item, "map", stamp=3.0)
    np.testing.assert_allclose(path_positions(msgs.human_path), item.joints[:, 0], atol=0)
    np.testing.assert_allclose(path_positions(msgs.object_path), item.object_centroids(), atol=1e-15)
    for path in (msgs.human_path, msgs.object_path):
        np.testing.assert_allclose(path_times(path), np.arange(6) / 30, atol=1e-9)
        assert all(ps.header.frame_id == "map" for ps in path.poses)


def test_a_body_trajectory_with_only_pelvis_and_object_is_completed_by_kinematics():
    item = make_interaction(frames=4)
    msgs = interaction_to_messages(item, "map")
    bt = msgs.body_trajectory
    keep = [0, 1]  # object, pelvis
    bt.joint_names = [bt.joint_names[i] for i in keep]
    for p in bt.points:
        p.transforms = [p.transforms[i] for i in keep]
    back = back_from(msgs, item)
    np.testing.assert_allclose(back.joints, item.joints, atol=1e-9)


def messages(frames=4):
    item = make_interaction(frames)
    return item, interaction_to_messages(item, "map", stamp=2.0)


def test_rejects_messages_that_disagree():
    item, msgs = messages()
    msgs.body_trajectory.points = msgs.body_trajectory.points[:3]
    with pytest.raises(MessageError, match="body_trajectory.points has 3 points but joint_trajectory.points has 4"):
        back_from(msgs, item)
    item, msgs = messages()
    msgs.body_trajectory.points[2].time_from_start = Duration(sec=0, nanosec=70_000_000)
    with pytest.raises(MessageError, match=r"body_trajectory.points\[2\].time_from_start is 0.070000 s"):
        back_from(msgs, item)
    item, msgs = messages()
    msgs.body_trajectory.header.stamp = Time(sec=9)
    with pytest.raises(MessageError, match="body_trajectory.header.stamp differs"):
        back_from(msgs, item)
    item, msgs = messages()
    for traj in (msgs.joint_trajectory, msgs.body_trajectory):
        traj.points[3].time_from_start = Duration(sec=0, nanosec=200_000_000)
    with pytest.raises(MessageError, match=r"joint_trajectory.points\[3\].time_from_start is 0.200000 s, not 0.100000"):
        back_from(msgs, item)


def test_rejects_bad_body_trajectory_names():
    item, msgs = messages()
    msgs.body_trajectory.joint_names = ["box"] + list(msgs.body_trajectory.joint_names[1:])
    with pytest.raises(MessageError, match="body_trajectory.joint_names has unknown names: 'box'"):
        back_from(msgs, item)
    item, msgs = messages()
    bt = msgs.body_trajectory
    bt.joint_names = list(bt.joint_names[1:])
    for p in bt.points:
        p.transforms = p.transforms[1:]
    with pytest.raises(MessageError, match="body_trajectory.joint_names has no 'object'"):
        back_from(msgs, item)
    item, msgs = messages()
    bt = msgs.body_trajectory
    bt.joint_names = list(bt.joint_names[:-1])
    for p in bt.points:
        p.transforms = p.transforms[:-1]
    with pytest.raises(MessageError, match="body_trajectory.joint_names is missing 1 joints: 'right_middle1'"):
        back_from(msgs, item)


def test_rejects_bad_side_inputs():
    item, msgs = messages()
    base = dict(obj_name="box", obj_vertices=item.obj_vertices, obj_faces=item.obj_faces, betas=item.betas,
                rest_offsets=item.rest_offsets, trans2joint=item.trans2joint)
    for key, value, field in (("rest_offsets", np.zeros((22, 3)), r"rest_offsets has shape \(22, 3\)"),
                              ("trans2joint", [0, np.nan, 0], r"trans2joint\[1\] must be finite"),
                              ("obj_faces", item.obj_faces + 100, "obj_faces index out of range")):
        with pytest.raises(MessageError, match=field):
            messages_to_interaction(msgs.joint_trajectory, msgs.body_trajectory, **{**base, key: value})
