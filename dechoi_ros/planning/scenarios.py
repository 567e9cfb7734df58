"""Seeded planning scenarios: a procedural scene, an agent task and counterparts that cross it.

Counterparts are placed so that, on the agent's static plan, they would meet
the agent: each one's own A* path passes near a point of the agent's static
path and its start delay is set so both arrive there at about the same step.
That makes every scenario a real test of detour-or-wait rather than an empty room.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.astar import astar
from dechoi_ros.planning.grid import SceneGrid, inflate, largest_free_component, project_scene
from dechoi_ros.planning.obstacles import DEFAULT_RADIUS_M, Counterpart
from dechoi_ros.planning.scene import IndoorScene, procedural_scene


@dataclass
class Scenario:
    """One benchmark case."""

    seed: int
    scene: IndoorScene
    raw_grid: SceneGrid
    grid: SceneGrid  # inflated: what the agent plans on
    start: tuple[int, int]
    goal: tuple[int, int]
    counterparts: list[Counterpart]


def _pick(rng: np.random.Generator, cells: np.ndarray) -> tuple[int, int]:
    c = cells[int(rng.integers(len(cells)))]
    return int(c[0]), int(c[1])


def _dist_to(cells: np.ndarray, cell: np.ndarray) -> float:
    return float(np.min(np.linalg.norm(cells - np.asarray(cell), axis=1)))


def make_scenario(seed: int, n_counterparts: int = 1, resolution: float = 0.05, margin_m: float = 0.3,
                  radius_m: float = DEFAULT_RADIUS_M, tries: int = 300) -> Scenario:
    """Build scenario ``seed`` with ``n_counterparts`` crossing counterparts (deterministic)."""
    rng = np.random.default_rng(seed)
    scene = procedural_scene(seed)
    raw = project_scene(scene, resolution=resolution)
    grid = inflate(raw, margin_m)
    comp = largest_free_component(grid)
    free = np.argwhere(comp)
    if len(free) < 100:
        raise DechoiError(f"scenario {seed}: too little free space ({len(free)} cells)")
    # Agent task: the longest of a few random start/goal pairs, so it spans the scene.
    best = None
    for _ in range(12):
        s, g = _pick(rng, free), _pick(rng, free)
        d = np.hypot(s[0] - g[0], s[1] - g[1])
        if best is None or d > best[0]:
            best = (d, s, g)
    _, start, goal = best
    static = astar(grid, start, goal)
    if not static:
        raise DechoiError(f"scenario {seed}: {static.reason}")
    n = len(static.cells)
    counterparts: list[Counterpart] = []
    for k in range(n_counterparts):
        for _ in range(tries):
            m = int(rng.integers(int(0.25 * n), max(int(0.75 * n), int(0.25 * n) + 1)))
            meet = static.cells[m]
            # Start and goal on opposite sides of the meeting point, 1.5-4 m away from it.
            ang = rng.uniform(0, 2 * np.pi)
            dist_s, dist_g = rng.uniform(1.5, 4.0, size=2) / resolution
            s = np.rint(meet + dist_s * np.array([np.sin(ang), np.cos(ang)])).astype(int)
            g = np.rint(meet - dist_g * np.array([np.sin(ang), np.cos(ang)])).astype(int)
            if not (grid.in_bounds(s) and grid.in_bounds(g)) or not (comp[tuple(s)] and comp[tuple(g)]):
                continue
            # Ends away from the agent's route and task, so a counterpart standing at its
            # goal never blocks the agent for good (it must be avoided while walking).
            if min(_dist_to(static.cells, s), _dist_to(static.cells, g)) * resolution < 1.0:
                continue
            path = astar(grid, tuple(s), tuple(g))
            if not path or len(path.cells) < 10:
                continue
            d = np.linalg.norm(path.cells - meet, axis=1)
            q = int(np.argmin(d))
            if d[q] * resolution > 0.3:
                continue
            jitter = int(rng.integers(-10, 11))
            cp = Counterpart(cells=path.cells, points=path.points, radius_m=radius_m, delay=m - q + jitter,
                             name=f"counterpart_{k}")
            # A negative delay starts it part-way along: never on top of the agent at t = 0.
            if np.linalg.norm(cp.position(0) - grid.cell_to_world(start)) < 1.0:
                continue
            counterparts.append(cp)
            break
        else:
            raise DechoiError(f"scenario {seed}: could not place counterpart {k} across the agent's path")
    return Scenario(seed=seed, scene=scene, raw_grid=raw, grid=grid, start=start, goal=goal, counterparts=counterparts)


def iter_scenarios(n: int, n_counterparts: int | Callable[[int], int] = 1, seed0: int = 0,
                   skipped: list[str] | None = None, max_tries: int | None = None) -> Iterator[Scenario]:
    """The first ``n`` buildable scenarios from ``seed0`` on (seeds whose layout admits no crossing are skipped).

    ``n_counterparts`` may be a function of the seed; skipped seeds' reasons
    are appended to ``skipped`` when given.
    """
    count = (lambda s: n_counterparts) if isinstance(n_counterparts, int) else n_counterparts
    return buildable(n, seed0, lambda seed: make_scenario(seed, count(seed)), "scenarios", skipped, max_tries)


def buildable(n: int, seed0: int, make: Callable[[int], Scenario], what: str = "scenarios",
              skipped: list[str] | None = None, max_tries: int | None = None) -> Iterator[Scenario]:
    """The first ``n`` seeds from ``seed0`` on for which ``make(seed)`` builds (a DechoiError skips the seed,
    its reason appended to ``skipped``); at most ``max_tries`` (default 4n + 20) seeds are tried."""
    limit = max_tries if max_tries is not None else 4 * n + 20
    made, seed = 0, seed0
    while made < n:
        if seed - seed0 >= limit:
            raise DechoiError(f"could only build {made} of {n} {what} from seed {seed0} in {limit} seeds")
        try:
            sc = make(seed)
        except DechoiError as err:
            if skipped is not None:
                skipped.append(str(err))
        else:
            made += 1
            yield sc
        seed += 1
