"""Moving counterparts and the circular-radius collision test.

A counterpart walks its own deterministic A* path one cell per step (after an
optional delay; a negative delay starts it part-way along) and then stands at
its goal.  It does not react to the agent: the agent must avoid it.
Collision = the influence discs of the agent and a counterpart overlap
(centre distance < sum of radii).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.astar import astar
from dechoi_ros.planning.grid import SceneGrid

DEFAULT_RADIUS_M = 0.25


@dataclass(frozen=True, eq=False)
class Counterpart:
    """A moving person: its path (cells and world points), influence radius and start delay."""

    cells: np.ndarray
    points: np.ndarray
    radius_m: float = DEFAULT_RADIUS_M
    delay: int = 0
    name: str = "counterpart"

    @classmethod
    def along_astar(cls, grid: SceneGrid, start: tuple[int, int], goal: tuple[int, int],
                    radius_m: float = DEFAULT_RADIUS_M, delay: int = 0, name: str = "counterpart") -> "Counterpart":
        path = astar(grid, start, goal)
        if not path:
            raise DechoiError(f"{name}: {path.reason}")
        return cls(cells=path.cells, points=path.points, radius_m=radius_m, delay=delay, name=name)

    def index_at(self, t: np.ndarray | int) -> np.ndarray:
        return np.minimum(np.maximum(np.asarray(t) - self.delay, 0), len(self.cells) - 1)

    def position(self, t: int) -> np.ndarray:
        """World xy at step t (steps before 0 see the first position)."""
        return self.points[min(max(int(t) - self.delay, 0), len(self.cells) - 1)]

    def positions(self, ts: np.ndarray) -> np.ndarray:
        return self.points[self.index_at(ts)]

    def history(self, t: int, obs_len: int, stride: int) -> np.ndarray:
        """The (obs_len, 2) observed positions at t - stride*(obs_len-1), ..., t."""
        ts = t - stride * np.arange(obs_len - 1, -1, -1)
        return self.positions(ts)

    def finished(self, t: int) -> bool:
        return t - self.delay >= len(self.cells) - 1


def overlapping(agent_xy: np.ndarray, others_xy: np.ndarray, agent_radius: float, radii: np.ndarray) -> np.ndarray:
    """Bool mask over ``others_xy`` (..., 2): discs overlap the agent's disc at ``agent_xy`` (..., 2)."""
    d = np.linalg.norm(np.asarray(others_xy, float) - np.asarray(agent_xy, float), axis=-1)
    return d < agent_radius + np.asarray(radii, float)


def first_predicted_collision(agent_future: np.ndarray, predicted: np.ndarray | list[np.ndarray],
                              agent_radius: float, radii: np.ndarray) -> tuple[int, int] | None:
    """First (step index, counterpart index) where the agent's future (J, 2) meets a predicted track.

    ``predicted``: (J, K, 2) or a list of K tracks (J, 2).  Predictions only,
    as in the paper: the true future positions are not used.
    """
    if isinstance(predicted, list):
        if not predicted:
            return None
        predicted = np.stack([p[: len(agent_future)] for p in predicted], axis=1)
    if predicted.shape[1] == 0:
        return None
    n = min(len(agent_future), len(predicted))
    diff = predicted[:n] - agent_future[:n, None, :]
    reach = agent_radius + np.asarray(radii, float)
    hits = (diff[..., 0] ** 2 + diff[..., 1] ** 2) < (reach**2)[None, :]
    if not hits.any():
        return None
    j, k = np.argwhere(hits)[0]
    return int(j), int(k)
