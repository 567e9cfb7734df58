"""The 216-d per-frame feature layout of DESIGN.md, shared by data, models and metrics.

object centroid (3) | object rotation relative to the window reference (9) |
24 global joint positions (72) | 22 global joint rotations as 6D (132).
"""
from __future__ import annotations

FPS = 30
WINDOW = 120
TRAIN_STRIDE = 30

OBJ_POS = slice(0, 3)
OBJ_ROT = slice(3, 12)
JOINT_POS = slice(12, 84)
JOINT_ROT6D = slice(84, 216)
ROOT_POS = slice(12, 15)
FEATURE_DIM = 216
#: Channels min-max normalised to [-1, 1] (positions); rotations are left as they are.
POSITION_CHANNELS = tuple(range(0, 3)) + tuple(range(12, 84))

#: Record keys of the FullBodyManipulation processed files, plus obj_name and text.
RECORD_KEYS = (
    "seq_name", "betas", "gender", "trans", "root_orient", "pose_body",
    "rest_offsets", "trans2joint", "obj_trans", "obj_rot", "obj_scale",
    "obj_name", "text",
)
