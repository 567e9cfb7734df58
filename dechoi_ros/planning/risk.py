"""Risk maps R(x) over the grid from observed and predicted counterpart positions.

Point form (the paper's): for each counterpart,
    R(x) += exp(-|x - o_t|^2 / 2 sigma^2) + sum_k gamma^k exp(-|x - o_hat_{t+k}|^2 / 2 sigma^2)
with sigma in cells (1 by default) and gamma in (0, 1), so nearer predictions
weigh more.  ``radius_cells`` > 0 measures the distance from a disc of that
radius instead of the point (flat top R = 1 inside), which ties the map to the
circular influence radii of the collision test; 0 gives the formula above.

Gaussian form: predictions come as means and 2x2 covariances; each step adds
gamma^k exp(-q/2) with q the squared Mahalanobis distance under
sigma^2 I + Sigma_k (again measured from the disc): the density's shape with
its peak kept at 1, so both forms share one scale and growing uncertainty
widens the penalised area instead of thinning it.

Every kernel is evaluated only in a window around its centre (its radius plus
4 standard deviations), in a compiled loop; :class:`RiskField` can also
evaluate R at a few cells only (a plan's cells) without building the map.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from dechoi_ros.planning.grid import SceneGrid

DEFAULT_SIGMA_CELLS = 1.0
DEFAULT_GAMMA = 0.8
_MAX_HALF_WINDOW = 80


def step_weights(n_steps: int, gamma: float = DEFAULT_GAMMA) -> np.ndarray:
    """gamma^k for k = 1..n_steps (the observed position has weight 1)."""
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must lie in (0, 1), got {gamma}")
    return gamma ** np.arange(1, n_steps + 1, dtype=float)


def to_cell_units(grid: SceneGrid, xy: np.ndarray) -> np.ndarray:
    """World xy (..., 2) -> continuous (row, col) where integer values are cell centres."""
    uv = (np.asarray(xy, dtype=float) - np.asarray(grid.origin_xy)) / grid.resolution - 0.5
    return uv[..., ::-1].copy()


@njit(cache=True, inline="always")
def _kernel(dr, dc, radius, i00, i01, i11):
    if radius > 0.0:
        norm = np.sqrt(dr * dr + dc * dc)
        if norm <= radius:
            return 1.0
        s = 1.0 - radius / norm
        dr *= s
        dc *= s
    q = i00 * dr * dr + 2.0 * i01 * dr * dc + i11 * dc * dc
    return np.exp(-0.5 * q)


@njit(cache=True)
def _accumulate(out, centres, weights, radius, inv, half):
    h, w = out.shape
    for n in range(centres.shape[0]):
        cr, cc = centres[n, 0], centres[n, 1]
        br, bc = int(np.rint(cr)), int(np.rint(cc))
        hw = half[n]
        r0, r1 = max(br - hw, 0), min(br + hw + 1, h)
        c0, c1 = max(bc - hw, 0), min(bc + hw + 1, w)
        for i in range(r0, r1):
            for j in range(c0, c1):
                out[i, j] += weights[n] * _kernel(i - cr, j - cc, radius[n], inv[n, 0, 0], inv[n, 0, 1], inv[n, 1, 1])


@njit(cache=True)
def _values_at(queries, centres, weights, radius, inv, half):
    out = np.zeros(queries.shape[0])
    for q in range(queries.shape[0]):
        qi, qj = queries[q, 0], queries[q, 1]
        acc = 0.0
        for n in range(centres.shape[0]):
            dr, dc = qi - centres[n, 0], qj - centres[n, 1]
            if abs(dr) > half[n] + 0.5 or abs(dc) > half[n] + 0.5:
                continue
            acc += weights[n] * _kernel(dr, dc, radius[n], inv[n, 0, 0], inv[n, 0, 1], inv[n, 1, 1])
        out[q] = acc
    return out


@njit(cache=True)
def _values_matrix(queries, centres, radius, inv, half):
    """Kernel value of every centre (unweighted) at every query cell: (Q, N)."""
    out = np.zeros((queries.shape[0], centres.shape[0]))
    for q in range(queries.shape[0]):
        qi, qj = queries[q, 0], queries[q, 1]
        for n in range(centres.shape[0]):
            dr, dc = qi - centres[n, 0], qj - centres[n, 1]
            if abs(dr) > half[n] + 0.5 or abs(dc) > half[n] + 0.5:
                continue
            out[q, n] = _kernel(dr, dc, radius[n], inv[n, 0, 0], inv[n, 0, 1], inv[n, 1, 1])
    return out


@njit(cache=True)
def _accumulate_padded(out, wp, scale, centres, weights, radius, inv, half, h, w):
    """Add scale * R into a flat grid padded by one cell (row stride ``wp``), skipping zero weights."""
    for n in range(centres.shape[0]):
        if weights[n] == 0.0:
            continue
        cr, cc = centres[n, 0], centres[n, 1]
        br, bc = int(np.rint(cr)), int(np.rint(cc))
        hw = half[n]
        r0, r1 = max(br - hw, 0), min(br + hw + 1, h)
        c0, c1 = max(bc - hw, 0), min(bc + hw + 1, w)
        for i in range(r0, r1):
            base = (i + 1) * wp + 1
            for j in range(c0, c1):
                out[base + j] += scale * weights[n] * _kernel(i - cr, j - cc, radius[n], inv[n, 0, 0], inv[n, 0, 1],
                                                              inv[n, 1, 1])


@njit(cache=True)
def _patches(centres, radius, inv, half, hmax):
    """Unweighted kernel windows, one (2 hmax + 1)^2 patch per centre (zero outside its own window)."""
    p = 2 * hmax + 1
    out = np.zeros((centres.shape[0], p, p))
    for n in range(centres.shape[0]):
        cr, cc = centres[n, 0], centres[n, 1]
        br, bc = int(np.rint(cr)), int(np.rint(cc))
        hw = half[n]
        for di in range(-hw, hw + 1):
            for dj in range(-hw, hw + 1):
                out[n, hmax + di, hmax + dj] = _kernel(br + di - cr, bc + dj - cc, radius[n], inv[n, 0, 0],
                                                       inv[n, 0, 1], inv[n, 1, 1])
    return out


@njit(cache=True)
def _add_patches(out, wp, scale, patches, centres, weights, half, hmax, h, w):
    """out (flat, padded by one cell) += scale * sum_n weights[n] * patch_n, clipped to the grid."""
    for n in range(centres.shape[0]):
        wt = scale * weights[n]
        if wt == 0.0:
            continue
        br, bc = int(np.rint(centres[n, 0])), int(np.rint(centres[n, 1]))
        hw = half[n]
        for di in range(-hw, hw + 1):
            i = br + di
            if i < 0 or i >= h:
                continue
            base = (i + 1) * wp + 1
            for dj in range(-hw, hw + 1):
                j = bc + dj
                if 0 <= j < w:
                    out[base + j] += wt * patches[n, hmax + di, hmax + dj]


class PatchBank:
    """Kernel windows of a :class:`RiskField` computed once, re-weighted cheaply.

    DynaPlan prices up to 13 waits with the same centres and different
    weights; evaluating exp() once per centre and cell instead of once per
    candidate is what keeps a decision within its latency budget.
    """

    def __init__(self, field: "RiskField") -> None:
        self.field = field
        c, _, r, inv, half = field._compiled_args()
        self.centres, self.half = c, half
        self.hmax = int(half.max()) if len(half) else 0
        self.patches = _patches(c, r, inv, half, self.hmax) if len(c) else np.zeros((0, 1, 1))

    def padded_costs(self, weights: np.ndarray, scale: float) -> np.ndarray:
        """``scale * R`` under ``weights`` on the grid padded by one cell, flattened (what A* adds per cell)."""
        h, w = self.field.shape
        out = np.zeros((h + 2) * (w + 2))
        if len(self.centres):
            _add_patches(out, w + 2, float(scale), self.patches, self.centres, np.asarray(weights, dtype=float),
                         self.half, self.hmax, h, w)
        return out


@dataclass(frozen=True, eq=False)
class RiskField:
    """A sum of weighted kernels in cell units: centres (N, 2), weights, disc radii, kernel covariances."""

    shape: tuple[int, int]
    centres: np.ndarray
    weights: np.ndarray
    radius: np.ndarray
    cov: np.ndarray  # (N, 2, 2) in cell^2: sigma^2 I (+ the predicted covariance)

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> "RiskField":
        return cls(shape, np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, 2, 2)))

    @staticmethod
    def concat(fields: Sequence["RiskField"]) -> "RiskField":
        if not fields:
            raise ValueError("nothing to concatenate")
        return RiskField(fields[0].shape, *(np.concatenate([getattr(f, a) for f in fields])
                                            for a in ("centres", "weights", "radius", "cov")))

    def _compiled_args(self) -> tuple[np.ndarray, ...]:
        inv = np.linalg.inv(self.cov) if len(self.cov) else np.zeros((0, 2, 2))
        spread = np.sqrt(np.linalg.eigvalsh(self.cov).max(axis=1)) if len(self.cov) else np.zeros(0)
        half = np.minimum(np.ceil(self.radius + 4.0 * spread), _MAX_HALF_WINDOW).astype(np.int64)
        return (np.ascontiguousarray(self.centres, dtype=float), np.ascontiguousarray(self.weights, dtype=float),
                np.ascontiguousarray(self.radius, dtype=float), np.ascontiguousarray(inv), half)

    def grid_map(self) -> np.ndarray:
        """R on every cell (float64, H x W)."""
        out = np.zeros(self.shape)
        if len(self.centres):
            _accumulate(out, *self._compiled_args())
        return out

    def padded_costs(self, scale: float) -> np.ndarray:
        """``scale * R`` on the grid padded by one cell, flattened: the per-cell cost A* adds."""
        h, w = self.shape
        out = np.zeros((h + 2) * (w + 2))
        if len(self.centres):
            c, wt, r, inv, half = self._compiled_args()
            _accumulate_padded(out, w + 2, float(scale), c, wt, r, inv, half, h, w)
        return out

    def kernel_matrix(self, cells: np.ndarray) -> np.ndarray:
        """Unweighted kernel values (n_cells, N): R at the cells under any weights is ``matrix @ weights``."""
        cells = np.ascontiguousarray(np.asarray(cells, dtype=float).reshape(-1, 2))
        if not len(self.centres):
            return np.zeros((len(cells), 0))
        c, _, r, inv, half = self._compiled_args()
        return _values_matrix(cells, c, r, inv, half)

    def with_weights(self, weights: np.ndarray) -> "RiskField":
        return RiskField(self.shape, self.centres, np.asarray(weights, dtype=float), self.radius, self.cov)

    def at(self, cells: np.ndarray) -> np.ndarray:
        """R at the given integer cells (n, 2) only."""
        cells = np.ascontiguousarray(np.asarray(cells, dtype=float).reshape(-1, 2))
        if not len(self.centres):
            return np.zeros(len(cells))
        return _values_at(cells, *self._compiled_args())


def counterpart_field(grid: SceneGrid, observed: np.ndarray, means: np.ndarray, covs: np.ndarray | None = None,
                      sigma_cells: float = DEFAULT_SIGMA_CELLS, gamma: float = DEFAULT_GAMMA,
                      radius_cells: float = 0.0) -> RiskField:
    """The kernels of one counterpart: weight 1 at its observed xy, gamma^k at prediction k (metres in)."""
    if sigma_cells <= 0:
        raise ValueError(f"sigma_cells must be positive, got {sigma_cells}")
    means = np.asarray(means, dtype=float).reshape(-1, 2)
    centres = to_cell_units(grid, np.vstack([np.asarray(observed, dtype=float).reshape(1, 2), means]))
    n = len(centres)
    cov = np.repeat((sigma_cells**2 * np.eye(2))[None], n, axis=0)
    if covs is not None:
        covs = np.asarray(covs, dtype=float).reshape(-1, 2, 2)
        if len(covs) != len(means):
            raise ValueError(f"{len(means)} predicted means but {len(covs)} covariances")
        cov[1:] += covs[:, ::-1, ::-1] / grid.resolution**2  # (x, y) -> (row, col), m^2 -> cell^2
    weights = np.concatenate([[1.0], step_weights(len(means), gamma)])
    return RiskField(grid.shape, centres, weights, np.full(n, float(radius_cells)), cov)


def risk_map(
    grid: SceneGrid,
    observed: Sequence[np.ndarray],
    predicted: Sequence[np.ndarray],
    sigma_cells: float = DEFAULT_SIGMA_CELLS,
    gamma: float = DEFAULT_GAMMA,
    radius_cells: float = 0.0,
) -> np.ndarray:
    """R (H x W) from per-counterpart current xy (2,) and predicted positions (K, 2), in metres."""
    if len(observed) != len(predicted):
        raise ValueError(f"{len(observed)} observed positions but {len(predicted)} predictions")
    fields = [counterpart_field(grid, o, p, None, sigma_cells, gamma, radius_cells) for o, p in zip(observed, predicted)]
    return RiskField.concat(fields).grid_map() if fields else np.zeros(grid.shape)


def risk_map_gaussian(
    grid: SceneGrid,
    observed: Sequence[np.ndarray],
    means: Sequence[np.ndarray],
    covariances: Sequence[np.ndarray],
    sigma_cells: float = DEFAULT_SIGMA_CELLS,
    gamma: float = DEFAULT_GAMMA,
    radius_cells: float = 0.0,
) -> np.ndarray:
    """R from predicted Gaussians: means (K, 2) in metres and covariances (K, 2, 2) in m^2 per counterpart."""
    if not len(observed) == len(means) == len(covariances):
        raise ValueError("observed, means and covariances must have one entry per counterpart")
    fields = [counterpart_field(grid, o, m, c, sigma_cells, gamma, radius_cells)
              for o, m, c in zip(observed, means, covariances)]
    return RiskField.concat(fields).grid_map() if fields else np.zeros(grid.shape)
