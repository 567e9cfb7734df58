"""Canonical frame of a window: first-frame root facing +y, first root xy at the origin.

The transform is a yaw ``yaw`` about world z and a floor offset ``offset`` (x, y):
``x_canonical = Rz(yaw) @ (x_world - [offset, 0])``; heights are untouched, so
the floor stays at z = 0. The root's forward axis is the SMPL-X model +z mapped
by the pelvis's global rotation (:func:`dechoi_ros.body.rotations.heading_angle`).
"""
from __future__ import annotations

import numpy as np

from dechoi_ros.body.rotations import heading_angle, yaw_rotation

#: The heading every window's first frame is turned to: world +y.
CANONICAL_HEADING = np.pi / 2


def canonical_transform(root_pos0: np.ndarray, root_rot0: np.ndarray) -> tuple[float, np.ndarray]:
    """(yaw, offset (2,)) that canonicalise a window whose first root is at ``root_pos0`` with rotation ``root_rot0``."""
    h = float(heading_angle(np.asarray(root_rot0, dtype=np.float64)))
    yaw = float((CANONICAL_HEADING - h + np.pi) % (2 * np.pi) - np.pi)
    return yaw, np.asarray(root_pos0, dtype=np.float64)[:2].copy()


def _rz(yaw: float) -> np.ndarray:
    return np.asarray(yaw_rotation(np.asarray(yaw, dtype=np.float64)))


def apply_to_points(points: np.ndarray, yaw: float, offset: np.ndarray) -> np.ndarray:
    """World -> canonical for points ``(..., 3)``."""
    shift = np.array([offset[0], offset[1], 0.0])
    return (np.asarray(points, np.float64) - shift) @ _rz(yaw).T


def apply_to_rotations(rot: np.ndarray, yaw: float) -> np.ndarray:
    """World -> canonical for global rotations ``(..., 3, 3)``."""
    return _rz(yaw) @ np.asarray(rot, np.float64)


def invert_points(points: np.ndarray, yaw: float, offset: np.ndarray) -> np.ndarray:
    """Canonical -> world for points ``(..., 3)``."""
    shift = np.array([offset[0], offset[1], 0.0])
    return np.asarray(points, np.float64) @ _rz(yaw) + shift


def invert_rotations(rot: np.ndarray, yaw: float) -> np.ndarray:
    """Canonical -> world for rotations ``(..., 3, 3)``."""
    return _rz(yaw).T @ np.asarray(rot, np.float64)
