"""Closest surface points and normals, used to put hands on objects."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dechoi_ros.objects.catalog import make_object
from dechoi_ros.objects.surface import closest_surface_points


def test_box_face_points_normals_and_distances():
    box = trimesh.creation.box(extents=(0.6, 0.4, 0.3))
    queries = np.array([[0.5, 0.0, 0.0], [0.0, -0.45, 0.05], [0.1, 0.05, 0.4]])
    points, normals, distance = closest_surface_points(box, queries)
    np.testing.assert_allclose(points, [[0.3, 0.0, 0.0], [0.0, -0.2, 0.05], [0.1, 0.05, 0.15]], atol=1e-9)
    np.testing.assert_allclose(normals, [[1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-9)
    np.testing.assert_allclose(distance, [0.2, 0.25, 0.25], atol=1e-9)


def test_points_lie_on_the_catalog_mesh_and_normals_face_the_query():
    lamp = make_object("floorlamp")
    queries = np.random.default_rng(0).uniform(lamp.bounds[0] - 0.3, lamp.bounds[1] + 0.3, size=(300, 3))
    points, normals, distance = closest_surface_points(lamp, queries)
    assert np.abs(trimesh.proximity.signed_distance(lamp, points)).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(queries - points, axis=1), distance, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    outside = ~lamp.contains(queries) & (distance > 1e-3)
    facing = ((queries - points)[outside] * normals[outside]).sum(axis=1)
    assert (facing > -1e-9).mean() > 0.98  # outside points see the outward side (edges may tie)


def test_empty_query():
    points, normals, distance = closest_surface_points(make_object("smallbox"), np.zeros((0, 3)))
    assert points.shape == (0, 3) and normals.shape == (0, 3) and distance.shape == (0,)
    assert distance.sum() == pytest.approx(0.0)
