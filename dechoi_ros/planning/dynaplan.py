"""DynaPlan: re-planning on the grid around moving counterparts by detouring or waiting.

Time runs in steps; the agent and the counterparts move at most one cell a
step.  The predictor sees every counterpart's last ``obs_len`` positions
sampled every ``pred_stride`` steps and predicts ``pred_len`` positions at the
same stride; predictions are interpolated to every step of the horizon.

Each step: predict, then check the agent's current plan against the
predicted tracks with the influence radii.  On a predicted collision, choose
detour-or-wait: for w = 0..max_wait predictor steps the agent holds still for
w * pred_stride steps while the counterparts advance along their predictions,
the risk map is rebuilt from the advanced state and A* plans from the
agent's cell; a candidate costs its A* cost + ``wait_cost_per_step`` per held
step (+ ``collision_penalty`` if it still meets a predicted track); the
cheapest wins.  Candidates are tried in order of a lower bound (the static
path length plus the wait cost), so later ones are skipped once they cannot
win: the choice is exact and usually needs two or three A* runs.

Plan consistency: the executed trajectory is append-only; a re-plan replaces
only the future, starting at the agent's current cell.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.astar import LAMBDA_R, GridPath, astar, distance_field, path_length
from dechoi_ros.planning.grid import SceneGrid
from dechoi_ros.planning.obstacles import Counterpart, first_predicted_collision, overlapping
from dechoi_ros.planning.prediction import GaussianPrediction, Prediction, Predictor, prediction_means
from dechoi_ros.planning.risk import DEFAULT_GAMMA, DEFAULT_SIGMA_CELLS, RiskField, counterpart_field

EVENT_KINDS = ("plan", "detour", "wait", "replan_none")


@dataclass(frozen=True)
class DynaPlanConfig:
    """Planner settings; defaults follow the paper where it gives a value."""

    lambda_r: float = LAMBDA_R
    sigma_cells: float = DEFAULT_SIGMA_CELLS
    gamma: float = DEFAULT_GAMMA
    agent_radius_m: float = 0.25
    # Measure the risk kernel from the contact disc (agent + counterpart radius) instead of
    # the point: with 5 cm cells a 1-cell sigma alone is far smaller than a person.
    risk_from_contact_disc: bool = True
    # Steps per predictor step: 8 steps of one 5 cm cell = 0.4 s at 1 m/s, the ETH/UCY rate.
    pred_stride: int = 8
    max_wait: int | None = None  # predictor steps; None = the predictor's pred_len
    wait_cost_per_step: float | None = None  # metres of path per held step; None = one cell
    collision_penalty: float = 100.0
    risk_mode: str = "auto"  # "points", "gaussian" or "auto" (gaussian when the predictor gives covariances)
    step_seconds: float = 0.05  # for reporting waiting time in seconds


@dataclass(frozen=True)
class PlanEvent:
    """One planning decision."""

    time: int
    kind: str
    wait_steps: int
    cost: float
    agent_cell: tuple[int, int]
    predicted_collision: bool = False  # the chosen plan still meets a predicted track


@dataclass
class EpisodeResult:
    """Everything an episode did, for metrics and plots."""

    trajectory: np.ndarray  # (T+1, 2) agent cells, row/col
    points: np.ndarray  # (T+1, 2) world xy
    counterpart_tracks: np.ndarray  # (T+1, K, 2) true world xy
    events: list[PlanEvent]
    collisions: list[tuple[int, int]]  # (step, counterpart index) with true positions
    reached: bool
    path_length_m: float
    static_length_m: float
    static_plan: np.ndarray  # cells of the initial risk-free A* path
    wait_steps: int
    replan_latencies_ms: list[float]
    step_latencies_ms: list[float]
    plans: list[tuple[int, np.ndarray]] = field(default_factory=list)  # (time, future cells from the agent's cell)
    predictions: list[tuple[int, list[np.ndarray]]] = field(default_factory=list)  # at decision times
    step_seconds: float = 0.05

    @property
    def collided(self) -> bool:
        return bool(self.collisions)

    @property
    def success(self) -> bool:
        return self.reached and not self.collided

    @property
    def steps(self) -> int:
        return len(self.trajectory) - 1

    @property
    def length_ratio(self) -> float:
        return self.path_length_m / self.static_length_m if self.static_length_m > 0 else 1.0

    @property
    def wait_seconds(self) -> float:
        return self.wait_steps * self.step_seconds


def interpolate_predictions(current: np.ndarray, means: np.ndarray, stride: int) -> np.ndarray:
    """Per-step positions (K * stride, 2) at steps 1..K*stride from anchors every ``stride`` steps."""
    anchors = np.vstack([current[None], means])
    t_anchor = np.arange(len(anchors)) * stride
    t = np.arange(1, len(means) * stride + 1)
    return np.stack([np.interp(t, t_anchor, anchors[:, d]) for d in range(2)], axis=1)


class DynaPlanner:
    """Holds one episode's planning state (goal field, plan) and makes the per-step decision."""

    def __init__(self, grid: SceneGrid, goal: tuple[int, int], predictor: Predictor,
                 radii: Sequence[float], config: DynaPlanConfig | None = None) -> None:
        self.grid, self.goal, self.predictor = grid, (int(goal[0]), int(goal[1])), predictor
        self.cfg = config or DynaPlanConfig()
        if self.cfg.risk_mode not in ("auto", "points", "gaussian"):
            raise DechoiError(f"risk_mode must be auto, points or gaussian, got {self.cfg.risk_mode!r}")
        self.radii = np.asarray(radii, dtype=float)
        self.field = distance_field(grid, self.goal)
        self.stride = int(self.cfg.pred_stride)
        self.horizon = predictor.pred_len * self.stride
        self.max_wait = predictor.pred_len if self.cfg.max_wait is None else int(self.cfg.max_wait)
        self.wait_cost = grid.resolution if self.cfg.wait_cost_per_step is None else self.cfg.wait_cost_per_step

    # -- pieces -------------------------------------------------------------
    def predict(self, histories: list[np.ndarray]) -> list[Prediction]:
        return self.predictor.predict(histories) if histories else []

    def risk_field(self, current: list[np.ndarray], preds: list[Prediction], skip: int) -> RiskField:
        """Risk kernels after the counterparts advanced ``skip`` predictor steps along their predictions."""
        radius = (self.cfg.agent_radius_m + self.radii) / self.grid.resolution if self.cfg.risk_from_contact_disc \
            else np.zeros(len(preds))
        gauss_all = bool(preds) and all(isinstance(p, GaussianPrediction) for p in preds)
        if self.cfg.risk_mode == "gaussian" and not gauss_all:
            raise DechoiError("risk_mode 'gaussian' needs a predictor that returns covariances")
        use_gauss = self.cfg.risk_mode == "gaussian" or (self.cfg.risk_mode == "auto" and gauss_all)
        fields = []
        for k, (c, p) in enumerate(zip(current, preds)):
            m = prediction_means(p)
            obs = c if skip == 0 else m[skip - 1]
            covs = p.cov[skip:] if use_gauss else None
            fields.append(counterpart_field(self.grid, obs, m[skip:], covs, self.cfg.sigma_cells, self.cfg.gamma,
                                            float(radius[k])))
        return RiskField.concat(fields) if fields else RiskField.empty(self.grid.shape)

    def future_points(self, cells: np.ndarray, n: int) -> np.ndarray:
        """World xy of the agent at the next n steps when following ``cells`` (cells[0] = now), then staying."""
        idx = np.minimum(np.arange(1, n + 1), len(cells) - 1)
        return self.grid.cell_to_world(cells[idx])

    def collides(self, cells: np.ndarray, tracks: list[np.ndarray]) -> bool:
        """Does following ``cells`` meet a predicted track?

        The window is the prediction horizon counted from the agent's first
        move: a plan that holds still first is checked that much further, with
        each counterpart assumed to stay at its last predicted position, so
        waiting can never hide a conflict just past the horizon.
        """
        held = 0
        while held + 1 < len(cells) and cells[held + 1][0] == cells[0][0] and cells[held + 1][1] == cells[0][1]:
            held += 1
        n = self.horizon + held
        fut = self.future_points(cells, n)
        ext = [np.vstack([t, np.repeat(t[-1:], n - len(t), axis=0)]) if len(t) < n else t for t in tracks]
        return first_predicted_collision(fut, ext, self.cfg.agent_radius_m, self.radii) is not None

    def tracks(self, current: list[np.ndarray], preds: list[Prediction]) -> list[np.ndarray]:
        return [interpolate_predictions(c, prediction_means(p), self.stride) for c, p in zip(current, preds)]

    def initial_plan(self, cell: tuple[int, int], current: list[np.ndarray], preds: list[Prediction]) -> GridPath | None:
        risk = self.risk_field(current, preds, 0).grid_map() if preds else None
        path = astar(self.grid, cell, self.goal, risk, self.cfg.lambda_r, heuristic=self.field)
        return path if path else None

    def decide(self, cell: tuple[int, int], plan: np.ndarray, current: list[np.ndarray],
               preds: list[Prediction], tracks: list[np.ndarray]) -> tuple[np.ndarray | None, int, float, bool]:
        """Detour-or-wait: (future cells starting at the current one, held steps, cost, still collides).

        Phase 1 prices "hold w steps, then keep the current plan" for every w
        from the risk at the plan's cells only (no search); phase 2 runs A*
        for every w that can still win, bounded by the best cost so far.
        """
        base = float(self.field[cell])
        fields = [self.risk_field(current, preds, w) for w in range(self.max_wait + 1)]
        best: tuple[float, int, np.ndarray, bool] | None = None

        def consider(cost_path: float, held: int, path_cells: np.ndarray) -> None:
            nonlocal best
            cells = np.vstack([np.repeat(np.asarray(cell)[None], held, axis=0), path_cells])
            hit = self.collides(cells, tracks)
            cost = cost_path + self.wait_cost * held + (self.cfg.collision_penalty if hit else 0.0)
            if best is None or cost < best[0]:
                best = (cost, held, cells, hit)

        plan = np.asarray(plan)
        if len(plan) and tuple(plan[0]) == tuple(cell) and tuple(plan[-1]) == self.goal:
            steps = np.linalg.norm(np.diff(plan, axis=0), axis=1)
            keep = steps > 0  # a held step of the old plan is not a move
            moving = np.vstack([plan[:1], plan[1:][keep]])
            length = float(steps.sum() * self.grid.resolution)
            for w, fld in enumerate(fields):
                consider(length + self.cfg.lambda_r * float(fld.at(moving[1:]).sum()), w * self.stride, moving)
        for w, fld in enumerate(fields):
            held = w * self.stride
            bound = np.inf if best is None else best[0] - self.wait_cost * held
            if base >= bound:
                break  # no candidate from here on can beat the best one
            path = astar(self.grid, cell, self.goal, fld.grid_map(), self.cfg.lambda_r, heuristic=self.field,
                         max_cost=bound)
            if path:
                consider(path.cost, held, path.cells)
        if best is None:
            return None, 0, float("inf"), True
        return best[2], best[1], best[0], best[3]
