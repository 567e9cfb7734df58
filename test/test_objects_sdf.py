"""Object SDF grids: exact where they must be, close to analytic SDFs, correct sign, cached, differentiable."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dechoi_ros.objects.catalog import make_object
from dechoi_ros.objects.sdf import ObjectSDF, signed_distance

SIZE = np.array([0.6, 0.4, 0.3])
BOX = trimesh.creation.box(extents=SIZE)
SPHERE_R = 0.3
SPHERE = trimesh.creation.icosphere(subdivisions=3, radius=SPHERE_R)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DECHOI_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def box_sdf(p: np.ndarray) -> np.ndarray:
    q = np.abs(p) - SIZE / 2
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def test_exact_signed_distance_matches_analytic_box_and_sign_convention():
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.6, 0.6, size=(3000, 3))
    np.testing.assert_allclose(signed_distance(BOX, points), box_sdf(points), atol=1e-9)
    assert signed_distance(BOX, np.zeros((1, 3)))[0] == pytest.approx(-0.15)


def test_open_mesh_falls_back_to_winding_number_sign():
    open_box = BOX.copy()
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)  # drop one face: no longer watertight
    assert not open_box.is_watertight
    values = signed_distance(open_box, np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    assert values[0] < 0 < values[1]


def test_trilinear_is_exact_at_grid_nodes():
    sdf = ObjectSDF(BOX, resolution=24, margin=0.05)
    np.testing.assert_allclose(sdf.query(sdf.node_points()), sdf.values.reshape(-1), atol=1e-6)
    grid = torch.tensor(sdf.node_points())
    np.testing.assert_allclose(sdf.query_torch(grid).numpy(), sdf.values.reshape(-1), atol=1e-6)


def test_sphere_grid_matches_analytic_sdf_within_a_cell():
    sdf = ObjectSDF(SPHERE, resolution=36, margin=0.05)
    points = np.random.default_rng(1).uniform(-0.35, 0.35, size=(5000, 3))
    analytic = np.linalg.norm(points, axis=1) - SPHERE_R
    assert np.abs(sdf.query(points) - analytic).max() < sdf.cell_size
    assert sdf.query(np.zeros((1, 3)))[0] == pytest.approx(-SPHERE_R, abs=sdf.cell_size)  # the kink at the centre


@settings(max_examples=40, deadline=None)
@given(points=arrays(np.float64, st.tuples(st.integers(1, 50), st.just(3)),
                     elements=st.floats(-0.4, 0.4, allow_nan=False)))
def test_box_grid_matches_analytic_sdf_within_a_cell(points):
    sdf = _box_sdf()
    points = np.clip(points, sdf.origin, sdf.upper)  # inside the grid; outside it the value is a bound (below)
    assert np.abs(sdf.query(points) - box_sdf(points)).max() <= sdf.cell_size


_BOX_SDF: list[ObjectSDF] = []


def _box_sdf() -> ObjectSDF:
    if not _BOX_SDF:
        _BOX_SDF.append(ObjectSDF(BOX, resolution=40, margin=0.1, use_cache=False))
    return _BOX_SDF[0]


def test_points_outside_the_grid_get_a_conservative_positive_value():
    sdf = ObjectSDF(BOX, resolution=24, margin=0.05)
    far = np.array([[3.0, 0.0, 0.0], [0.0, -2.0, 1.0], [10.0, 10.0, 10.0]])
    values = sdf.query(far)
    assert (values > 0).all()
    assert (values >= box_sdf(far) - sdf.cell_size).all()
    assert sdf.query(np.array([[5.0, 0, 0]]))[0] > sdf.query(np.array([[3.0, 0, 0]]))[0]
    np.testing.assert_allclose(sdf.query_torch(torch.tensor(far)).numpy(), values, atol=1e-6)


def test_catalog_object_sign_inside_and_outside():
    chair = make_object("woodchair")
    sdf = ObjectSDF(chair, resolution=48)
    seat_z = 0.44
    assert sdf.query(np.array([[0.0, 0.0, seat_z]]))[0] < 0  # inside the seat board
    assert sdf.query(np.array([[0.0, 0.0, 0.2]]))[0] > 0.05  # under the seat, between the legs
    assert sdf.query(np.array([[0.0, -0.6, 0.5]]))[0] > 0.3  # in front of the chair


def test_grids_are_cached_on_disk_by_mesh_hash(private_cache):
    first = ObjectSDF(SPHERE, resolution=20)
    files = list((private_cache / "sdf").glob("*.npy"))
    assert len(files) == 1
    np.testing.assert_array_equal(np.load(files[0]), first.values)
    np.testing.assert_array_equal(ObjectSDF(SPHERE, resolution=20).values, first.values)
    ObjectSDF(SPHERE, resolution=21)
    moved = SPHERE.copy()
    moved.apply_translation([0.1, 0, 0])
    ObjectSDF(moved, resolution=20)
    assert len(list((private_cache / "sdf").glob("*.npy"))) == 3
    np.testing.assert_allclose(ObjectSDF(SPHERE, resolution=20, use_cache=False).values, first.values)


def test_grid_respects_resolution_and_minimum_cell():
    coarse = ObjectSDF(BOX, resolution=16, margin=0.1, use_cache=False)
    assert max(coarse.shape) == 16
    assert coarse.cell_size == pytest.approx((0.6 + 0.2) / 15)
    capped = ObjectSDF(BOX, resolution=500, margin=0.1, min_cell=0.02, use_cache=False)
    assert capped.cell_size == pytest.approx(0.02) and max(capped.shape) <= 41
    with pytest.raises(ValueError, match="resolution"):
        ObjectSDF(BOX, resolution=1)


def test_torch_query_matches_numpy_and_is_differentiable():
    sdf = ObjectSDF(SPHERE, resolution=40, margin=0.05)
    rng = np.random.default_rng(2)
    points = rng.uniform(-0.3, 0.3, size=(200, 3))
    points = points[np.abs(np.linalg.norm(points, axis=1) - SPHERE_R) > 0.06]  # away from the surface kink-free
    tensor = torch.tensor(points, requires_grad=True)
    values = sdf.query_torch(tensor)
    np.testing.assert_allclose(values.detach().numpy(), sdf.query(points), atol=1e-6)
    values.sum().backward()
    direction = points / np.linalg.norm(points, axis=1, keepdims=True)
    cosine = (tensor.grad.numpy() * direction).sum(axis=1) / np.linalg.norm(tensor.grad.numpy(), axis=1)
    assert np.median(cosine) > 0.95  # the gradient points away from the centre, like the true SDF's
    batch = torch.zeros((2, 5, 3), dtype=torch.float32)
    assert sdf.query_torch(batch).shape == (2, 5) and sdf.query_torch(batch).dtype == torch.float32


def test_catalog_sdf_is_reused_within_a_process():
    from dechoi_ros.objects.sdf import catalog_sdf

    first = catalog_sdf("smallbox", resolution=16)
    assert catalog_sdf("smallbox", resolution=16) is first
    assert first.query(np.array([[0.0, 0.0, 0.13]]))[0] < -0.1  # the box centre is inside


def test_default_grid_resolves_a_thin_lamp_pole():
    lamp = make_object("floorlamp")
    sdf = ObjectSDF(lamp)
    pole = np.array([[0.0, 0.0, z] for z in (0.4, 0.8, 1.2)])
    assert (sdf.query(pole) < 0).all()  # the 1.3 cm pole is inside, not smoothed away
    assert (sdf.query(pole + [0.05, 0.0, 0.0]) > 0.02).all()
