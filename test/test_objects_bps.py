"""BPS codes: the shipped basis, exact nearest-point deltas, invariance to where the object stands."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import cdist

from dechoi_ros.objects.bps import (
    BASIS_FILE, N_BASIS, bps_encode, bps_encode_batch, generate_basis, load_basis, mesh_bps,
)
from dechoi_ros.objects.catalog import make_object, object_centroid
from dechoi_ros.objects.sdf import signed_distance

coords = st.floats(-2.0, 2.0, allow_nan=False, width=32)


def test_shipped_basis_is_reproducible_from_its_seed():
    shipped = np.load(BASIS_FILE)
    assert shipped.shape == (N_BASIS, 3) and shipped.dtype == np.float32
    np.testing.assert_array_equal(shipped, generate_basis())
    np.testing.assert_array_equal(load_basis(), shipped)


def test_basis_is_uniform_in_the_unit_ball():
    radii = np.linalg.norm(load_basis(), axis=1)
    assert radii.max() <= 1.0
    # Uniform in volume: a fraction r^3 of the points lies within radius r.
    for r in (0.5, 0.8):
        assert np.mean(radii < r) == pytest.approx(r ** 3, abs=0.04)
    assert np.abs(load_basis().mean(axis=0)).max() < 0.05


@settings(max_examples=30, deadline=None)
@given(points=arrays(np.float64, st.tuples(st.integers(1, 60), st.just(3)), elements=coords))
def test_deltas_reach_the_exact_nearest_point(points):
    deltas = bps_encode(points)
    assert deltas.shape == (N_BASIS, 3)
    nearest = cdist(load_basis(), points).min(axis=1)
    np.testing.assert_allclose(np.linalg.norm(deltas, axis=1), nearest, atol=1e-5)
    # basis + delta is one of the object points
    landed = load_basis() + deltas
    assert cdist(landed, points).min(axis=1).max() < 1e-5


def test_sphere_deltas_equal_the_distance_to_the_sphere():
    n = 40000  # a dense Fibonacci sphere: sample spacing about 4 mm at r = 0.6
    i = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * i / n), np.pi * (1 + 5 ** 0.5) * i
    r = 0.6
    sphere = r * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)
    lengths = np.linalg.norm(bps_encode(sphere), axis=1)
    assert (lengths >= 0).all()
    np.testing.assert_allclose(lengths, np.abs(np.linalg.norm(load_basis(), axis=1) - r), atol=0.005)


@settings(max_examples=15, deadline=None)
@given(shift=arrays(np.float64, 3, elements=st.floats(-5.0, 5.0, allow_nan=False)),
       name=st.sampled_from(["largebox", "tripod", "whitechair"]))
def test_code_of_a_translated_object_recentred_is_unchanged(shift, name):
    mesh = make_object(name)
    moved = mesh.copy()
    moved.apply_translation(shift)
    np.testing.assert_allclose(mesh_bps(moved), mesh_bps(mesh), atol=1e-4)
    points = mesh.sample(500, seed=1)
    np.testing.assert_allclose(bps_encode(points + shift - (points + shift).mean(0)),
                               bps_encode(points - points.mean(0)), atol=1e-5)


def test_mesh_code_sees_faces_not_only_vertices():
    """A box has 8 vertices; its code must still follow the faces: |delta| ~ distance to the surface."""
    box = make_object("largebox")
    center = object_centroid(box)
    code_lengths = np.linalg.norm(mesh_bps(box), axis=1)
    exact = np.abs(signed_distance(box, load_basis() + center))
    assert np.abs(code_lengths - exact).max() < 0.03
    vertex_only = np.linalg.norm(bps_encode(box.vertices - center), axis=1)
    assert np.abs(vertex_only - exact).max() > 0.1


def test_size_is_kept_not_rescaled_into_the_ball():
    """Basis + delta lands on the metric surface of the object, even for a lamp taller than the ball."""
    lamp = make_object("floorlamp")
    center = object_centroid(lamp)
    landed = load_basis() + mesh_bps(lamp) + center
    assert np.abs(signed_distance(lamp, landed)).max() < 1e-5
    bigger = lamp.copy()
    bigger.apply_scale(1.5)
    assert np.abs(mesh_bps(bigger) - mesh_bps(lamp)).max() > 0.1


def test_batch_matches_single_codes_and_accepts_ragged_sets():
    rng = np.random.default_rng(0)
    sets = [rng.normal(size=(n, 3)) for n in (5, 50, 500)]
    batch = bps_encode_batch(sets)
    assert batch.shape == (3, N_BASIS, 3)
    for k, points in enumerate(sets):
        np.testing.assert_array_equal(batch[k], bps_encode(points))


def test_bad_point_arrays_raise():
    with pytest.raises(ValueError, match="shape"):
        bps_encode(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="shape"):
        bps_encode(np.zeros((4, 2)))
