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


@njit(cache=True)
def _less(hk, ht, a, b):
    return hk[a] < hk[b] or (hk[a] == hk[b] and ht[a] < ht[b])


@njit(cache=True)
def _heap_push(hk, ht, hv, n, key, tie, val):
    """Binary min-heap on (key, tie) stored in parallel arrays; returns the new size."""
    i = n
    hk[i] = key
    ht[i] = tie
    hv[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if not _less(hk, ht, i, p):
            break
        hk[p], hk[i] = hk[i], hk[p]
        ht[p], ht[i] = ht[i], ht[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@njit(cache=True)
def _heap_pop(hk, ht, hv, n):
    key, val = hk[0], hv[0]
    n -= 1
    hk[0] = hk[n]
    ht[0] = ht[n]
    hv[0] = hv[n]
    i = 0
    while True:
        l = 2 * i + 1
        if l >= n:
            break
        c = l
        if l + 1 < n and _less(hk, ht, l + 1, l):
            c = l + 1
        if not _less(hk, ht, c, i):
            break
        hk[c], hk[i] = hk[i], hk[c]
        ht[c], ht[i] = ht[i], ht[c]
        hv[c], hv[i] = hv[i], hv[c]
        i = c
    return key, val, n


@njit(cache=True)
def _search(free, extra, hfield, use_field, res, si, sj, gi, gj, di, dj, step, max_cost):
    """Best-first search; returns (parent array, cost to goal or inf, expanded count)."""
    h, w = free.shape
    size = h * w
    g = np.full(size, np.inf)
    parent = np.full(size, -1, dtype=np.int64)
    closed = np.zeros(size, dtype=np.bool_)
    cap = 8 * size + 1
    hk = np.empty(cap)
    ht = np.empty(cap)
    hv = np.empty(cap, dtype=np.int64)
    start = si * w + sj
    goal = gi * w + gj
    g[start] = 0.0
    n = _heap_push(hk, ht, hv, 0, 0.0, 0.0, start)
    expanded = 0
    while n > 0:
        key, cur, n = _heap_pop(hk, ht, hv, n)
        if closed[cur]:
            continue
        if key >= max_cost:
            break  # every remaining path costs at least the bound
        closed[cur] = True
        expanded += 1
        if cur == goal:
            return parent, g[goal], expanded
        ci = cur // w
        cj = cur - ci * w
        for k in range(8):
            ni = ci + di[k]
            nj = cj + dj[k]
            if ni < 0 or ni >= h or nj < 0 or nj >= w or not free[ni, nj]:
                continue
            if k >= 4 and (not free[ci + di[k], cj] or not free[ci, cj + dj[k]]):
                continue
            nb = ni * w + nj
            if closed[nb]:
                continue
            ng = g[cur] + step[k] * res + extra[ni, nj]
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                if use_field:
                    hv_ = hfield[ni, nj]
                else:
                    ddi = abs(ni - gi)
                    ddj = abs(nj - gj)
                    hv_ = (max(ddi, ddj) + (SQRT2 - 1.0) * min(ddi, ddj)) * res
                # Ties on f go to the node nearer the goal: same optimum, far fewer expansions.
                # Keys are quantised to 1e-9 m so rounding noise does not defeat the tie rule.
                n = _heap_push(hk, ht, hv, n, np.floor((ng + hv_) * 1e9) * 1e-9, hv_, nb)
    return parent, np.inf, expanded


@njit(cache=True)
def _dijkstra_field(free, res, gi, gj, di, dj, step):
    """Static (risk-free) path length from every cell to the goal."""
    h, w = free.shape
    size = h * w
    dist = np.full(size, np.inf)
    closed = np.zeros(size, dtype=np.bool_)
    cap = 8 * size + 1
    hk = np.empty(cap)
    ht = np.zeros(cap)
    hv = np.empty(cap, dtype=np.int64)
    goal = gi * w + gj
    dist[goal] = 0.0
    n = _heap_push(hk, ht, hv, 0, 0.0, 0.0, goal)
    while n > 0:
        d, cur, n = _heap_pop(hk, ht, hv, n)
        if closed[cur]:
            continue
        closed[cur] = True
        ci = cur // w
        cj = cur - ci * w
        for k in range(8):
            ni = ci + di[k]
            nj = cj + dj[k]
            if ni < 0 or ni >= h or nj < 0 or nj >= w or not free[ni, nj]:
                continue
            if k >= 4 and (not free[ci + di[k], cj] or not free[ci, cj + dj[k]]):
                continue
            nb = ni * w + nj
            nd = d + step[k] * res
            if nd < dist[nb]:
                dist[nb] = nd
                n = _heap_push(hk, ht, hv, n, nd, 0.0, nb)
    return dist.reshape(h, w)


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
    free = np.ascontiguousarray(~grid.occupied)
    return _dijkstra_field(free, float(grid.resolution), goal[0], goal[1], _DI, _DJ, _STEP)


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
    comparing several candidates.
    """
    start = (int(start[0]), int(start[1]))
    goal = (int(goal[0]), int(goal[1]))
    for cell, what in ((start, "start"), (goal, "goal")):
        reason = _check_cell(grid, cell, what)
        if reason:
            return NoPath(reason)
    shape = grid.shape
    if risk is None:
        extra = np.zeros(shape)
    else:
        if risk.shape != shape:
            raise ValueError(f"risk map shape {risk.shape} does not match the grid {shape}")
        if lambda_r < 0 or (risk < 0).any():
            raise ValueError("risk and lambda_r must be non-negative (A* needs non-negative costs)")
        extra = np.ascontiguousarray(lambda_r * risk, dtype=np.float64)
    use_field = heuristic is not None
    hfield = np.ascontiguousarray(heuristic, dtype=np.float64) if use_field else np.zeros((1, 1))
    if use_field and hfield.shape != shape:
        raise ValueError(f"heuristic shape {hfield.shape} does not match the grid {shape}")
    free = np.ascontiguousarray(~grid.occupied)
    parent, cost, expanded = _search(free, extra, hfield, use_field, float(grid.resolution),
                                     start[0], start[1], goal[0], goal[1], _DI, _DJ, _STEP, float(max_cost))
    if not np.isfinite(cost):
        if np.isfinite(max_cost):
            return NoPath(f"no path from {start} to {goal} cheaper than {max_cost:.3f} ({expanded} cells explored)")
        return NoPath(f"goal {goal} is unreachable from start {start} ({expanded} cells explored)")
    w = shape[1]
    flat = [goal[0] * w + goal[1]]
    while flat[-1] != start[0] * w + start[1]:
        flat.append(int(parent[flat[-1]]))
    flat_arr = np.array(flat[::-1], dtype=np.int64)
    cells = np.stack([flat_arr // w, flat_arr % w], axis=1)
    return GridPath(cells=cells, points=grid.cell_to_world(cells), cost=float(cost),
                    length_m=path_length(cells, grid.resolution), expanded=int(expanded))
