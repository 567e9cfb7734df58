"""The 24-joint skeleton of DESIGN.md.

SMPL-X body joints 0-21 (pelvis .. right_wrist) plus the left and right
middle-finger base (SMPL-X joints 28 and 43, children of the wrists).
"""
from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_middle1", "right_middle1",
)
NUM_JOINTS = 24
#: Joints with a rotation in the feature (the 22 SMPL-X body joints).
NUM_ROT_JOINTS = 22
#: Parent of each joint (-1 for the root).
PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)
#: Index of each of our 24 joints in the SMPL-X joint output.
SMPLX_JOINT_INDEX: tuple[int, ...] = tuple(range(22)) + (28, 43)

PELVIS = 0
LEFT_ANKLE, RIGHT_ANKLE = 7, 8
LEFT_TOE, RIGHT_TOE = 10, 11
LEFT_WRIST, RIGHT_WRIST = 20, 21
LEFT_HAND, RIGHT_HAND = 22, 23
HAND_JOINTS = (LEFT_HAND, RIGHT_HAND)
FOOT_JOINTS = (LEFT_ANKLE, RIGHT_ANKLE, LEFT_TOE, RIGHT_TOE)

PARENTS_ARRAY = np.asarray(PARENTS, dtype=np.int64)
