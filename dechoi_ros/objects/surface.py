"""Closest points on an object's surface, for placing hands on it (dataset generator, contact checks).

libigl's AABB query is used rather than ``trimesh.proximity.closest_point``: the
results agree to 1e-8 m, and libigl is 20-35x faster (1000 points on the
3368-face clothesstand: 0.03 s against 1.09 s on this 2-core machine).
"""
from __future__ import annotations

import numpy as np
import trimesh


def closest_surface_points(mesh: trimesh.Trimesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each query point: the closest surface point (N,3), the outward face normal there (N,3), the distance (N,).

    The normal is that of the triangle the closest point lies on, so a hand placed
    at ``point + r * normal`` sits just outside the surface.
    """
    import igl

    points = np.array(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    squared, triangle, closest = igl.point_mesh_squared_distance(points, vertices, faces)
    normals = np.asarray(mesh.face_normals)[np.asarray(triangle)]
    return np.asarray(closest), normals, np.sqrt(np.maximum(np.asarray(squared), 0.0))
