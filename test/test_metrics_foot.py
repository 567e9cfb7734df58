"""Floor estimation and foot sliding on hand-computed cases."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dechoi_ros.body.skeleton import LEFT_ANKLE, LEFT_TOE, RIGHT_ANKLE, RIGHT_TOE
from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics import floor_height, foot_sliding


def _feet_case(floor: float = 0.0) -> np.ndarray:
    """3 frames; each foot joint at a fixed height above ``floor`` moving along x."""
    joints = np.zeros((3, 24, 3))
    joints[:, :, 2] = 1.0  # every other joint far above the floor
    x = np.arange(3.0)
    joints[:, LEFT_ANKLE] = np.stack([0.03 * x, np.zeros(3), np.full(3, 0.0)], -1)    # z = 0, w = 1
    joints[:, RIGHT_ANKLE] = np.stack([0.03 * x, np.ones(3), np.full(3, 0.04)], -1)   # z = H/2
    joints[:, LEFT_TOE] = np.stack([0.5 * x, np.zeros(3), np.full(3, 0.05)], -1)      # z > H: ignored
    joints[:, RIGHT_TOE] = np.stack([np.zeros(3), 0.02 * x, np.full(3, -0.04)], -1)   # z = -H, w = 1.5
    joints[:, :, 2] += floor
    return joints


def test_foot_sliding_hand_computed():
    # left ankle: (0.03 + 0.03) * 1 / 3; right ankle: 0.06 * (2 - sqrt 2) / 3;
    # left toe: above H -> 0; right toe: (0.02 + 0.02) * (2 - 0.5) / 3.
    expected = (0.06 / 3 + 0.06 * (2 - np.sqrt(2)) / 3 + 0.0 + 0.04 * 1.5 / 3) / 4
    assert foot_sliding(_feet_case(), 0.0) == pytest.approx(expected, rel=1e-12)


def test_foot_sliding_is_relative_to_the_floor_and_does_not_mutate():
    joints = _feet_case(floor=0.37)
    before = joints.copy()
    assert foot_sliding(joints, 0.37) == pytest.approx(foot_sliding(_feet_case(), 0.0), rel=1e-12)
    np.testing.assert_array_equal(joints, before)


def test_foot_sliding_zero_for_planted_feet_and_high_feet():
    joints = np.zeros((30, 24, 3))
    assert foot_sliding(joints, 0.0) == 0.0  # planted: no displacement
    joints[:, :, 0] = np.linspace(0, 3, 30)[:, None]  # gliding, but 1 m above the floor
    assert foot_sliding(joints, -1.0) == 0.0


def test_foot_sliding_only_counts_frames_before_a_move():
    # joint below H at frame 0 only, then lifted: the 0->1 move counts, the 1->2 move does not.
    joints = np.ones((3, 24, 3))
    joints[:, LEFT_TOE] = [[0, 0, 0], [0.1, 0, 0.5], [0.3, 0, 0.5]]
    expected = (0.1 * 1.0 / 3) / 4  # other three joints sit at z = 1 > H
    assert foot_sliding(joints, 0.0) == pytest.approx(expected)


def _toes_walk(floor: float, rng: np.random.Generator, frames: int = 90) -> np.ndarray:
    """Toes alternating: one planted (at floor + tiny noise), the other swinging high."""
    toes = np.zeros((frames, 2, 3))
    for t in range(frames):
        planted = (t // 15) % 2
        toes[t, planted] = [0.1 * (t // 30), 0.2 * planted, floor + rng.uniform(-0.001, 0.001)]
        toes[t, 1 - planted] = [0.05 * t, 0.2 * (1 - planted), floor + 0.08 + 0.05 * np.sin(t)]
    return toes


@pytest.mark.parametrize("floor", [0.0, 0.123, -0.05])
def test_floor_height_recovers_known_floor(floor):
    toes = _toes_walk(floor, np.random.default_rng(0))
    assert floor_height(toes) == pytest.approx(floor, abs=0.0015)


def test_floor_height_picks_the_lowest_static_cluster():
    rng = np.random.default_rng(1)
    toes = _toes_walk(0.02, rng, frames=60)
    step = np.zeros((40, 2, 3))
    step[:, :, 2] = 0.35 + rng.uniform(-0.001, 0.001, size=(40, 2))  # standing on a box later
    step[:, 1, 1] = 0.2
    assert floor_height(np.concatenate([step, toes])) == pytest.approx(0.02, abs=0.0015)


def test_floor_height_fallback_is_minimum_toe_height():
    t = np.arange(20.0)
    toes = np.zeros((20, 2, 3))
    toes[:, 0] = np.stack([0.1 * t, 0 * t, 0.3 + 0.01 * t], -1)  # always moving > 5 mm/frame
    toes[:, 1] = np.stack([0.1 * t, 0 * t + 0.2, 0.25 + 0.02 * t], -1)
    assert floor_height(toes) == pytest.approx(0.25)
    assert floor_height(toes[:1]) == pytest.approx(0.25)  # one frame: no speeds either


def test_floor_height_rejects_bad_shape():
    with pytest.raises(DechoiError, match="toe_positions"):
        floor_height(np.zeros((10, 3)))


@settings(max_examples=25, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_floor_and_sliding_follow_a_global_shift(dz, dx, dy):
    """Shifting the whole motion moves the floor by dz and leaves foot sliding unchanged."""
    rng = np.random.default_rng(2)
    joints = np.ones((60, 24, 3))
    joints[:, [LEFT_TOE, RIGHT_TOE]] = _toes_walk(0.0, rng, frames=60)
    joints[:, [LEFT_ANKLE, RIGHT_ANKLE]] = joints[:, [LEFT_TOE, RIGHT_TOE]] + [0, 0, 0.06]
    shifted = joints + [dx, dy, dz]
    f0 = floor_height(joints[:, [LEFT_TOE, RIGHT_TOE]])
    f1 = floor_height(shifted[:, [LEFT_TOE, RIGHT_TOE]])
    assert f1 == pytest.approx(f0 + dz, abs=1e-9)
    assert foot_sliding(shifted, f1) == pytest.approx(foot_sliding(joints, f0), rel=1e-6, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2, allow_nan=False), min_size=1, max_size=90), st.integers(0, 40),
       st.sampled_from([0.002, 0.005, 0.02]), st.integers(1, 5))
def test_the_1d_dbscan_labels_equal_sklearns(values, repeats, eps, min_samples):
    from sklearn.cluster import DBSCAN

    from dechoi_ros.metrics.foot import dbscan_1d

    x = np.asarray(values + values[:repeats])               # some heights twice: exact ties
    x = x[np.abs(np.abs(x[:, None] - x[None]) - eps).min(axis=1) > 1e-12] if x.size > 1 else x
    if x.size == 0:                                          # (values exactly eps apart: sklearn's own distance
        return                                               # rounding decides those, so they are left out)
    ref = DBSCAN(eps=eps, min_samples=min_samples).fit(x[:, None]).labels_
    assert np.array_equal(dbscan_1d(x, eps, min_samples), ref)
