"""A*: optimal against a plain-Python Dijkstra, valid moves, walls, bounds and the distance field."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.planning.astar import LAMBDA_R, NoPath, astar, distance_field, path_cost
from dechoi_ros.planning.grid import SceneGrid

MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


def reference_costs(occ: np.ndarray, start, risk, res: float, lam: float) -> np.ndarray:
    """Textbook Dijkstra with the same cost and corner rule, in plain Python."""
    h, w = occ.shape
    dist = np.full((h, w), np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        for di, dj in MOVES:
            ni, nj = i + di, j + dj
            if not (0 <= ni < h and 0 <= nj < w) or occ[ni, nj]:
                continue
            if di and dj and (occ[i + di, j] or occ[i, j + dj]):
                continue
            nd = d + math.hypot(di, dj) * res + lam * risk[ni, nj]
            if nd < dist[ni, nj]:
                dist[ni, nj] = nd
                heapq.heappush(heap, (nd, (ni, nj)))
    return dist


def assert_valid_path(cells: np.ndarray, occ: np.ndarray) -> None:
    steps = np.diff(cells, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1), "every step moves to one of the 8 neighbours"
    assert not occ[cells[:, 0], cells[:, 1]].any(), "the path never enters an occupied cell"
    for (i, j), (di, dj) in zip(cells[:-1], steps):
        if di and dj:
            assert not occ[i + di, j] and not occ[i, j + dj], "no diagonal cuts an occupied corner"


@st.composite
def grid_cases(draw):
    h = draw(st.integers(3, 11))
    w = draw(st.integers(3, 11))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < draw(st.floats(0.0, 0.4))
    free = np.argwhere(~occ)
    if len(free) < 2:
        occ[0, 0] = occ[-1, -1] = False
        free = np.argwhere(~occ)
    s = tuple(free[rng.integers(len(free))])
    g = tuple(free[rng.integers(len(free))])
    risk = rng.random((h, w)) * draw(st.sampled_from([0.0, 0.3, 2.0]))
    res = draw(st.sampled_from([0.05, 0.1, 1.0]))
    return occ, s, g, risk, res


@settings(max_examples=150, deadline=None)
@given(grid_cases())
def test_astar_matches_python_reference(case):
    occ, s, g, risk, res = case
    grid = SceneGrid(occ, resolution=res)
    ref = reference_costs(occ, s, risk, res, LAMBDA_R)[g]
    path = astar(grid, s, g, risk=risk)
    if not np.isfinite(ref):
        assert isinstance(path, NoPath) and "unreachable" in path.reason
        return
    assert path, path
    assert path.cost == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert tuple(path.cells[0]) == s and tuple(path.cells[-1]) == g
    assert_valid_path(path.cells, occ)
    assert path_cost(path.cells, res, risk) == pytest.approx(path.cost, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(path.points, grid.cell_to_world(path.cells))
    # The exact distance-field heuristic finds a path of the same cost.
    field = distance_field(grid, g)
    assert astar(grid, s, g, risk=risk, heuristic=field).cost == pytest.approx(ref, rel=1e-9, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(grid_cases())
def test_distance_field_is_the_static_shortest_path(case):
    occ, _, g, _, res = case
    grid = SceneGrid(occ, resolution=res)
    ref = reference_costs(occ, g, np.zeros(occ.shape), res, 0.0)
    np.testing.assert_allclose(distance_field(grid, g), ref, rtol=1e-9, atol=1e-9)


def test_no_path_through_a_wall_and_the_door_is_used():
    occ = np.zeros((30, 40), bool)
    occ[:, 20] = True
    grid = SceneGrid(occ)
    blocked = astar(grid, (15, 5), (15, 35))
    assert not blocked and "unreachable" in blocked.reason
    occ[24:27, 20] = False  # a door
    path = astar(SceneGrid(occ), (15, 5), (15, 35))
    assert path and any(tuple(c) in {(24, 20), (25, 20), (26, 20)} for c in path.cells)


def test_diagonal_gap_between_two_blocks_is_not_passable():
    occ = np.zeros((4, 4), bool)
    occ[0, 1] = occ[1, 0] = True  # (0,0) only touches (1,1) across a corner
    assert not astar(SceneGrid(occ), (0, 0), (3, 3))


def test_bad_endpoints_give_reasons():
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True
    grid = SceneGrid(occ)
    assert "occupied" in astar(grid, (2, 2), (0, 0)).reason
    assert "outside" in astar(grid, (0, 0), (9, 0)).reason


def test_risk_bends_the_path_and_bound_prunes():
    grid = SceneGrid(np.zeros((41, 41), bool), resolution=0.05)
    straight = astar(grid, (20, 0), (20, 40))
    assert straight.length_m == pytest.approx(40 * 0.05)
    risk = np.zeros(grid.shape)
    risk[15:26, 18:23] = 1.0  # a risky block on the straight line
    bent = astar(grid, (20, 0), (20, 40), risk=risk)
    assert not (risk[bent.cells[:, 0], bent.cells[:, 1]] > 0).any()  # going around is cheaper than 4 per cell
    assert bent.cost > straight.cost
    assert not astar(grid, (20, 0), (20, 40), risk=risk, max_cost=bent.cost - 1e-3)
    again = astar(grid, (20, 0), (20, 40), risk=risk, max_cost=bent.cost + 1e-3)
    assert again and again.cost == pytest.approx(bent.cost)
