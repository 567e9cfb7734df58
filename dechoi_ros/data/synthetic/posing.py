"""Whole-body posing from a few controls per frame (pelvis, spine lean, end-effector targets).

Global rotations are built joint by joint down the tree with analytic IK for
the legs and arms (:mod:`.ik`); positions follow by forward kinematics on the
subject's rest offsets, so the returned joints are exactly the FK of the
returned rotations (and of the SMPL-X parameters derived from them).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dechoi_ros.data.synthetic.ik import (
    MODEL_TO_WORLD, aim_rotation, bend_reference, body_rotation, heading_vectors, normalize, rot_x, rot_y, rot_z,
    two_bone_positions,
)
from dechoi_ros.data.synthetic.subjects import SubjectBody

#: Model-frame reference directions that fix limb twist: legs face forward, arms' rest "back".
LEG_REF = np.array([0.0, 0.0, 1.0])
ARM_REF = np.array([0.0, 0.0, -1.0])
PALM_REST = np.array([0.0, -1.0, 0.0])  # T-pose palms face down

LEGS = ((1, 4, 7, 10), (2, 5, 8, 11))          # hip, knee, ankle, toe
ARMS = ((13, 16, 18, 20, 22), (14, 17, 19, 21, 23))  # collar, shoulder, elbow, wrist, hand


@dataclass
class Controls:
    """Per-frame pose controls (T frames); angles in radians, positions in world metres."""

    pelvis: np.ndarray        # (T, 3)
    heading: np.ndarray       # (T,) facing direction of the pelvis
    spine_pitch: np.ndarray   # (T,) total forward lean, spread over the three spine joints
    spine_yaw: np.ndarray     # (T,) upper-body twist towards the left (+)
    head_pitch: np.ndarray    # (T,) extra neck/head pitch (look down +)
    ankles: np.ndarray        # (T, 2, 3) ankle targets, left then right
    foot_yaw: np.ndarray      # (T, 2)
    foot_pitch: np.ndarray    # (T, 2) toe-down positive
    hands: np.ndarray         # (T, 2, 3) hand-joint (22/23) targets
    wrist_rot: np.ndarray     # (T, 2, 3, 3) global wrist rotations
    elbow_pole: np.ndarray    # (T, 2, 3) direction the elbows point to
    pelvis_pitch: np.ndarray | None = None  # (T,) pelvis tilt forward


def pose_body(body: SubjectBody, c: Controls) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions (T, 24, 3) and rotations (T, 24, 3, 3) for the controls."""
    off = body.rest_offsets
    T = len(c.pelvis)
    G = np.zeros((T, 24, 3, 3))
    P = np.zeros((T, 24, 3))
    pelvis_pitch = c.pelvis_pitch if c.pelvis_pitch is not None else 0.3 * c.spine_pitch
    G[:, 0] = body_rotation(c.heading) @ rot_x(pelvis_pitch)
    P[:, 0] = c.pelvis
    # Spine: the remaining lean and the twist spread over spine1..spine3.
    rest_pitch = (c.spine_pitch - pelvis_pitch) / 3.0
    local_spine = rot_y(c.spine_yaw / 3.0) @ rot_x(rest_pitch)
    for j, parent in ((3, 0), (6, 3), (9, 6)):
        P[:, j] = P[:, parent] + _apply(G[:, parent], off[j])
        G[:, j] = G[:, parent] @ local_spine
    # Neck and head: keep the gaze level-ish, then add the look-down pitch.
    look = rot_x(0.5 * (c.head_pitch - 0.6 * c.spine_pitch))
    P[:, 12] = P[:, 9] + _apply(G[:, 9], off[12])
    G[:, 12] = G[:, 9] @ look
    P[:, 15] = P[:, 12] + _apply(G[:, 12], off[15])
    G[:, 15] = G[:, 12] @ look
    fw, _ = heading_vectors(c.heading)
    for side, (hip, knee, ankle, toe) in enumerate(LEGS):
        P[:, hip] = P[:, 0] + _apply(G[:, 0], off[hip])
        fy = c.foot_yaw[:, side]
        foot_fw, _ = heading_vectors(fy)
        pole = normalize(foot_fw + 0.15 * (fw - foot_fw))
        l1, l2 = body.bone(knee), body.bone(ankle)
        mid, end, normal = two_bone_positions(P[:, hip], c.ankles[:, side], l1, l2, pole)
        G[:, hip] = aim_rotation(off[knee], LEG_REF, mid - P[:, hip], bend_reference(normal, mid - P[:, hip]))
        P[:, knee] = P[:, hip] + _apply(G[:, hip], off[knee])
        G[:, knee] = aim_rotation(off[ankle], LEG_REF, end - P[:, knee], bend_reference(normal, end - P[:, knee]))
        P[:, ankle] = P[:, knee] + _apply(G[:, knee], off[ankle])
        G[:, ankle] = rot_z(fy) @ MODEL_TO_WORLD @ rot_x(c.foot_pitch[:, side])
        P[:, toe] = P[:, ankle] + _apply(G[:, ankle], off[toe])
        G[:, toe] = G[:, ankle]
    for side, (collar, shoulder, elbow, wrist, hand) in enumerate(ARMS):
        P[:, collar] = P[:, 9] + _apply(G[:, 9], off[collar])
        G[:, collar] = G[:, 9]
        P[:, shoulder] = P[:, collar] + _apply(G[:, collar], off[shoulder])
        Gw = c.wrist_rot[:, side]
        wrist_target = c.hands[:, side] - _apply(Gw, off[hand])
        pole = c.elbow_pole[:, side]
        l1, l2 = body.bone(elbow), body.bone(wrist)
        mid, end, normal = two_bone_positions(P[:, shoulder], wrist_target, l1, l2, pole)
        up_dir, fore_dir = mid - P[:, shoulder], end - mid
        G[:, shoulder] = aim_rotation(off[elbow], ARM_REF, up_dir, bend_reference(normal, up_dir))
        P[:, elbow] = P[:, shoulder] + _apply(G[:, shoulder], off[elbow])
        G[:, elbow] = aim_rotation(off[wrist], ARM_REF, fore_dir, bend_reference(normal, fore_dir))
        P[:, wrist] = P[:, elbow] + _apply(G[:, elbow], off[wrist])
        G[:, wrist] = Gw
        P[:, hand] = P[:, wrist] + _apply(Gw, off[hand])
        G[:, hand] = Gw
    return P, G


def hand_rotation(body: SubjectBody, side: int, fingers: np.ndarray, palm: np.ndarray) -> np.ndarray:
    """Global wrist rotation with the fingers along ``fingers`` and the palm facing ``palm`` (world)."""
    hand = 22 + side
    return aim_rotation(body.rest_offsets[hand], PALM_REST, fingers, palm)


def _apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,j->...i", R, v)
