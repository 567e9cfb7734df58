"""Ground-truth difference and condition-matching metrics on known answers."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics import (mpjpe, object_rotation_error, object_translation_error,
                                root_translation_error, start_end_object_error, to_cm)


def _joints(seed: int = 0, frames: int = 10) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(frames, 24, 3))


def test_mpjpe_of_translated_copy_is_zero():
    gt = _joints()
    shift = np.random.default_rng(1).normal(size=(10, 1, 3))  # a different shift each frame
    assert mpjpe(gt + shift, gt) == pytest.approx(0.0, abs=1e-12)


def test_mpjpe_of_scaled_copy_is_known():
    gt = _joints()
    s = 1.25
    expected = (s - 1) * np.linalg.norm(gt - gt[:, :1], axis=-1).mean()
    assert mpjpe(s * gt, gt) == pytest.approx(expected, rel=1e-12)


def test_mpjpe_single_joint_offset():
    gt = np.zeros((4, 24, 3))
    pred = gt.copy()
    pred[:, 5, 2] = 0.24  # one of 24 joints off by 24 cm -> 1 cm mean
    assert to_cm(mpjpe(pred, gt)) == pytest.approx(1.0)


def test_translation_errors():
    gt = np.zeros((4, 3))
    pred = np.array([[0.3, 0.4, 0], [0, 0, 0], [0, 0, 1.0], [0, 0, 0]])
    assert root_translation_error(pred, gt) == pytest.approx(1.5 / 4)
    assert object_translation_error(pred, gt) == pytest.approx(1.5 / 4)
    assert start_end_object_error(pred, gt) == pytest.approx((0.5, 0.0))
    with pytest.raises(DechoiError):
        root_translation_error(pred[:3], gt)


@pytest.mark.parametrize("angle", [0.0, 0.1, np.pi / 3, np.pi / 2, np.pi])
def test_rotation_error_closed_form(angle):
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    r = Rotation.from_rotvec(angle * axis).as_matrix()
    gt = Rotation.random(3, random_state=0).as_matrix()
    pred = np.einsum("ij,tjk->tik", r, gt)  # R_pred R_gt^T = r each frame
    expected = np.sqrt(2.0) * np.sqrt(3.0 - np.trace(r))
    assert expected == pytest.approx(2 * np.sqrt(2) * abs(np.sin(angle / 2)))
    assert object_rotation_error(pred, gt) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_mpjpe_invariant_to_global_translation(seed, dx, dy, dz):
    gt, pred = _joints(seed), _joints(seed + 1)
    assert mpjpe(pred + [dx, dy, dz], gt) == pytest.approx(mpjpe(pred, gt), rel=1e-9)
    assert mpjpe(pred, gt + [dx, dy, dz]) == pytest.approx(mpjpe(pred, gt), rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_rotation_error_invariant_to_common_rotation(seed):
    rp, rg = Rotation.random(2 * 5, random_state=seed).as_matrix().reshape(2, 5, 3, 3)
    q = Rotation.random(random_state=seed + 1).as_matrix()
    base = object_rotation_error(rp, rg)
    assert object_rotation_error(rp @ q, rg @ q) == pytest.approx(base, abs=1e-9)  # shared body-frame turn
    assert object_rotation_error(q @ rp, q @ rg) == pytest.approx(base, abs=1e-9)  # shared world turn
    assert 0.0 <= base <= 2 * np.sqrt(2) + 1e-9
