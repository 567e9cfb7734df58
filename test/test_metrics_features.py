"""R-precision, FID and diversity in a feature space, with known answers."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics import diversity, fid, r_precision


def test_r_precision_of_aligned_embeddings_is_one():
    emb = np.random.default_rng(0).normal(size=(320, 16))
    assert r_precision(emb, emb) == 1.0
    assert r_precision(emb, emb + 1e-3, top_k=1) == 1.0


def test_r_precision_of_random_embeddings_is_near_chance():
    rng = np.random.default_rng(1)
    text, motion = rng.normal(size=(2, 6400, 8))
    assert r_precision(text, motion, seed=3) == pytest.approx(3 / 32, abs=0.02)
    assert r_precision(text, motion, top_k=1, seed=3) == pytest.approx(1 / 32, abs=0.01)


def test_r_precision_shuffled_text_drops_to_chance():
    rng = np.random.default_rng(2)
    emb = rng.normal(size=(3200, 8))
    shuffled = emb[rng.permutation(len(emb))]
    assert r_precision(shuffled, emb) == pytest.approx(3 / 32, abs=0.03)


def test_r_precision_counts_per_batch_ranks():
    # One batch of 4: text i is nearest to motion (i + 1) % 4, its own motion second.
    motion = np.array([[0.0], [10.0], [20.0], [30.0]])
    text = motion + np.array([[4.0], [4.0], [4.0], [-4.0]])  # every text 4 from its own motion, 6 from the next
    assert r_precision(text, motion, top_k=1, batch_size=4) == 1.0
    text = motion + np.array([[6.0], [6.0], [6.0], [0.0]])  # t0..t2: own motion 6 away, next one 4: rank 1
    assert r_precision(text, motion, top_k=1, batch_size=4) == pytest.approx(1 / 4)
    assert r_precision(text, motion, top_k=2, batch_size=4) == 1.0


def test_r_precision_collapsed_motion_features_score_zero():
    text = np.random.default_rng(9).normal(size=(64, 4))
    assert r_precision(text, np.ones((64, 4))) == 0.0


def test_r_precision_drops_incomplete_batch_and_is_seeded():
    rng = np.random.default_rng(4)
    text, motion = rng.normal(size=(2, 100, 4))  # 3 batches of 32, 4 pairs dropped
    a = r_precision(text, motion, seed=7)
    assert a == r_precision(text, motion, seed=7)
    assert a * 96 == pytest.approx(round(a * 96))
    with pytest.raises(DechoiError):
        r_precision(text[:1], motion[:1])


def test_fid_identical_and_same_distribution():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(5000, 6))
    assert fid(a, a) == pytest.approx(0.0, abs=1e-8)
    b = rng.normal(size=(5000, 6))
    assert 0.0 <= fid(a, b) < 0.02


def test_fid_of_shifted_copy_is_squared_mean_difference():
    rng = np.random.default_rng(6)
    a = rng.normal(size=(2000, 5)) @ rng.normal(size=(5, 5))  # correlated Gaussian
    shift = np.array([0.5, -1.0, 2.0, 0.0, 0.3])
    assert fid(a, a + shift) == pytest.approx(shift @ shift, rel=1e-6)


def test_fid_of_scaled_gaussian_closed_form():
    # N(0, I) vs N(0, 4 I) in D dims: tr(I) + tr(4I) - 2 tr(2I) = D (population); sample ~ D.
    rng = np.random.default_rng(7)
    a = rng.normal(size=(20000, 3))
    assert fid(a, 2 * rng.normal(size=(20000, 3))) == pytest.approx(3.0, rel=0.05)


def test_fid_handles_singular_covariance():
    a = np.zeros((50, 3))
    a[:, 0] = np.random.default_rng(8).normal(size=50)  # rank-1 covariance
    assert fid(a, a + [1.0, 0, 0]) == pytest.approx(1.0, abs=1e-3)


def test_diversity_of_identical_features_is_zero_and_known_pairs():
    assert diversity(np.ones((500, 8))) == 0.0
    two = np.array([[0.0, 0.0], [3.0, 4.0]])
    d = diversity(two, num_pairs=1000, seed=0)  # pairs are 0 or 5 apart, about half each
    assert 0.0 < d < 5.0 and d == pytest.approx(2.5, abs=0.5)
    with pytest.raises(DechoiError):
        diversity(np.ones((1, 3)))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 10.0), st.floats(-10, 10))
def test_diversity_scales_and_ignores_translation(seed, scale, shift):
    feats = np.random.default_rng(seed).normal(size=(400, 5))
    base = diversity(feats, seed=seed)
    assert diversity(scale * feats + shift, seed=seed) == pytest.approx(scale * base, rel=1e-9)
