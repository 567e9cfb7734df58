"""Rotation conversions: round trips, orthonormality, slerp endpoints, heading."""
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from dechoi_ros.body import rotations as rot

# Rotation vectors with angle < pi - 1e-3 (the axis-angle round trip is unique there).
finite = st.floats(-1.0, 1.0, allow_nan=False, width=64)
axes = arrays(np.float64, (4, 3), elements=finite).filter(lambda a: np.all(np.linalg.norm(a, axis=-1) > 1e-3))
angles = arrays(np.float64, (4,), elements=st.floats(0.0, math.pi - 1e-3, width=64))


def _rotvecs(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return axis / np.linalg.norm(axis, axis=-1, keepdims=True) * angle[:, None]


@settings(max_examples=60, deadline=None)
@given(axes, angles)
def test_axis_angle_matrix_round_trip(axis, angle):
    aa = _rotvecs(axis, angle)
    R = rot.axis_angle_to_matrix(aa)
    assert isinstance(R, np.ndarray) and R.shape == (4, 3, 3)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-10)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-10)
    np.testing.assert_allclose(rot.matrix_to_axis_angle(R), aa, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(axes, angles)
def test_matrix_6d_quaternion_round_trips(axis, angle):
    R = rot.axis_angle_to_matrix(_rotvecs(axis, angle))
    d6 = rot.matrix_to_rot6d(R)
    assert d6.shape == (4, 6)
    np.testing.assert_allclose(d6[:, :3], R[:, :, 0])
    np.testing.assert_allclose(d6[:, 3:], R[:, :, 1])
    np.testing.assert_allclose(rot.rot6d_to_matrix(d6), R, atol=1e-10)
    q = rot.matrix_to_quaternion(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-10)
    np.testing.assert_allclose(rot.quaternion_to_matrix(q), R, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (5, 6), elements=st.floats(-3, 3, width=64)).filter(
    lambda d: np.all(np.linalg.norm(np.cross(d[:, :3], d[:, 3:]), axis=-1) > 1e-2)))
def test_rot6d_of_any_input_is_a_rotation(d6):
    R = rot.rot6d_to_matrix(d6)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    # The first column is the normalised first input vector (Gram-Schmidt keeps its direction).
    np.testing.assert_allclose(R[:, :, 0], d6[:, :3] / np.linalg.norm(d6[:, :3], axis=-1, keepdims=True), atol=1e-9)


def test_quaternion_convention_is_wxyz():
    half = math.sqrt(0.5)
    R = rot.quaternion_to_matrix(np.array([half, 0.0, 0.0, half]))  # 90 deg about z
    np.testing.assert_allclose(R @ np.array([1.0, 0, 0]), [0, 1, 0], atol=1e-12)


def test_torch_in_torch_out_and_gradients():
    aa = torch.tensor([[0.3, -0.2, 0.5]], dtype=torch.float64, requires_grad=True)
    R = rot.axis_angle_to_matrix(aa)
    assert isinstance(R, torch.Tensor) and R.dtype == torch.float64
    d6 = rot.matrix_to_rot6d(R)
    loss = (rot.rot6d_to_matrix(d6 * 2.0) - torch.eye(3, dtype=torch.float64)).square().sum()
    loss.backward()
    assert aa.grad is not None and torch.isfinite(aa.grad).all() and aa.grad.abs().sum() > 0


def test_batched_leading_dims():
    aa = np.random.default_rng(0).normal(size=(2, 3, 5, 3)).astype(np.float32)
    R = rot.axis_angle_to_matrix(aa)
    assert R.shape == (2, 3, 5, 3, 3) and R.dtype == np.float32
    assert rot.matrix_to_quaternion(R).shape == (2, 3, 5, 4)
    assert rot.heading_angle(R).shape == (2, 3, 5)


def test_slerp_endpoints_and_midpoint():
    rng = np.random.default_rng(1)
    Ra = rot.axis_angle_to_matrix(rng.normal(size=(6, 3)))
    Rb = rot.axis_angle_to_matrix(rng.normal(size=(6, 3)))
    np.testing.assert_allclose(rot.slerp_matrices(Ra, Rb, 0.0), Ra, atol=1e-9)
    np.testing.assert_allclose(rot.slerp_matrices(Ra, Rb, 1.0), Rb, atol=1e-8)
    mid = rot.slerp_matrices(Ra, Rb, np.full(6, 0.5))
    # The midpoint is equidistant (geodesic angle) from both ends.
    def angle(A, B):
        return np.linalg.norm(rot.matrix_to_axis_angle(np.swapaxes(A, -1, -2) @ B), axis=-1)
    np.testing.assert_allclose(angle(Ra, mid), angle(mid, Rb), atol=1e-8)
    np.testing.assert_allclose(angle(Ra, mid) * 2, angle(Ra, Rb), atol=1e-8)


@pytest.mark.parametrize("yaw", [-3.0, -1.0, 0.0, 0.7, 2.5])
def test_heading_of_yawed_upright_body(yaw):
    # An upright SMPL-X body in a z-up world: model y -> world z, model +z (forward) -> world -y.
    upright = rot.axis_angle_to_matrix(np.array([math.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(upright @ np.array([0, 0, 1.0]), [0, -1, 0], atol=1e-12)
    R = rot.yaw_rotation(np.array(yaw)) @ upright
    expected = math.atan2(math.sin(yaw - math.pi / 2), math.cos(yaw - math.pi / 2))
    np.testing.assert_allclose(rot.heading_angle(R), expected, atol=1e-9)
    # Undoing the heading makes the body face world +x.
    faced = rot.yaw_rotation(-rot.heading_angle(R)) @ R
    np.testing.assert_allclose(faced @ np.array([0, 0, 1.0]), [1, 0, 0], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.floats(-math.pi + 1e-3, math.pi - 1e-3, width=64))
def test_upright_rotation_stands_the_body_up_facing_heading(h):
    R = rot.upright_rotation(np.array(h))
    np.testing.assert_allclose(R @ np.array([0.0, 1.0, 0.0]), [0, 0, 1], atol=1e-12)  # model up -> world up
    np.testing.assert_allclose(rot.heading_angle(R), h, atol=1e-9)
    np.testing.assert_allclose(R @ np.array([0.0, 0.0, 1.0]), [math.cos(h), math.sin(h), 0], atol=1e-12)