def simulate(
    grid: SceneGrid,
    start: tuple[int, int],
    goal: tuple[int, int],
    counterparts: Sequence[Counterpart],
    predictor: Predictor | None,
    max_steps: int | None = None,
    config: DynaPlanConfig | None = None,
    replan: bool = True,
) -> EpisodeResult:
    """Run one episode: DynaPlan (``replan=True``) or the static A* plan followed blindly.

    Collisions are counted against the counterparts' true positions.
    """
    cfg = config or DynaPlanConfig()
    start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
    static = astar(grid, start, goal)
    if not static:
        raise DechoiError(f"no static path: {static.reason}")
    if replan and predictor is None:
        raise DechoiError("DynaPlan needs a predictor (replan=True)")
    max_steps = max_steps or 4 * len(static.cells) + 400
    radii = np.array([c.radius_m for c in counterparts], dtype=float)
    planner = DynaPlanner(grid, goal, predictor, radii, cfg) if replan else None
    events: list[PlanEvent] = []
    plans: list[tuple[int, np.ndarray]] = []
    pred_log: list[tuple[int, list[np.ndarray]]] = []
    replan_ms: list[float] = []
    step_ms: list[float] = []
    traj = [start]
    tracks_true = [np.array([c.position(0) for c in counterparts]).reshape(len(counterparts), 2)]
    collisions: list[tuple[int, int]] = []
    wait_steps = 0
    t = 0
    if planner is not None:
        current = [c.position(0) for c in counterparts]
        preds = planner.predict([c.history(0, predictor.obs_len, planner.stride) for c in counterparts])
        first = planner.initial_plan(start, current, preds) or static
        plan = first.cells
        events.append(PlanEvent(0, "plan", 0, first.cost, start))
    else:
        plan = static.cells
        events.append(PlanEvent(0, "plan", 0, static.cost, start))
    plans.append((0, plan.copy()))
    cursor = 0  # index of the agent's current cell in ``plan``
    while traj[-1] != goal and t < max_steps:
        cell = traj[-1]
        if planner is not None and counterparts:
            t0 = time.perf_counter()
            current = [c.position(t) for c in counterparts]
            preds = planner.predict([c.history(t, predictor.obs_len, planner.stride) for c in counterparts])
            tracks = planner.tracks(current, preds)
            future = plan[cursor:]
            if planner.collides(future, tracks):
                cells, held, cost, hit = planner.decide(cell, future, current, preds, tracks)
                if cells is None:
                    plan, cursor = np.asarray([cell, cell]), 0  # hold this step and try again
                    events.append(PlanEvent(t, "replan_none", 1, float("inf"), cell, True))
                else:
                    plan, cursor = cells, 0
                    events.append(PlanEvent(t, "wait" if held else "detour", held, cost, cell, hit))
                plans.append((t, plan.copy()))
                pred_log.append((t, [prediction_means(p).copy() for p in preds]))
                replan_ms.append((time.perf_counter() - t0) * 1e3)
            step_ms.append((time.perf_counter() - t0) * 1e3)
        nxt = tuple(int(v) for v in plan[min(cursor + 1, len(plan) - 1)])
        if nxt == cell:
            wait_steps += 1
        cursor = min(cursor + 1, len(plan) - 1)
        traj.append(nxt)
        t += 1
        pos = np.array([c.position(t) for c in counterparts]).reshape(len(counterparts), 2)
        tracks_true.append(pos)
        if len(counterparts):
            agent_xy = grid.cell_to_world(nxt)
            for k in np.flatnonzero(overlapping(agent_xy[None], pos, cfg.agent_radius_m, radii)):
                collisions.append((t, int(k)))
    cells = np.asarray(traj, dtype=np.int64)
    return EpisodeResult(
        trajectory=cells, points=grid.cell_to_world(cells), counterpart_tracks=np.stack(tracks_true),
        events=events, collisions=collisions, reached=traj[-1] == goal,
        path_length_m=path_length(cells, grid.resolution), static_length_m=static.length_m,
        static_plan=static.cells, wait_steps=wait_steps, replan_latencies_ms=replan_ms, step_latencies_ms=step_ms,
        plans=plans, predictions=pred_log, step_seconds=cfg.step_seconds,
    )
