"""A* on the scene grid with the DynaPlan cost, compiled with numba.

Cost of a path = sum over its steps of (step length: 1 or sqrt(2) cells times
the resolution, in metres) + lambda_R * R(entered cell).  Moves are
8-connected; a diagonal move may not cut the corner of an occupied cell (a
body cannot squeeze between two diagonal obstacles).

Why our own kernel: pyastar2d charges the entered cell's weight for every
move, diagonal or not, so it cannot express sqrt(2) diagonals plus a per-cell
risk exactly; scipy's csgraph Dijkstra is exact but has no goal-directed
stop and needs a fresh sparse graph per risk map (measured by
``dechoi plan bench``, see docs/results/planning_bench.md).  The numba kernel
is exact, stops at the goal and runs in a few milliseconds on 200 x 200.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from dechoi_ros.planning.grid import SceneGrid

LAMBDA_R = 4.0
SQRT2 = float(np.sqrt(2.0))

_DI = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DJ = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
_STEP = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])

# Heap keys are int64: f quantised to 1e-6 m in the high bits, the heuristic
# (mm, capped) in the low 20 bits, so ties on f go to the node nearer the goal
# (same optimum, far fewer expansions on the plateaus of 8-connected grids)
# with one integer compare.  Ordering errors are below 1e-6 m; the returned
# costs are the exact float sums.
_TIE_BITS = 20
_TIE_MAX = (1 << _TIE_BITS) - 1
_NO_BOUND = np.int64(1) << np.int64(62)


@njit(cache=True)
def _key(f, h):
    return (np.int64(np.floor(f * 1e6)) << _TIE_BITS) | np.int64(min(np.floor(h * 1e3), _TIE_MAX))


@njit(cache=True)
def _heap_push(hk, hv, n, key, val):
    """Binary min-heap in two parallel arrays; returns the new size."""
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hv[i] = val
    return n + 1


@njit(cache=True)
def _heap_pop(hk, hv, n):
    key, val = hk[0], hv[0]
    n -= 1
    lk, lv = hk[n], hv[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and hk[c + 1] < hk[c]:
            c += 1
        if lk <= hk[c]:
            break
        hk[i] = hk[c]
        hv[i] = hv[c]
        i = c
    if n > 0:
        hk[i] = lk
        hv[i] = lv
    return key, val, n


@njit(cache=True)
def _search(freep, extrap, hfieldp, use_field, res, start, goal, gi, gj, wp, offs, di, dj, step, bound):
    """Best-first search on the padded flat grid (width ``wp``).

    Returns (parent array, cost to goal or inf, expanded count).
    """
    size = freep.shape[0]
    g = np.full(size, np.inf)
    parent = np.full(size, -1, dtype=np.int64)
    closed = np.zeros(size, dtype=np.bool_)
    cap = 8 * size + 1
    hk = np.empty(cap, dtype=np.int64)
    hv = np.empty(cap, dtype=np.int64)
    g[start] = 0.0
    n = _heap_push(hk, hv, 0, np.int64(0), start)
    expanded = 0
    while n > 0:
        key, cur, n = _heap_pop(hk, hv, n)
        if closed[cur]:
            continue
        if (key >> _TIE_BITS) >= bound:
            break  # every remaining path costs at least the bound
        closed[cur] = True
        expanded += 1
        if cur == goal:
            return parent, g[goal], expanded
        gc = g[cur]
        for k in range(8):
            nb = cur + offs[k]
            if not freep[nb] or closed[nb]:
                continue
            if k >= 4 and (not freep[cur + di[k] * wp] or not freep[cur + dj[k]]):
                continue  # no cutting the corner of an occupied cell
            ng = gc + step[k] * res + extrap[nb]
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                if use_field:
                    hval = hfieldp[nb]
                else:
                    ni = nb // wp
                    nj = nb - ni * wp
                    ddi = abs(ni - gi)
                    ddj = abs(nj - gj)
                    hval = (max(ddi, ddj) + (SQRT2 - 1.0) * min(ddi, ddj)) * res
                n = _heap_push(hk, hv, n, _key(ng + hval, hval), nb)
    return parent, np.inf, expanded


@njit(cache=True)
def _dijkstra_field(freep, res, goal, wp, offs, di, dj, step):
    """Static (risk-free) path length from every cell of the padded flat grid to the goal."""
    size = freep.shape[0]
    dist = np.full(size, np.inf)
    closed = np.zeros(size, dtype=np.bool_)
    cap = 8 * size + 1
    hk = np.empty(cap, dtype=np.int64)
    hv = np.empty(cap, dtype=np.int64)
    dist[goal] = 0.0
    n = _heap_push(hk, hv, 0, np.int64(0), goal)
    while n > 0:
        _, cur, n = _heap_pop(hk, hv, n)
        if closed[cur]:
            continue
        closed[cur] = True
        d = dist[cur]
        for k in range(8):
            nb = cur + offs[k]
            if not freep[nb] or closed[nb]:
                continue
            if k >= 4 and (not freep[cur + di[k] * wp] or not freep[cur + dj[k]]):
                continue
            nd = d + step[k] * res
            if nd < dist[nb]:
                dist[nb] = nd
                n = _heap_push(hk, hv, n, _key(nd, 0.0), nb)
    return dist


def _padded(grid_shape: tuple[int, int], arr: np.ndarray, fill: float | bool) -> np.ndarray:
    """A one-cell border around ``arr`` (so the kernels need no bounds checks), flattened."""
    h, w = grid_shape
    out = np.full((h + 2, w + 2), fill, dtype=arr.dtype)
    out[1:-1, 1:-1] = arr
    return out.ravel()


def _offsets(wp: int) -> np.ndarray:
    return (_DI * wp + _DJ).astype(np.int64)


@dataclass(frozen=True, eq=False)
class GridPath:
    """A planned path: cells (n, 2) as (row, col), world points (n, 2), cost and length."""

    cells: np.ndarray
    points: np.ndarray
    cost: float
    length_m: float
    expanded: int = 0

    def __bool__(self) -> bool:
        return True

    def __len__(self) -> int:
        return len(self.cells)


@dataclass(frozen=True)
class NoPath:
    """No path exists; ``reason`` says why in one line.  Falsy, so ``if not path:`` works."""

    reason: str

    def __bool__(self) -> bool:
        return False


def path_length(cells: np.ndarray, resolution: float) -> float:
    """Metric length of a cell path (1 or sqrt(2) cells a step)."""
    cells = np.asarray(cells)
    if len(cells) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(cells, axis=0), axis=1).sum() * resolution)


def path_cost(cells: np.ndarray, resolution: float, risk: np.ndarray | None = None, lambda_r: float = LAMBDA_R) -> float:
    """The DynaPlan cost of a given cell path (length plus lambda_R times the risk of entered cells)."""
    cells = np.asarray(cells)
    cost = path_length(cells, resolution)
    if risk is not None and len(cells) > 1:
        cost += float(lambda_r * risk[cells[1:, 0], cells[1:, 1]].sum())
    return cost


def _check_cell(grid: SceneGrid, cell: tuple[int, int], what: str) -> str | None:
    if not grid.in_bounds(cell):
        return f"{what} cell {tuple(cell)} is outside the {grid.shape[0]} x {grid.shape[1]} grid"
    if grid.occupied[cell[0], cell[1]]:
        return f"{what} cell {tuple(cell)} is occupied"
    return None


def distance_field(grid: SceneGrid, goal: tuple[int, int]) -> np.ndarray:
    """Risk-free path length (m) from every cell to ``goal``; inf where unreachable.

    It is the exact, consistent A* heuristic for any non-negative risk, and the
    "shortest static path" the benchmark compares against.
    """
    goal = (int(goal[0]), int(goal[1]))
    reason = _check_cell(grid, goal, "goal")
    if reason:
        raise ValueError(reason)
    h, w = grid.shape
    wp = w + 2
    freep = _padded(grid.shape, ~grid.occupied, False)
    dist = _dijkstra_field(freep, float(grid.resolution), (goal[0] + 1) * wp + goal[1] + 1, wp, _offsets(wp),
                           _DI, _DJ, _STEP)
    return dist.reshape(h + 2, wp)[1:-1, 1:-1].copy()


@njit(cache=True)
def _trace(parent, start, goal, wp):
    n = 1
    cur = goal
    while cur != start:
        cur = parent[cur]
        n += 1
    cells = np.empty((n, 2), dtype=np.int64)
    cur = goal
    for k in range(n - 1, -1, -1):
        cells[k, 0] = cur // wp - 1
        cells[k, 1] = cur % wp - 1
        if k:
            cur = parent[cur]
    return cells


class AStar:
    """A* bound to one grid (and optionally one goal's distance field), for many re-plans.

    Pads the grid once; each :meth:`plan` call only pads the risk map.
    """

    def __init__(self, grid: SceneGrid, heuristic: np.ndarray | None = None) -> None:
        self.grid = grid
        self.shape = grid.shape
        self.wp = self.shape[1] + 2
        self.freep = _padded(self.shape, ~grid.occupied, False)
        self.offs = _offsets(self.wp)
        self.use_field = heuristic is not None
        if self.use_field:
            heuristic = np.asarray(heuristic, dtype=np.float64)
            if heuristic.shape != self.shape:
                raise ValueError(f"heuristic shape {heuristic.shape} does not match the grid {self.shape}")
            self.hfieldp = _padded(self.shape, heuristic, 0.0)
        else:
            self.hfieldp = np.zeros(1)

    def plan(self, start: tuple[int, int], goal: tuple[int, int], risk: np.ndarray | None = None,
             lambda_r: float = LAMBDA_R, max_cost: float = np.inf, padded_costs: np.ndarray | None = None
             ) -> "GridPath | NoPath":
        """One search; ``padded_costs`` (already lambda-scaled, padded, flat; see
        :meth:`RiskField.padded_costs`) may replace ``risk`` to skip a copy."""
        grid = self.grid
        start = (int(start[0]), int(start[1]))
        goal = (int(goal[0]), int(goal[1]))
        for cell, what in ((start, "start"), (goal, "goal")):
            reason = _check_cell(grid, cell, what)
            if reason:
                return NoPath(reason)
        if padded_costs is not None:
            if padded_costs.shape != self.freep.shape:
                raise ValueError("padded_costs must be the padded, flattened grid")
            extrap = padded_costs
        elif risk is None:
            extrap = np.zeros(self.freep.shape[0])
        else:
            if risk.shape != self.shape:
                raise ValueError(f"risk map shape {risk.shape} does not match the grid {self.shape}")
            if lambda_r < 0 or risk.min() < 0:
                raise ValueError("risk and lambda_r must be non-negative (A* needs non-negative costs)")
            extrap = _padded(self.shape, lambda_r * np.asarray(risk, dtype=np.float64), 0.0)
        wp = self.wp
        start_p = (start[0] + 1) * wp + start[1] + 1
        goal_p = (goal[0] + 1) * wp + goal[1] + 1
        bound = _NO_BOUND if not np.isfinite(max_cost) else np.int64(np.floor(max_cost * 1e6))
        parent, cost, expanded = _search(self.freep, extrap, self.hfieldp, self.use_field, float(grid.resolution),
                                         start_p, goal_p, goal[0] + 1, goal[1] + 1, wp, self.offs, _DI, _DJ, _STEP,
                                         bound)
        if not np.isfinite(cost):
            if np.isfinite(max_cost):
                return NoPath(f"no path from {start} to {goal} cheaper than {max_cost:.3f} ({expanded} cells explored)")
            return NoPath(f"goal {goal} is unreachable from start {start} ({expanded} cells explored)")
        cells = _trace(parent, start_p, goal_p, wp)
        return GridPath(cells=cells, points=grid.cell_to_world(cells), cost=float(cost),
                        length_m=path_length(cells, grid.resolution), expanded=int(expanded))


def astar(
    grid: SceneGrid,
    start: tuple[int, int],
    goal: tuple[int, int],
    risk: np.ndarray | None = None,
    lambda_r: float = LAMBDA_R,
    heuristic: np.ndarray | None = None,
    max_cost: float = np.inf,
) -> GridPath | NoPath:
    """Cheapest 8-connected path from ``start`` to ``goal`` (cells as (row, col)).

    ``risk`` (H, W, >= 0) adds ``lambda_r * risk`` for every entered cell.
    ``heuristic`` may be :func:`distance_field` of the same goal (exact and
    much faster when re-planning many times towards one goal); the default is
    the octile distance.  With ``max_cost`` the search gives up (NoPath) as
    soon as no path cheaper than it can exist: branch and bound for callers
    comparing several candidates.  For many calls on one grid use :class:`AStar`.
    """
    return AStar(grid, heuristic).plan(start, goal, risk, lambda_r, max_cost)
