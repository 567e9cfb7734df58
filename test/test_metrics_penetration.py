"""Penetration against analytic SDFs (sphere, box) with known depths."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics import penetration


def sphere_sdf(radius: float):
    return lambda p: np.linalg.norm(p, axis=-1) - radius


def box_sdf(half: np.ndarray):
    def sdf(p):
        q = np.abs(p) - half
        return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    return sdf


def _world(local: np.ndarray, rot: np.ndarray, trans: np.ndarray, scale: float = 1.0) -> np.ndarray:
    return scale * np.einsum("tij,tvj->tvi", rot, local) + trans[:, None]


def test_points_at_known_depth_in_a_posed_sphere():
    # Per frame: 2 points 0.1 and 0.3 deep inside a radius-0.5 sphere, 2 outside.
    local = np.array([[0.4, 0, 0], [0, 0.2, 0], [0, 0, 0.9], [2.0, 2.0, 0]])
    frames = 5
    rot = Rotation.random(frames, random_state=3).as_matrix()
    trans = np.random.default_rng(3).normal(size=(frames, 3))
    verts = _world(np.broadcast_to(local, (frames, 4, 3)), rot, trans)
    expected = (0.1 + 0.3 + 0 + 0) / 4
    assert penetration(verts, rot, trans, sphere_sdf(0.5)) == pytest.approx(expected, rel=1e-9)
    # vertex_index selects vertices (P_hand): only the two inside points
    assert penetration(verts, rot, trans, sphere_sdf(0.5), [0, 1]) == pytest.approx(0.2, rel=1e-9)
    assert penetration(verts, rot, trans, sphere_sdf(0.5), [2, 3]) == 0.0


def test_scale_maps_points_and_distances_back_to_metres():
    # A unit-radius rest sphere scaled by 0.5: a point 0.1 m deep in the world sphere.
    local_world = np.array([[[0.4, 0.0, 0.0]]]).repeat(3, 0)
    rot = np.broadcast_to(np.eye(3), (3, 3, 3))
    trans = np.zeros((3, 3))
    assert penetration(local_world, rot, trans, sphere_sdf(1.0), obj_scale=0.5) == pytest.approx(0.1)
    with pytest.raises(DechoiError, match="obj_scale"):
        penetration(local_world, rot, trans, sphere_sdf(1.0), obj_scale=0.0)


def test_scene_sdf_with_identity_pose_and_box():
    pts = np.array([[[0.0, 0.0, 0.05], [0.0, 0.0, -0.3], [5.0, 0.0, 0.0]]])  # (1, 3, 3)
    half = np.array([1.0, 1.0, 0.1])  # a slab: depths 0.05, 0 (outside below), 0
    assert penetration(pts, None, None, box_sdf(half)) == pytest.approx(0.05 / 3)


@pytest.mark.parametrize("scale", [None, 0.6, np.linspace(0.5, 1.5, 6)])
def test_bounds_skip_outside_points_without_changing_the_result(scale):
    rng = np.random.default_rng(0)
    verts = rng.uniform(-2, 2, size=(6, 400, 3))
    rot = Rotation.random(6, random_state=0).as_matrix()
    trans = rng.normal(scale=0.2, size=(6, 3))
    calls = []

    def counting_sdf(p):
        calls.append(len(p))
        return sphere_sdf(0.7)(p)

    full = penetration(verts, rot, trans, counting_sdf, obj_scale=scale)
    queried_full = sum(calls)
    calls.clear()
    boxed = penetration(verts, rot, trans, counting_sdf, obj_scale=scale,
                        bounds=(-np.full(3, 0.7), np.full(3, 0.7)))
    assert boxed == pytest.approx(full, rel=1e-12)
    assert full > 0 and sum(calls) < queried_full / 5


def test_bad_sdf_output_is_reported():
    with pytest.raises(DechoiError, match="sdf_fn returned"):
        penetration(np.zeros((2, 3, 3)), None, None, lambda p: np.zeros(1))


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 0.49), st.integers(0, 1000))
def test_depth_of_a_point_on_a_random_ray(depth, seed):
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    point = (0.5 - depth) * direction
    rot = Rotation.random(1, random_state=seed).as_matrix()
    trans = rng.normal(size=(1, 3))
    verts = _world(point[None, None], rot, trans)
    assert penetration(verts, rot, trans, sphere_sdf(0.5)) == pytest.approx(depth, abs=1e-9)


def test_with_the_object_sdf_grid_of_a_box():
    """The real ObjectSDF (trilinear grid) as ``sdf_fn``, its grid box as ``bounds``."""
    trimesh = pytest.importorskip("trimesh")
    sdf_mod = pytest.importorskip("dechoi_ros.objects.sdf", reason="objects/sdf.py not available")
    grid = sdf_mod.ObjectSDF(trimesh.creation.box(extents=[0.6, 0.4, 0.4]), resolution=48, use_cache=False)
    local = np.array([[0.25, 0.0, 0.0], [0.0, 0.17, 0.0], [0.0, 0.0, 0.5]])  # 5 cm, 3 cm deep, outside
    rot = Rotation.from_euler("z", [[0.3], [1.2]]).as_matrix()
    trans = np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, 0.8]])
    verts = _world(np.broadcast_to(local, (2, 3, 3)), rot, trans)
    value = penetration(verts, rot, trans, grid.query, bounds=(grid.origin, grid.upper))
    assert value == pytest.approx((0.05 + 0.03) / 3, abs=1e-3)


def test_one_pass_for_several_vertex_sets_equals_separate_calls():
    from dechoi_ros.metrics import penetrations

    rng = np.random.default_rng(3)
    verts = rng.uniform(-1, 1, size=(5, 300, 3))
    rot = Rotation.random(5, random_state=3).as_matrix()
    trans = rng.normal(scale=0.1, size=(5, 3))
    hands = np.arange(0, 300, 7)
    sdf = sphere_sdf(0.6)
    box = (-np.full(3, 0.6), np.full(3, 0.6))
    both = penetrations(verts, rot, trans, sdf, {"hand": hands, "body": None}, obj_scale=0.8, bounds=box)
    assert both["hand"] == pytest.approx(penetration(verts, rot, trans, sdf, hands, obj_scale=0.8), rel=1e-12)
    assert both["body"] == pytest.approx(penetration(verts, rot, trans, sdf, None, obj_scale=0.8), rel=1e-12)
    assert both["hand"] > 0 and both["body"] > 0


def test_box_with_an_unbounded_side_gives_the_same_result():
    """A half-open box (the SDF is negative down to z = -inf) skips only points it may skip."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1.5, 1.5, size=(3, 500, 3))

    def slab(p):  # solid below z = 0.2 inside |x|, |y| < 0.5
        return box_sdf(np.array([0.5, 0.5, 50.0]))(p - np.array([0.0, 0.0, -49.8]))

    full = penetration(pts, None, None, slab)
    half_open = penetration(pts, None, None, slab,
                            bounds=(np.array([-0.5, -0.5, -np.inf]), np.array([0.5, 0.5, 0.2])))
    assert full > 0 and half_open == pytest.approx(full, rel=1e-12)
