"""Contact labels and precision / recall / F1 on constructed cases."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import cKDTree

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics import (contact_labels, contact_percent, contact_precision_recall_f1,
                                hand_object_distance)


def test_labels_use_either_hand_and_the_nearest_vertex():
    verts = np.zeros((4, 3, 3))
    verts[:, :, 0] = [0.0, 1.0, 2.0]  # three vertices on the x axis
    hands = np.full((4, 2, 3), 10.0)
    hands[0, 0] = [1.0, 0.04, 0.0]  # left hand 4 cm from vertex 1: contact
    hands[1, 1] = [2.0, 0.0, 0.049]  # right hand 4.9 cm from vertex 2: contact
    hands[2, 0] = [0.0, 0.0, 0.06]  # 6 cm: no contact
    hands[3, :] = [[0.5, 0.0, 0.0], [1.5, 0.0, 0.0]]  # between vertices, 50 cm away: no contact
    np.testing.assert_array_equal(contact_labels(hands, verts), [True, True, False, False])
    np.testing.assert_allclose(hand_object_distance(hands, verts), [0.04, 0.049, 0.06, 0.5])
    assert contact_labels(hands, verts, threshold=0.07).tolist() == [True, True, True, False]


def test_distance_matches_kdtree_on_random_frames():
    rng = np.random.default_rng(0)
    verts = rng.normal(size=(7, 500, 3))
    hands = rng.normal(size=(7, 2, 3))
    want = [min(cKDTree(v).query(h)[0]) for h, v in zip(hands, verts)]
    np.testing.assert_allclose(hand_object_distance(hands, verts), want, rtol=1e-12)


def test_precision_recall_f1_known_counts():
    gt = np.array([1, 1, 1, 0, 0, 1, 0, 0], bool)
    pred = np.array([1, 1, 0, 1, 0, 0, 0, 0], bool)
    # TP = 2, FP = 1, FN = 2 -> P = 2/3, R = 1/2, F1 = 2 * (1/3) / (7/6) = 4/7
    p, r, f1 = contact_precision_recall_f1(pred, gt)
    assert (p, r) == pytest.approx((2 / 3, 0.5))
    assert f1 == pytest.approx(4 / 7)


def test_precision_recall_f1_empty_denominators_are_zero():
    none = np.zeros(5, bool)
    some = np.array([0, 1, 1, 0, 0], bool)
    assert contact_precision_recall_f1(none, some) == (0.0, 0.0, 0.0)  # no predicted contact
    assert contact_precision_recall_f1(some, none) == (0.0, 0.0, 0.0)  # no ground-truth contact
    assert contact_precision_recall_f1(none, none) == (0.0, 0.0, 0.0)
    assert contact_precision_recall_f1(some, some) == (1.0, 1.0, 1.0)


def test_contact_percent_and_shape_errors():
    assert contact_percent(np.array([1, 0, 0, 1], bool)) == 0.5
    with pytest.raises(DechoiError):
        contact_precision_recall_f1(np.zeros(3, bool), np.zeros(4, bool))
    with pytest.raises(DechoiError, match="object_vertices"):
        contact_labels(np.zeros((3, 2, 3)), np.zeros((4, 10, 3)))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_labels_monotone_in_threshold(seed, t1, t2):
    rng = np.random.default_rng(seed)
    verts = rng.uniform(-0.3, 0.3, size=(12, 40, 3))
    hands = rng.uniform(-0.5, 0.5, size=(12, 2, 3))
    lo, hi = sorted((t1, t2))
    small, big = contact_labels(hands, verts, lo), contact_labels(hands, verts, hi)
    assert np.all(big | ~small)  # contact at the small threshold implies contact at the big one


@settings(max_examples=30, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=40), st.integers(0, 1000))
def test_f1_between_precision_and_recall_bounds(labels, seed):
    gt = np.array(labels)
    pred = np.random.default_rng(seed).random(gt.size) < 0.5
    p, r, f1 = contact_precision_recall_f1(pred, gt)
    assert 0.0 <= f1 <= max(p, r) + 1e-12
    assert f1 >= min(p, r) - 1e-12


def test_travel_before_contact_measures_motion_before_the_first_touch():
    import numpy as np

    from dechoi_ros.metrics.contact import travel_before_contact

    centroid = np.zeros((10, 3))
    centroid[:, 0] = np.linspace(0.0, 0.09, 10)  # 1 cm a frame
    touching = np.zeros(10, bool)
    touching[4:] = True
    first, travel = travel_before_contact(centroid, touching)
    assert first == 4 and abs(travel - 0.03) < 1e-12
    assert travel_before_contact(centroid, np.zeros(10, bool))[0] == -1
    assert travel_before_contact(centroid, np.ones(10, bool)) == (0, 0.0)
