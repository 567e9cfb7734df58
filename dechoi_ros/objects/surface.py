"""Closest points on an object's surface, for placing hands on it (dataset generator, contact checks)."""
from __future__ import annotations

import numpy as np
import trimesh


def closest_surface_points(mesh: trimesh.Trimesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each query point: the closest surface point (N,3), the outward face normal there (N,3), the distance (N,).

    Uses trimesh's rtree-accelerated proximity query; the normal is that of the
    triangle the closest point lies on, so a hand placed at ``point + r * normal``
    sits just outside the surface.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    closest, distance, triangle = trimesh.proximity.closest_point(mesh, points)
    normals = np.asarray(mesh.face_normals)[triangle]
    return np.asarray(closest), normals, np.asarray(distance)
