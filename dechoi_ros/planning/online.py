"""Online DynaPlan: the detour-or-wait re-planner driven by wall/sim time and outside predictions.

:func:`~dechoi_ros.planning.dynaplan.simulate` runs a whole episode with known
counterparts and an in-process predictor.  The ``dynaplan`` ROS node cannot:
predictions arrive from the ``obstacle_predictor`` node at their own rate, the
agent's pose may or may not be measured, and time is the clock's.
:class:`OnlineDynaPlan` holds that state so the node stays a thin wrapper and
everything here is testable without ROS.  Why it works the way it does:

- **The decision is DynaPlanner's, not a copy.**  Each :meth:`OnlineDynaPlan.update`
  is one iteration of ``simulate``'s loop: per-step tracks from the predictions
  (:meth:`DynaPlanner.tracks`, i.e. :func:`interpolate_predictions`), the
  collision check of the remaining plan (:meth:`DynaPlanner.collides`) and, on
  a predicted conflict, :meth:`DynaPlanner.decide`.  ``DynaPlanner`` wants a
  predictor only for ``obs_len`` / ``pred_len``; :class:`ExternalPredictions`
  states exactly that and refuses to predict, since predictions come from
  outside.  The number of counterparts changes from message to message, so the
  planner's per-counterpart radii are set on every update.
- **Time is counted in plan steps.**  The agent moves one cell a step of
  ``step_seconds`` along its plan (held steps included), as in ``simulate``;
  step ``floor((t - t_start) / step_seconds)`` is "now".  The predictor's step
  (``pred_step_s``, 0.4 s for the ETH/UCY models) becomes
  ``pred_stride = max(1, round(pred_step_s / step_seconds))`` plan steps: the
  planner's risk bank advances whole predictor steps while waiting, so the
  stride must be an integer (with the defaults, 0.05 s steps, it is exactly 8;
  other ratios are rounded and the tracks' time scale is off by the rounding).
- **Dead reckoning, or the measured pose.**  Without a pose the executed
  trajectory advances along the plan to the current step.  With one, the pose
  is snapped to the nearest free cell; a pose within ``DEVIATION_CELLS`` (2)
  cells of the plan counts as on the plan (tracking noise: the agent is put on
  the nearest plan cell, and on a held cell at the held step nearest in plan
  time to where dead reckoning expected it, so a lagging or hurrying agent
  re-synchronises and a wait still runs out); a farther pose re-plans from
  there (kind ``"detour"``, with the reason saying so).
- **Plan consistency.**  The executed trajectory is append-only and always an
  8-connected walk on free cells: dead reckoning appends plan cells (one a
  step), a re-sync appends the plan cells between the old and the new position
  (backwards when the agent lags), a deviation appends the shortest free walk
  to the measured cell.  A re-plan replaces only the future, which starts at
  the agent's current cell.
- **Pickup.**  With ``config.pickup_steps`` = P the agent holds its start cell
  until step P (it walks to the object it carries and lifts it): every plan
  adopted before step P holds its first cell until then
  (:func:`~dechoi_ros.planning.dynaplan.hold_until`), its conflict check sees
  that hold, and detour-or-wait only weighs waits that last at least as long.
- **Commitment** (``commit_steps`` H, 0 by default).  The agent's motion is
  generated ahead in windows, so a decision cannot change what the person does
  in the next H steps (the motion generators' latency: the trajectory
  generator keeps every frame a consumer will have played before a
  regenerated window can reach it).  A conflict predicted beyond H steps is
  then decided for step H: the new plan is the current one up to H, and
  detour-or-wait runs from the cell there, with the counterparts' predictions
  advanced by H steps (:func:`shift_predictions`), so the plan that is
  published is the one the motion can follow.  A conflict inside the
  commitment is decided from now (nothing better exists).
- **Holds.**  When no candidate exists (``"replan_none"``) the agent holds its
  cell as in ``simulate``; the next update, conflict or not, plans to the goal
  again (``simulate`` would keep standing on an exhausted hold plan).
- **Inputs are validated up front** (shapes, finiteness, covariances), and an
  update that raises :class:`~dechoi_ros.errors.DechoiError` leaves the state as
  it was, so the node can log the one-line reason and carry on.

Predictions given before :meth:`OnlineDynaPlan.start` are kept and used by the
first plan.  :meth:`OnlineDynaPlan.start` may be called again to restart the
episode (a relocalised agent).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import ndimage

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.astar import AStar, GridPath, path_length
from dechoi_ros.planning.dynaplan import EVENT_KINDS, DynaPlanConfig, DynaPlanner, hold_until
from dechoi_ros.planning.grid import SceneGrid
from dechoi_ros.planning.prediction import GaussianPrediction, Prediction, prediction_means
from dechoi_ros.planning.timing import pred_stride_for

#: A measured pose this many cells (Chebyshev) from the plan or closer counts as on the plan.
DEVIATION_CELLS = 2
#: A start (or measured pose) inside an obstacle is moved to the nearest free cell within this distance.
SNAP_RADIUS_M = 0.5


@dataclass(frozen=True, eq=False)
class PlanUpdate:
    """One planning decision, in the form the ``dynaplan`` node publishes."""

    kind: str  # "plan" | "detour" | "wait" | "replan_none" (EVENT_KINDS of dynaplan.py)
    step: int  # plan step index (time since the episode start, in plan steps) at which it applies
    time_s: float  # the same in seconds since the episode start
    cells: np.ndarray  # (N, 2) future cells from the agent's current cell (cells[0] = now), held steps included
    points: np.ndarray  # (N, 2) world xy of those cells
    wait_steps: int  # held steps at the start of the new plan
    cost: float
    predicted_collision: bool  # the chosen plan still meets a predicted track
    reason: str  # one line for humans
    latency_ms: float  # wall time of the decision
    counterpart: int | None  # track id of the first predicted conflict, if any

    def __post_init__(self) -> None:
        if self.kind not in EVENT_KINDS:
            raise DechoiError(f"PlanUpdate kind must be one of {EVENT_KINDS}, got {self.kind!r}")


class ExternalPredictions:
    """The predictor DynaPlanner is given when predictions come from outside (another node).

    DynaPlanner reads ``obs_len`` and ``pred_len`` only; :meth:`predict` is
    never called by :class:`OnlineDynaPlan` and refuses, rather than invent a
    prediction.
    """

    def __init__(self, pred_len: int, obs_len: int = 8) -> None:
        self.obs_len, self.pred_len = int(obs_len), int(pred_len)

    def predict(self, histories: Sequence[np.ndarray]) -> list[Prediction]:
        raise DechoiError("predictions come from outside (the obstacle_predictor node); pass them to update()")


@dataclass(frozen=True, eq=False)
class _Predictions:
    """One validated prediction message."""

    time_s: float
    ids: list[int]
    current: list[np.ndarray]
    preds: list[Prediction]
    radii: np.ndarray


def _finite_xy(value, what: str) -> np.ndarray:
    try:
        xy = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise DechoiError(f"{what} must be two numbers (x, y), got {value!r}") from err
    if xy.shape != (2,):
        raise DechoiError(f"{what} must be two numbers (x, y), got shape {np.shape(value)}")
    if not np.isfinite(xy).all():
        raise DechoiError(f"{what} must be finite, got ({xy[0]}, {xy[1]})")
    return xy


def _finite_time(value, what: str = "time_s") -> float:
    try:
        t = float(value)
    except (TypeError, ValueError) as err:
        raise DechoiError(f"{what} must be a number, got {value!r}") from err
    if not math.isfinite(t):
        raise DechoiError(f"{what} must be finite, got {t}")
    return t


def shift_predictions(current: list[np.ndarray], preds: list[Prediction], tracks: np.ndarray, shift: int,
                      stride: int) -> tuple[list[np.ndarray], list[Prediction]]:
    """The counterparts as predicted ``shift`` steps from now: positions then (``tracks`` (H, K, 2), steps
    1..H, continued at the last step's velocity beyond them) and predictions ``stride`` steps apart from
    then on (covariances those of the nearest original prediction step)."""
    if shift <= 0 or not preds:
        return list(current), list(preds)
    tracks = np.asarray(tracks, float)
    pred_len = len(prediction_means(preds[0]))
    h = len(tracks)
    vel = tracks[-1] - tracks[-2] if h > 1 else np.zeros_like(tracks[-1])

    def at(step: int) -> np.ndarray:  # (K, 2) at ``step`` steps from now
        return tracks[step - 1] if step <= h else tracks[-1] + (step - h) * vel

    now = at(shift)
    means = np.stack([at(shift + stride * (m + 1)) for m in range(pred_len)], axis=1)  # (K, pred_len, 2)
    out: list[Prediction] = []
    for i, p in enumerate(preds):
        if isinstance(p, GaussianPrediction):
            steps = shift + stride * np.arange(1, pred_len + 1)
            idx = np.clip(np.rint(steps / stride).astype(int) - 1, 0, pred_len - 1)
            out.append(GaussianPrediction(means[i], np.asarray(p.cov)[idx]))
        else:
            out.append(means[i])
    return [c.copy() for c in now], out


class OnlineDynaPlan:
    """DynaPlan for one goal, advanced by time and fed predictions from outside.

    ``grid`` is the (inflated) walkability grid, ``goal_xy`` the goal in world
    metres.  ``config`` is a :class:`DynaPlanConfig`; its ``pred_stride`` and
    ``step_seconds`` are replaced by the values derived from ``step_seconds``
    and ``pred_step_s`` here.  Predictions have ``pred_len`` steps
    ``pred_step_s`` apart; a counterpart without a given radius gets
    ``default_radius_m``.
    """

    def __init__(self, grid: SceneGrid, goal_xy, config: DynaPlanConfig | None = None, *, step_seconds: float,
                 pred_step_s: float = 0.4, pred_len: int = 12, default_radius_m: float = 0.25,
                 commit_steps: int = 0) -> None:
        if not isinstance(grid, SceneGrid):
            raise DechoiError(f"grid must be a SceneGrid, got {type(grid).__name__}")
        step_seconds = _finite_time(step_seconds, "step_seconds")
        pred_step_s = _finite_time(pred_step_s, "pred_step_s")
        if step_seconds <= 0 or pred_step_s <= 0:
            raise DechoiError(f"step_seconds and pred_step_s must be positive, got {step_seconds} and {pred_step_s}")
        if int(pred_len) != pred_len or int(pred_len) < 1:
            raise DechoiError(f"pred_len must be a positive integer, got {pred_len}")
        default_radius_m = _finite_time(default_radius_m, "default_radius_m")
        if default_radius_m < 0:
            raise DechoiError(f"default_radius_m must be >= 0, got {default_radius_m}")
        if int(commit_steps) != commit_steps or int(commit_steps) < 0:
            raise DechoiError(f"commit_steps must be a non-negative integer, got {commit_steps}")
        self.commit_steps = int(commit_steps)
        self.grid = grid
        self.step_seconds, self.pred_step_s = step_seconds, pred_step_s
        self.pred_len, self.default_radius_m = int(pred_len), default_radius_m
        self.pred_stride = pred_stride_for(step_seconds, pred_step_s)
        self.config = dataclasses.replace(config or DynaPlanConfig(), pred_stride=self.pred_stride,
                                          step_seconds=step_seconds)
        self.goal_xy = _finite_xy(goal_xy, "goal")
        self.goal = self._check_goal(self.goal_xy)
        self.predictor = ExternalPredictions(self.pred_len)
        self.planner = DynaPlanner(grid, self.goal, self.predictor, np.zeros(0), self.config)
        self._bridge = AStar(grid)  # risk-free octile A* for walks between measured cells
        self._nearest: np.ndarray | None = None  # nearest free cell of every cell, built on first need
        self._latest: _Predictions | None = None
        self._started = False
        self._t0 = 0.0
        self._step = 0
        self._executed: list[tuple[int, int]] = []
        self._reached_step: int | None = None  # the plan step the goal cell was first executed at
        self._cells = np.zeros((0, 2), dtype=np.int64)  # the current plan (from where it was made)
        self._cursor = 0  # index of the agent's current cell in ``_cells``
        self._plan: PlanUpdate | None = None
        self._updates: list[PlanUpdate] = []

    # -- public state ----------------------------------------------------------
    @property
    def executed(self) -> np.ndarray:
        """(M, 2) cells the agent has executed so far (append-only; an 8-connected walk on free cells)."""
        return np.asarray(self._executed, dtype=np.int64).reshape(-1, 2)

    @property
    def plan(self) -> PlanUpdate:
        """The current plan (the last decision)."""
        if self._plan is None:
            raise DechoiError("no plan yet: call start() first")
        return self._plan

    @property
    def updates(self) -> list[PlanUpdate]:
        """Every decision of this episode, oldest first."""
        return list(self._updates)

    @property
    def reached(self) -> bool:
        return bool(self._executed) and self._executed[-1] == self.goal

    @property
    def step(self) -> int:
        """The current plan step (time since the episode start, in plan steps)."""
        return self._step

    @property
    def reached_step(self) -> int | None:
        """The plan step the agent arrived at the goal (None: not yet). Dead reckoning knows it to the step
        whenever the next update comes (a late or dropped prediction moves :attr:`step` past it, not this); a
        measured pose, at the step it was measured."""
        return self._reached_step

    def _note_arrival(self, step: int) -> None:
        """Record ``step`` as the arrival when the last executed cell is the goal for the first time."""
        if self._reached_step is None and self.reached:
            self._reached_step = step

    @property
    def agent_cell(self) -> tuple[int, int]:
        if not self._executed:
            raise DechoiError("no agent cell yet: call start() first")
        return self._executed[-1]

    @property
    def start_time(self) -> float:
        """The episode start (seconds, the clock :meth:`start` was given); 0 before the first start."""
        return self._t0

    def time_of_step(self, step: int) -> float:
        """The clock time (seconds) of plan step ``step``: the episode start + step * step_seconds."""
        return self._t0 + step * self.step_seconds

    def risk_map(self, current, means, covs=None) -> np.ndarray:
        """The risk map R (the grid's shape) of these predictions as they stand now (no predictor step
        skipped), every counterpart with ``default_radius_m``: ``current`` (K, 2), ``means`` (K, pred_len, 2),
        ``covs`` (K, pred_len, 2, 2) or None (point predictions). Zero everywhere without counterparts."""
        k = len(means)
        if not k:
            return np.zeros(self.grid.shape)
        preds = [GaussianPrediction(m, c) for m, c in zip(means, covs)] if covs is not None else list(means)
        self.planner.radii = np.full(k, self.default_radius_m)
        return self.planner.risk_field(list(current), preds, 0).grid_map()

    # -- validation --------------------------------------------------------------
    def _bounds_text(self) -> str:
        (x0, y0), res = self.grid.origin_xy, self.grid.resolution
        h, w = self.grid.shape
        return f"bounds x [{x0:.2f}, {x0 + w * res:.2f}], y [{y0:.2f}, {y0 + h * res:.2f}]"

    def _check_goal(self, xy: np.ndarray) -> tuple[int, int]:
        cell = self.grid.world_to_cell(xy)
        where = f"goal ({xy[0]:.2f}, {xy[1]:.2f})"
        if not self.grid.in_bounds(cell):
            raise DechoiError(f"{where} is off the map ({self._bounds_text()})")
        if self.grid.occupied[cell[0], cell[1]]:
            raise DechoiError(f"{where} is inside an obstacle")
        return int(cell[0]), int(cell[1])

    def _snap(self, xy: np.ndarray, what: str) -> tuple[int, int]:
        """The free cell of a world point: its own, else the nearest free one within SNAP_RADIUS_M."""
        cell = self.grid.world_to_cell(xy)
        if self.grid.in_bounds(cell) and not self.grid.occupied[cell[0], cell[1]]:
            return int(cell[0]), int(cell[1])
        if self.grid.occupied.all():
            raise DechoiError("the map has no free cell")
        if self._nearest is None:
            self._nearest = ndimage.distance_transform_edt(self.grid.occupied, return_distances=False,
                                                           return_indices=True)
        h, w = self.grid.shape
        i, j = int(np.clip(cell[0], 0, h - 1)), int(np.clip(cell[1], 0, w - 1))
        free = (int(self._nearest[0, i, j]), int(self._nearest[1, i, j]))
        dist = float(np.linalg.norm(self.grid.cell_to_world(free) - xy))
        if dist > SNAP_RADIUS_M:
            where = "off the map" if not self.grid.in_bounds(cell) else "inside an obstacle"
            raise DechoiError(f"{what} ({xy[0]:.2f}, {xy[1]:.2f}) is {where}, {dist:.2f} m from the nearest free "
                              f"cell (more than {SNAP_RADIUS_M} m; {self._bounds_text()})")
        return free

    def _validate(self, time_s: float, ids, means, covs, current, radii) -> _Predictions:
        try:
            ids = [int(i) for i in ids]
        except (TypeError, ValueError) as err:
            raise DechoiError(f"ids must be integers, got {ids!r}") from err
        k = len(ids)
        if len(set(ids)) != k:
            raise DechoiError(f"ids must be distinct, got {ids}")
        means = np.asarray(means, dtype=float)
        current = np.asarray(current, dtype=float)
        if k == 0 and means.size == 0 and current.size == 0:
            means, current = np.zeros((0, self.pred_len, 2)), np.zeros((0, 2))
        if means.shape != (k, self.pred_len, 2):
            raise DechoiError(f"means must be (K={k}, pred_len={self.pred_len}, 2), got {means.shape}")
        if current.shape != (k, 2):
            raise DechoiError(f"current must be (K={k}, 2), got {current.shape}")
        if not (np.isfinite(means).all() and np.isfinite(current).all()):
            raise DechoiError("means and current must be finite")
        if covs is not None:
            covs = np.asarray(covs, dtype=float)
            if k == 0 and covs.size == 0:
                covs = np.zeros((0, self.pred_len, 2, 2))
            if covs.shape != (k, self.pred_len, 2, 2):
                raise DechoiError(f"covs must be (K={k}, pred_len={self.pred_len}, 2, 2), got {covs.shape}")
            if not np.isfinite(covs).all():
                raise DechoiError("covs must be finite")
            scale = max(1.0, float(np.abs(covs).max())) if k else 1.0
            if k and (np.abs(covs - np.swapaxes(covs, -1, -2)).max() > 1e-6 * scale
                      or np.linalg.eigvalsh(covs).min() < -1e-9 * scale):
                raise DechoiError("covs must be symmetric positive semi-definite 2x2 matrices")
        elif self.config.risk_mode == "gaussian" and k:
            raise DechoiError("risk_mode 'gaussian' needs covariances (covs)")
        if radii is None:
            radii = np.full(k, self.default_radius_m)
        else:
            radii = np.asarray(radii, dtype=float).reshape(-1)
            if radii.shape != (k,) or not np.isfinite(radii).all() or (radii < 0).any():
                raise DechoiError(f"radii must be K={k} finite non-negative numbers, got {radii.tolist()}")
        preds: list[Prediction] = ([GaussianPrediction(m, c) for m, c in zip(means, covs)] if covs is not None
                                   else [m.copy() for m in means])
        return _Predictions(time_s, ids, [c.copy() for c in current], preds, radii)

    # -- episode ---------------------------------------------------------------
    def start(self, agent_xy, time_s: float = 0.0) -> PlanUpdate:
        """Start (or restart) the episode at ``time_s`` from ``agent_xy``: the first plan.

        Risk-free A* when no predictions were given yet, else A* on the risk map
        of the latest predictions (and detour-or-wait if even that plan meets a
        predicted track).
        """
        t_wall = time.perf_counter()
        time_s = _finite_time(time_s)
        cell = self._snap(_finite_xy(agent_xy, "agent start"), "agent start")
        path = self._plan_to_goal(cell, self._latest)
        self._t0, self._step, self._started = time_s, 0, True
        self._executed = [cell]
        self._reached_step = None
        self._note_arrival(0)
        self._updates = []
        update = self._first_plan_decision(cell, path, self._latest, t_wall, reason_prefix="")
        return update

    def update(self, time_s: float, ids: Sequence[int], means, covs, current, agent_xy=None,
               radii=None) -> PlanUpdate | None:
        """Advance to ``time_s``, then check the plan against these predictions (None: the plan stands).

        ``ids`` (K,) track ids; ``means`` (K, pred_len, 2) predicted xy at
        ``pred_step_s`` after ``time_s``; ``covs`` (K, pred_len, 2, 2) or None;
        ``current`` (K, 2) positions at ``time_s``; ``agent_xy`` the measured
        agent pose or None (dead reckoning); ``radii`` (K,) or None.
        Before :meth:`start` the predictions are only kept for the first plan.
        """
        t_wall = time.perf_counter()
        time_s = _finite_time(time_s)
        agent = None if agent_xy is None else _finite_xy(agent_xy, "agent_xy")
        pred = self._validate(time_s, ids, means, covs, current, radii)
        if not self._started:
            self._latest = pred
            return None
        if time_s < self._t0:
            raise DechoiError(f"time_s {time_s} is before the episode start {self._t0}")
        target = max(self._step, int(math.floor((time_s - self._t0) / self.step_seconds + 1e-9)))
        if agent is None:
            result = self._dead_reckon(target, pred, t_wall)
        else:
            result = self._measured(target, agent, pred, t_wall)
        self._latest = pred
        return result

    # -- internals -------------------------------------------------------------
    def _set_radii(self, pred: _Predictions | None) -> None:
        self.planner.radii = np.zeros(0) if pred is None else pred.radii

    def _plan_to_goal(self, cell: tuple[int, int], pred: _Predictions | None) -> GridPath:
        """A* from ``cell`` on the risk of ``pred`` (risk-free without); DechoiError with A*'s reason if none."""
        self._set_radii(pred)
        path = self.planner.initial_plan(cell, pred.current if pred else [], pred.preds if pred else [])
        if path is None:
            reason = self.planner.search.plan(cell, self.goal)
            text = reason.reason if not reason else "no path under the risk map"
            raise DechoiError(f"no path to the goal: {text}")
        return path

    def _advance_plan(self, target: int) -> tuple[list[tuple[int, int]], int]:
        """Cells dead reckoning appends up to step ``target`` and the new cursor (the plan's end is held)."""
        out = []
        cursor = self._cursor
        last = self._executed[-1]
        for _ in range(target - self._step):
            if last == self.goal:
                break
            cursor = min(cursor + 1, len(self._cells) - 1)
            last = (int(self._cells[cursor, 0]), int(self._cells[cursor, 1]))
            out.append(last)
        return out, cursor

    def _dead_reckon(self, target: int, pred: _Predictions, t_wall: float) -> PlanUpdate | None:
        walked, cursor = self._advance_plan(target)
        self._executed.extend(walked)
        self._note_arrival(self._step + len(walked))  # one cell a step; the walk stops at the goal
        self._cursor, self._step = cursor, target
        return self._check(pred, t_wall)

    def _measured(self, target: int, agent: np.ndarray, pred: _Predictions, t_wall: float) -> PlanUpdate | None:
        cell = self._snap(agent, "agent")
        expected = min(self._cursor + (target - self._step), len(self._cells) - 1)
        diff = self._cells - np.asarray(cell)
        cheb = np.abs(diff).max(axis=1)
        near = np.flatnonzero(cheb <= DEVIATION_CELLS)
        if len(near):
            # On the plan: the plan cell nearest to the pose; among equally near ones (a held cell) the one
            # nearest in plan time to where dead reckoning expected the agent.
            dist = np.hypot(diff[near, 0], diff[near, 1])
            idx = int(near[np.lexsort((np.abs(near - expected), dist))[0]])
            if idx >= self._cursor:
                walked = [tuple(int(v) for v in c) for c in self._cells[self._cursor + 1: idx + 1]]
            else:
                walked = [tuple(int(v) for v in c) for c in self._cells[idx: self._cursor][::-1]]
            self._executed.extend(walked)
            self._note_arrival(target)
            self._cursor, self._step = idx, target
            return self._check(pred, t_wall)
        # Off the plan: walk there, then plan from there.
        last = self._executed[-1]
        bridge = self._bridge.plan(last, cell)
        if not bridge:
            raise DechoiError(f"agent measured at ({agent[0]:.2f}, {agent[1]:.2f}) cannot be reached from its last "
                              f"cell {last}: {bridge.reason}; call start() to restart")
        path = self._plan_to_goal(cell, pred)
        off = int(cheb.min())
        self._executed.extend(tuple(int(v) for v in c) for c in bridge.cells[1:])
        self._note_arrival(target)
        self._step = target
        self._cells, self._cursor = path.cells, 0
        prefix = (f"agent measured at ({agent[0]:.2f}, {agent[1]:.2f}), {off} cells "
                  f"({off * self.grid.resolution:.2f} m) off the plan; re-planned from there")
        return self._first_plan_decision(cell, path, pred, t_wall, reason_prefix=prefix, kind="detour")

    def _pickup_left(self) -> int:
        """Steps the agent still holds its start for the pickup (config.pickup_steps), from now."""
        return max(0, int(self.config.pickup_steps) - self._step)

    def _first_plan_decision(self, cell: tuple[int, int], path: GridPath, pred: _Predictions | None,
                             t_wall: float, reason_prefix: str, kind: str = "plan") -> PlanUpdate:
        """Adopt ``path`` from ``cell``; if it still meets a predicted track, detour-or-wait from there."""
        cells = hold_until(path.cells, self._pickup_left())
        self._cells, self._cursor = cells, 0
        if pred is not None and pred.ids:
            tracks = self.planner.tracks(pred.current, pred.preds)
            conflict = self._conflict(cells, tracks, pred)
            if conflict is not None:
                label = "on the first plan" if kind == "plan" and not reason_prefix else "on the new plan"
                return self._decide(cell, pred, tracks, conflict, t_wall, reason_prefix, label)
        what = reason_prefix or ("first plan: A* on the predicted risk map" if pred is not None and pred.ids
                                 else "first plan: risk-free A*")
        if kind == "plan" and reason_prefix == "":
            what += f" ({path.length_m:.2f} m)"
            if self._pickup_left():
                what += f", holding the start {self._pickup_left() * self.step_seconds:.2f} s for the pickup"
        return self._adopt(kind, cells, 0, path.cost, False, what, t_wall, None)

    def _conflict(self, cells: np.ndarray, tracks: np.ndarray, pred: _Predictions):
        """(step, counterpart index, centre distance, contact distance) of the first predicted conflict, or None."""
        self._set_radii(pred)
        hit = self.planner.first_collision(cells, tracks)
        if hit is None:
            return None
        j = hit[0]
        agent = self.planner.future_points(np.asarray(cells), j + 1)[j]
        at = tracks[min(j, len(tracks) - 1)]
        d = np.linalg.norm(at - agent, axis=1)
        reach = self.config.agent_radius_m + pred.radii
        k = int(np.argmin(d - reach))
        return j, k, float(d[k]), float(reach[k])

    def _check(self, pred: _Predictions, t_wall: float) -> PlanUpdate | None:
        """One iteration of simulate()'s loop on the remaining plan."""
        cell = self._executed[-1]
        future = self._cells[self._cursor:]
        hold_over = tuple(int(v) for v in self._cells[-1]) != self.goal
        if self.reached:
            return None
        if hold_over:  # a replan_none hold ran out: plan to the goal again, then check that plan
            path = self._plan_to_goal(cell, pred)
            return self._first_plan_decision(cell, path, pred, t_wall, "hold over: re-planned to the goal")
        if not pred.ids:
            return None
        tracks = self.planner.tracks(pred.current, pred.preds)
        conflict = self._conflict(future, tracks, pred)
        if conflict is None:
            return None
        committed = min(self.commit_steps, len(future) - 1)
        if committed > 0 and conflict[0] >= committed:  # avoidable after the committed steps: decide for then
            update = self._decide_committed(committed, pred, tracks, conflict, t_wall)
            if update is not None:
                return update
        return self._decide(cell, pred, tracks, conflict, t_wall, "", "on the old plan")

    def _decide_committed(self, committed: int, pred: _Predictions, tracks: np.ndarray, conflict,
                          t_wall: float) -> PlanUpdate | None:
        """Detour-or-wait from the plan's cell ``committed`` steps ahead, the plan kept until then; None when no
        candidate exists from there."""
        j, k, d, reach = conflict
        future = self._cells[self._cursor:]
        there = tuple(int(v) for v in future[committed])
        current, preds = shift_predictions(pred.current, pred.preds, tracks, committed, self.pred_stride)
        self._set_radii(pred)
        ahead = self.planner.tracks(current, preds)
        cells, held, cost, hit = self.planner.decide(there, future[committed:], current, preds, ahead,
                                                     min_hold=self._pickup_left() - committed)
        if cells is None:
            return None
        kind = "wait" if held else "detour"
        moving = path_length(cells, self.grid.resolution)
        what = (f"wait {held * self.step_seconds:.2f} s ({held} steps), then {moving:.2f} m to the goal" if held
                else f"detour: {moving:.2f} m to the goal")
        if hit:
            what += " (still meets a predicted track: the least bad candidate)"
        why = (f"counterpart {pred.ids[k]} predicted within {d:.2f} m (contact below {reach:.2f} m) at "
               f"+{(j + 1) * self.step_seconds:.2f} s on the old plan; decided for +{committed * self.step_seconds:.2f}"
               f" s, the motion is committed until then")
        full = np.vstack([future[:committed], np.asarray(cells, dtype=np.int64)])
        return self._adopt(kind, full, int(held), float(cost), bool(hit), f"{why}; {what}", t_wall, pred.ids[k])

    def _decide(self, cell: tuple[int, int], pred: _Predictions, tracks: np.ndarray, conflict, t_wall: float,
                reason_prefix: str, label: str) -> PlanUpdate:
        """Detour-or-wait from ``cell`` against the remaining plan (``_cells[_cursor:]``)."""
        j, k, d, reach = conflict
        cid = pred.ids[k]
        why = (f"counterpart {cid} predicted within {d:.2f} m (contact below {reach:.2f} m) at "
               f"+{(j + 1) * self.step_seconds:.2f} s {label}")
        if reason_prefix:
            why = f"{reason_prefix}; {why}"
        plan = self._cells[self._cursor:]
        self._set_radii(pred)
        cells, held, cost, hit = self.planner.decide(cell, plan, pred.current, pred.preds, tracks,
                                                     min_hold=self._pickup_left())
        if cells is None:
            cells = np.asarray([cell, cell], dtype=np.int64)
            return self._adopt("replan_none", cells, 1, float("inf"), True,
                               f"{why}; no candidate plan: holding one step", t_wall, cid)
        kind = "wait" if held else "detour"
        moving = path_length(cells, self.grid.resolution)
        if held:
            what = f"wait {held * self.step_seconds:.2f} s ({held} steps), then {moving:.2f} m to the goal"
        else:
            what = f"detour: {moving:.2f} m to the goal"
        if hit:
            what += " (still meets a predicted track: the least bad candidate)"
        return self._adopt(kind, np.asarray(cells, dtype=np.int64), int(held), float(cost), bool(hit),
                           f"{why}; {what}", t_wall, cid)

    def _adopt(self, kind: str, cells: np.ndarray, wait_steps: int, cost: float, hit: bool, reason: str,
               t_wall: float, counterpart: int | None) -> PlanUpdate:
        cells = hold_until(np.asarray(cells, dtype=np.int64), self._pickup_left())
        self._cells, self._cursor = cells, 0
        update = PlanUpdate(kind=kind, step=self._step, time_s=self._step * self.step_seconds, cells=cells.copy(),
                            points=self.grid.cell_to_world(cells), wait_steps=int(wait_steps), cost=float(cost),
                            predicted_collision=bool(hit), reason=reason,
                            latency_ms=(time.perf_counter() - t_wall) * 1e3, counterpart=counterpart)
        self._plan = update
        self._updates.append(update)
        return update
