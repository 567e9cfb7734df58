"""Interaction (the result of a synthesis) <-> the action generator's output messages.

:func:`interaction_to_messages` gives the four messages the nodes publish, all
with the frame and stamp of the request that triggered them:

- ``joint_trajectory`` (JointTrajectory): ``root_orient`` + ``pose_body`` as
  the 66 axis-angle names of :mod:`msg_adapters.joints`, point i at ``i / fps``;
- ``body_trajectory`` (MultiDOFJointTrajectory): joint names
  ``["object"] + JOINT_NAMES`` (all 24 skeleton joints).  ``object`` is the
  object's mesh-origin pose (``obj_trans``, ``obj_rot``: the DESIGN convention
  for object poses, not the centroid); each skeleton joint is its global
  position (``item.joints``) and its global rotation, from forward kinematics of
  the axis-angles (parents chained with ``PARENTS``; the two middle-finger bases
  have no rotation of their own and take their wrist's);
- ``human_path`` / ``object_path`` (nav_msgs/Path): the pelvis and the object
  centroid per frame, stamped ``header + i / fps`` (see :mod:`msg_adapters.path`).

:func:`messages_to_interaction` inverts the two trajectories given what they do
not carry (object mesh, body shape, skeleton).  A ``body_trajectory`` with only
``object`` and ``pelvis`` (the minimum of DESIGN.md's table) is accepted too:
the other joints are then rebuilt by forward kinematics from ``rest_offsets``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Path
from scipy.spatial.transform import Rotation
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from dechoi_ros.body.skeleton import JOINT_NAMES, NUM_JOINTS, NUM_ROT_JOINTS, PARENTS
from dechoi_ros.data.layout import FPS
from dechoi_ros.errors import MessageError
from dechoi_ros.synthesis.interaction import Interaction
from msg_adapters.joints import as_axis_angles, axis_angles_to_joint_trajectory, joint_trajectory_to_axis_angles
from msg_adapters.multidof import array_to_multidof, multidof_to_array
from msg_adapters.path import array_to_path
from msg_adapters.stamps import finite_array, positive_scalar, same_stamp

OBJECT_NAME = "object"
BODY_TRAJECTORY_NAMES: tuple[str, ...] = (OBJECT_NAME,) + tuple(JOINT_NAMES)
_TIME_TOL = 1e-6    # s: two messages' point times must agree this well
_FPS_TOL = 5e-4     # s: each point within this of i / fps


@dataclass
class InteractionMessages:
    """The messages of one Interaction (module docstring)."""

    joint_trajectory: JointTrajectory
    body_trajectory: MultiDOFJointTrajectory
    human_path: Path
    object_path: Path


def global_rotations(aa) -> np.ndarray:
    """``(T, 24, 3, 3)`` global joint rotations of ``(T, 22, 3)`` SMPL-X axis-angles (finger bases = wrists)."""
    aa = as_axis_angles(aa, leading=(None,))
    t = aa.shape[0]
    local = Rotation.from_rotvec(aa.reshape(-1, 3)).as_matrix().reshape(t, NUM_ROT_JOINTS, 3, 3)
    out = np.empty((t, NUM_JOINTS, 3, 3))
    out[:, 0] = local[:, 0]
    for i in range(1, NUM_JOINTS):
        parent = out[:, PARENTS[i]]
        out[:, i] = parent @ local[:, i] if i < NUM_ROT_JOINTS else parent
    return out


def _rest_fk(global_rot: np.ndarray, pelvis: np.ndarray, rest_offsets: np.ndarray) -> np.ndarray:
    """``(T, 24, 3)`` joint positions: pelvis placed, the rest chained along the rest offsets."""
    pos = np.empty((len(pelvis), NUM_JOINTS, 3))
    pos[:, 0] = pelvis
    for i in range(1, NUM_JOINTS):
        p = PARENTS[i]
        pos[:, i] = pos[:, p] + global_rot[:, p] @ rest_offsets[i]
    return pos


def _axis_angles(item: Interaction) -> np.ndarray:
    """(T, 22, 3): ``root_orient`` then ``pose_body``."""
    t = item.num_frames
    return np.concatenate([item.root_orient[:, None], item.pose_body.reshape(t, NUM_ROT_JOINTS - 1, 3)], axis=1)


def joint_trajectory_of(item: Interaction, frame_id: str, stamp: Time | float | None = None) -> JointTrajectory:
    """The ``joint_trajectory`` of ``item`` (module docstring): the message a consumer waits for first, so a node
    can publish it before it builds the rest."""
    return axis_angles_to_joint_trajectory(_axis_angles(item), positive_scalar(item.fps, "Interaction.fps"),
                                           frame_id, stamp)


def body_trajectory_of(item: Interaction, frame_id: str, stamp: Time | float | None = None) -> MultiDOFJointTrajectory:
    """The ``body_trajectory`` of ``item`` (module docstring)."""
    fps = positive_scalar(item.fps, "Interaction.fps")
    t, aa = item.num_frames, _axis_angles(item)
    rots = global_rotations(aa)
    obj_rot = finite_array(item.obj_rot, "Interaction.obj_rot")
    transforms = np.empty((len(BODY_TRAJECTORY_NAMES), t, 7))
    transforms[0, :, :3] = finite_array(item.obj_trans, "Interaction.obj_trans")
    transforms[0, :, 3:] = Rotation.from_matrix(obj_rot).as_quat() if t else np.zeros((0, 4))
    transforms[1:, :, :3] = finite_array(item.joints, "Interaction.joints").transpose(1, 0, 2)
    if t:
        quats = Rotation.from_matrix(rots.reshape(-1, 3, 3)).as_quat().reshape(t, NUM_JOINTS, 4)
        transforms[1:, :, 3:] = quats.transpose(1, 0, 2)
    return array_to_multidof(transforms, list(BODY_TRAJECTORY_NAMES), 1.0 / fps, frame_id, stamp)


def interaction_to_messages(item: Interaction, frame_id: str, stamp: Time | float | None = None) -> InteractionMessages:
    """The joint/body trajectories and the two paths of ``item`` (module docstring)."""
    fps = positive_scalar(item.fps, "Interaction.fps")
    joint_trajectory = joint_trajectory_of(item, frame_id, stamp)
    body_trajectory = body_trajectory_of(item, frame_id, stamp)
    human_path = array_to_path(item.joints[:, 0], frame_id, stamp, dt=1.0 / fps)
    object_path = array_to_path(item.object_centroids(), frame_id, stamp, dt=1.0 / fps)
    return InteractionMessages(joint_trajectory, body_trajectory, human_path, object_path)


def _infer_fps(times: np.ndarray, fps: float | None) -> float:
    if fps is None:
        if len(times) < 2:
            return float(FPS)
        fps = float(np.round(1.0 / np.median(np.diff(times))))
        if not fps > 0:
            raise MessageError("joint_trajectory.points are too far apart to give a frame rate (under 1 Hz)")
    fps = positive_scalar(fps, "fps")
    off = np.abs(times - np.arange(len(times)) / fps)
    if len(times) and off.max() > _FPS_TOL:
        i = int(np.argmax(off))
        raise MessageError(f"joint_trajectory.points[{i}].time_from_start is {times[i]:.6f} s, "
                           f"not {i / fps:.6f} s of a uniform {fps:g} fps trajectory")
    return fps


def messages_to_interaction(joint_trajectory: JointTrajectory, body_trajectory: MultiDOFJointTrajectory, *,
                            obj_name: str, obj_vertices, obj_faces, betas, rest_offsets, trans2joint,
                            instruction: str = "", fps: float | None = None) -> Interaction:
    """An Interaction from the two trajectories plus what they do not carry (mesh, shape, skeleton).

    ``trans`` = pelvis position + ``trans2joint``; joints come from the body trajectory in
    ``JOINT_NAMES`` order; the object pose from its ``object`` transform; ``fps`` defaults to the
    points' spacing.  Raises MessageError when the two messages disagree in point count, times or stamp.
    """
    aa, times = joint_trajectory_to_axis_angles(joint_trajectory)
    body = multidof_to_array(body_trajectory)
    t = aa.shape[0]
    if t == 0:
        raise MessageError("joint_trajectory.points is empty: an interaction needs at least one frame")
    if body.transforms.shape[1] != t:
        raise MessageError(f"body_trajectory.points has {body.transforms.shape[1]} points but "
                           f"joint_trajectory.points has {t}")
    gap = np.abs(body.times - times)
    if gap.max() > _TIME_TOL:
        i = int(np.argmax(gap))
        raise MessageError(f"body_trajectory.points[{i}].time_from_start is {body.times[i]:.6f} s but "
                           f"joint_trajectory.points[{i}] is at {times[i]:.6f} s")
    if not same_stamp(joint_trajectory.header, body_trajectory.header):
        raise MessageError("body_trajectory.header.stamp differs from joint_trajectory.header.stamp "
                           "(answers to different requests?)")
    fps = _infer_fps(times, fps)

    index = {n: i for i, n in enumerate(body.names)}
    unknown = [n for n in body.names if n not in BODY_TRAJECTORY_NAMES]
    if unknown:
        raise MessageError(f"body_trajectory.joint_names has unknown names: {', '.join(map(repr, unknown[:3]))}")
    for required in (OBJECT_NAME, JOINT_NAMES[0]):
        if required not in index:
            raise MessageError(f"body_trajectory.joint_names has no {required!r}")
    missing = [n for n in JOINT_NAMES if n not in index]
    if missing and len(missing) != NUM_JOINTS - 1:
        raise MessageError(f"body_trajectory.joint_names is missing {len(missing)} joints: "
                           f"{', '.join(map(repr, missing[:3]))} (send all 24 joints, or only pelvis)")

    offsets = finite_array(rest_offsets, "rest_offsets", (NUM_JOINTS, 3))
    t2j = finite_array(trans2joint, "trans2joint", (3,))
    betas = finite_array(betas, "betas").reshape(-1)
    vertices = finite_array(obj_vertices, "obj_vertices", (None, 3))
    faces = np.asarray(obj_faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise MessageError(f"obj_faces must be an integer (F, 3) array, got {faces.dtype} {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise MessageError(f"obj_faces index out of range for {len(vertices)} obj_vertices")
    if not isinstance(obj_name, str) or not isinstance(instruction, str):
        raise MessageError("obj_name and instruction must be str")

    tf = body.transforms
    pelvis = tf[index[JOINT_NAMES[0]], :, :3]
    if missing:
        joints = _rest_fk(global_rotations(aa), pelvis, offsets)
    else:
        joints = tf[[index[n] for n in JOINT_NAMES], :, :3].transpose(1, 0, 2)
    obj = tf[index[OBJECT_NAME]]
    return Interaction(
        instruction=instruction, betas=betas, root_orient=aa[:, 0], pose_body=aa[:, 1:].reshape(t, -1),
        trans=pelvis + t2j, joints=joints, obj_trans=obj[:, :3], obj_rot=Rotation.from_quat(obj[:, 3:]).as_matrix(),
        obj_vertices=vertices, obj_faces=faces, obj_name=obj_name,
        fps=int(fps) if fps.is_integer() else fps, rest_offsets=offsets, trans2joint=t2j)
