"""Risk maps: the paper's formula, peak and decay, the disc variant and the Gaussian variant."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.planning.grid import SceneGrid
from dechoi_ros.planning.risk import counterpart_field, risk_map, risk_map_gaussian, step_weights

GRID = SceneGrid(np.zeros((60, 80), bool), resolution=0.05, origin_xy=(-1.0, 0.5))


def dense_formula(grid, observed, predicted, sigma, gamma):
    """R(x) evaluated on every cell straight from the paper's formula (no windows)."""
    centres = grid.cell_to_world(np.indices(grid.shape).transpose(1, 2, 0))
    out = np.zeros(grid.shape)
    for o, pred in zip(observed, predicted):
        pts = [o] + list(pred)
        wts = [1.0] + [gamma**k for k in range(1, len(pred) + 1)]
        for p, wt in zip(pts, wts):
            d2 = ((centres - p) ** 2).sum(-1) / grid.resolution**2
            out += wt * np.exp(-d2 / (2 * sigma**2))
    return out


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_cp=st.integers(1, 3), sigma=st.sampled_from([1.0, 2.0]))
def test_windowed_map_equals_the_formula(seed, n_cp, sigma):
    rng = np.random.default_rng(seed)
    obs = [rng.uniform([-1.0, 0.5], [3.0, 3.5]) for _ in range(n_cp)]
    preds = [o + np.cumsum(rng.normal(0, 0.05, (12, 2)), axis=0) for o in obs]
    got = risk_map(GRID, obs, preds, sigma_cells=sigma, gamma=0.8)
    np.testing.assert_allclose(got, dense_formula(GRID, obs, preds, sigma, 0.8), atol=2e-3)


def test_peak_at_the_observed_position_and_monotone_decay():
    o = GRID.cell_to_world((30, 40))
    far = np.tile(GRID.cell_to_world((5, 5)) - 10.0, (12, 1))  # predictions off the grid
    r = risk_map(GRID, [o], [far])
    assert r[30, 40] == pytest.approx(1.0)
    assert np.unravel_index(np.argmax(r), r.shape) == (30, 40)
    profile = r[30, 40:48]
    assert np.all(np.diff(profile[:5]) < 0) and np.all(np.diff(profile) <= 0)
    assert profile[1] == pytest.approx(np.exp(-0.5))  # one cell = one sigma
    assert r[30, 50] < 1e-6


def test_later_predictions_weigh_less():
    o = GRID.cell_to_world((30, 5))
    preds = GRID.cell_to_world(np.stack([np.full(12, 30), 10 + 5 * np.arange(12)], axis=1))
    r = risk_map(GRID, [o], [preds], gamma=0.8)
    peaks = r[30, 10 + 5 * np.arange(12)]
    np.testing.assert_allclose(peaks, step_weights(12, 0.8), rtol=1e-3)
    assert np.all(np.diff(peaks) < 0)
    with pytest.raises(ValueError):
        step_weights(3, 1.0)


def test_counterparts_sum():
    a, b = GRID.cell_to_world((20, 20)), GRID.cell_to_world((40, 60))
    pa, pb = np.tile(a, (12, 1)), np.tile(b, (12, 1))
    both = risk_map(GRID, [a, b], [pa, pb])
    np.testing.assert_allclose(both, risk_map(GRID, [a], [pa]) + risk_map(GRID, [b], [pb]))


def test_disc_variant_is_flat_inside_the_contact_radius():
    o = GRID.cell_to_world((30, 40))
    far = np.tile(o + 10.0, (12, 1))
    r = risk_map(GRID, [o], [far], radius_cells=6.0)
    assert np.allclose(r[30, 34:47], 1.0)
    assert r[30, 47] == pytest.approx(np.exp(-0.5))  # one sigma outside the disc
    assert r[30, 33] == pytest.approx(np.exp(-0.5))


def test_gaussian_variant_reduces_to_points_and_widens_with_uncertainty():
    o = GRID.cell_to_world((30, 10))
    means = GRID.cell_to_world(np.stack([np.full(12, 30), 14 + 5 * np.arange(12)], axis=1))
    zero = np.zeros((12, 2, 2))
    np.testing.assert_allclose(risk_map_gaussian(GRID, [o], [means], [zero]), risk_map(GRID, [o], [means]), atol=1e-12)
    cov = np.repeat((0.1**2 * np.eye(2))[None], 12, axis=0)  # 2 cells std
    wide = risk_map_gaussian(GRID, [o], [means], [cov])
    point = risk_map(GRID, [o], [means])
    assert wide[34, 14] > point[34, 14]  # 4 cells beside the first prediction
    assert wide.max() <= 1.0 + step_weights(12).sum()
    # Anisotropic covariance: spread along y only.
    one = GRID.cell_to_world((30, 40))[None]
    aniso = risk_map_gaussian(GRID, [o], [one], [np.diag([1e-8, 0.1**2])[None]])
    assert aniso[34, 40] > 0.1 and aniso[30, 44] < 1e-3  # y is row: wide in rows, narrow in columns


def test_field_at_cells_equals_the_map():
    rng = np.random.default_rng(0)
    obs = rng.uniform([-1.0, 0.5], [3.0, 3.5])
    pred = obs + np.cumsum(rng.normal(0, 0.1, (12, 2)), axis=0)
    cov = np.repeat((0.05**2 * np.eye(2))[None], 12, axis=0)
    field = counterpart_field(GRID, obs, pred, cov, radius_cells=3.0)
    m = field.grid_map()
    cells = np.stack([rng.integers(0, 60, 50), rng.integers(0, 80, 50)], axis=1)
    np.testing.assert_allclose(field.at(cells), m[cells[:, 0], cells[:, 1]], atol=1e-12)


def test_reweighted_patches_equal_the_map():
    from dechoi_ros.planning.risk import PatchBank

    rng = np.random.default_rng(1)
    obs = [rng.uniform([-1.0, 0.5], [3.0, 3.5]) for _ in range(2)]
    fields = [counterpart_field(GRID, o, o + np.cumsum(rng.normal(0, 0.1, (12, 2)), axis=0), radius_cells=4.0)
              for o in obs]
    from dechoi_ros.planning.risk import RiskField

    bank = RiskField.concat(fields)
    patches = PatchBank(bank)
    for _ in range(3):
        wts = rng.random(len(bank.weights)) * (rng.random(len(bank.weights)) < 0.6)
        padded = patches.padded_costs(wts, 4.0).reshape(GRID.shape[0] + 2, GRID.shape[1] + 2)
        np.testing.assert_allclose(padded[1:-1, 1:-1], 4.0 * bank.with_weights(wts).grid_map(), atol=1e-12)
        assert not padded[0].any() and not padded[:, -1].any()
