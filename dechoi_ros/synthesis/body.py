"""The body-model calls synthesis needs, in one place: skeleton of a shape, standing height, posed vertices.

Everything goes through :class:`dechoi_ros.body.body_model.BodyModel` (a real
SMPL-X file when configured, else the shipped mannequin); one model instance
per gender is kept for the process.
"""
from __future__ import annotations

import numpy as np


def default_body_model(gender: str = "neutral"):
    """The configured SMPL-X file or the shipped mannequin (BodyModel caches one instance per file)."""
    from dechoi_ros.body.body_model import BodyModel

    return BodyModel.load(gender=gender)


def _model(body_model, gender: str = "neutral"):
    return body_model if body_model is not None else default_body_model(gender)


def skeleton(betas: np.ndarray, body_model=None) -> tuple[np.ndarray, np.ndarray]:
    """(rest_offsets (24, 3), trans2joint (3,)) of a body shape, as the data records store them."""
    from dechoi_ros.body.body_model import rest_offsets_from_joints, trans2joint_from_joints

    rest = np.asarray(_model(body_model).rest_joints(np.asarray(betas, np.float64)), np.float64)
    return (np.asarray(rest_offsets_from_joints(rest), np.float64),
            np.asarray(trans2joint_from_joints(rest), np.float64).reshape(3))


def posed_vertices(betas, root_orient, pose_body, trans, gender: str = "neutral", body_model=None) -> np.ndarray:
    """(T, V, 3) world vertices of SMPL-X parameters."""
    model = _model(body_model, gender)
    out = model.forward(np.asarray(betas, np.float64), np.asarray(root_orient, np.float64).reshape(-1, 3),
                        np.asarray(pose_body, np.float64).reshape(-1, 63), np.asarray(trans, np.float64).reshape(-1, 3))
    return np.asarray(out.vertices, np.float64)


def body_faces(gender: str = "neutral", body_model=None) -> np.ndarray:
    return np.asarray(_model(body_model, gender).faces, np.int64)


def floor_offset(betas, root_orient, pose_body, body_model=None) -> float:
    """The ``trans`` z that puts the lowest vertex of this pose (at trans z = 0) on the floor."""
    verts = posed_vertices(betas, root_orient[None], pose_body[None], np.zeros((1, 3)), body_model=body_model)
    return float(-verts[0, :, 2].min())
