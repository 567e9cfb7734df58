"""dynaplan: DynaPlan as a node. A map, a far goal, the agent and predicted counterparts in; a plan out.

In: map (OccupancyGrid, transient local; inflated by ``margin_m`` for planning), goal (PoseStamped: the
agent's far goal, one episode each), agent_pose (PoseStamped: the start, needed before a goal; later ones
optional: without them the agent is taken to follow its plan, as the generators' motion does), predicted_obstacles (the obstacle_predictor's contract,
:mod:`msg_adapters.multidof`). Out:

- plan (nav_msgs/Path, transient local): header = the goal's stamp and frame; pose i stamped
  episode start + (step + i) * step_seconds, so a consumer knows the plan time of every pose (the first
  pose is the agent now; a re-plan starts at the agent's current cell and keeps what was executed);
- risk_map (OccupancyGrid, 0-100: the risk R of the latest predictions, scaled to its maximum);
- replan_events (std_msgs/String, one JSON object each: ``kind`` plan | detour | wait | replan_none |
  reached, ``goal_stamp`` [sec, nanosec], ``step``, ``time_s`` (since the episode start), ``wait_steps``,
  ``wait_s``, ``reason``, ``counterpart``, ``predicted_collision``, ``latency_ms``).

Each predicted_obstacles message is checked against the plan at once (re-plan latency = that
message in -> plan out); a timer advances the agent when no prediction arrives. The current position of
a counterpart is the prediction's first step extrapolated back one step (2 m_0 - m_1), since the
message carries only the future (:func:`~dechoi_ros.planning.prediction.observed_positions`).
"""
from __future__ import annotations

import json
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from std_msgs.msg import Header, String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from dechoi_ros.errors import DechoiError, MessageError
from dechoi_ros.nodes.base import DechoiNode, node_main
from dechoi_ros.nodes.params import ParamSpec
from msg_adapters.multidof import multidof_to_predictions
from msg_adapters.occupancy_grid import occupancy_grid_to_scene_grid, risk_to_occupancy_grid
from msg_adapters.path import array_to_path
from msg_adapters.poses import pose_to_position_rotation
from msg_adapters.stamps import MAX_CLOCK_SKEW_S, check_clock_skew, stamp_key, time_to_seconds


class DynaPlanNode(DechoiNode):
    PARAMS = (
        ParamSpec("margin_m", 0.3, "obstacle inflation of the map for planning (m)", low=0.0, high=2.0),
        ParamSpec("pace_m_s", 0.5, "the agent's pace along the plan while carrying (m/s)", low=0.05, high=2.0),
        ParamSpec("agent_radius_m", 0.25, "the agent's contact disc (m)", low=0.05, high=2.0),
        ParamSpec("counterpart_radius_m", 0.25, "each counterpart's contact disc (m)", low=0.05, high=2.0),
        ParamSpec("pickup_s", 2.2, "the plan holds the agent's start this long: the person walks to the object "
                  "and lifts it (planning.timing.PICKUP_S)", low=0.0, high=30.0),
        ParamSpec("max_clock_skew_s", MAX_CLOCK_SKEW_S, "with clock_progress: refuse a goal or prediction stamped "
                  "further than this from the node's clock (s; 0: no check)", low=0.0, high=1e9),
        ParamSpec("commit_s", 3.0, "a re-plan keeps the plan this long and decides from there: the motion "
                  "generators cannot change the motion sooner (0: decide from now)", low=0.0, high=10.0),
        ParamSpec("rate_hz", 5.0, "progress checks per second when no prediction arrives", low=0.5, high=100.0),
        ParamSpec("clock_progress", True, "advance the agent on the node's clock between predictions; false: "
                  "only at prediction stamps (deterministic replays of a recorded scenario)"),
        ParamSpec("risk_map_period_s", 1.0, "least time between two risk_map messages (s)", low=0.0, high=60.0),
        ParamSpec("frame_id", "map", "frame of outputs when the goal names none"),
    )

    NAME, WORKER = "dynaplan", False

    def setup(self) -> None:  # configure (base: DechoiNode)
        self.plan_pub = self.advertise(Path, "plan")
        self.risk_pub = self.advertise(OccupancyGrid, "risk_map")
        self.event_pub = self.advertise(String, "replan_events")
        self.subscribe(OccupancyGrid, "map", self._on_map)
        self.subscribe(PoseStamped, "goal", self._on_goal)
        self.subscribe(PoseStamped, "agent_pose", self._on_agent_pose)
        self.subscribe(MultiDOFJointTrajectory, "predicted_obstacles", self._on_predictions)
        self.grid = None
        self.grid_msg: OccupancyGrid | None = None
        self.online = None
        self.header: Header | None = None
        self.agent_xy: np.ndarray | None = None
        self.agent_fresh = False
        self.predictions = None  # (ids, means, covs, current)
        self._risk_t = -1e9
        self._reached_sent = False
        self.create_timer(1.0 / self.params.rate_hz, self._tick)

    # ---------------------------------------------------------------- inputs
    def _on_map(self, msg: OccupancyGrid) -> None:
        from dechoi_ros.planning.grid import inflate

        if msg.info.width == 0 or msg.info.height == 0:
            raise MessageError("map has zero size")
        self.grid = inflate(occupancy_grid_to_scene_grid(msg), self.params.margin_m)
        self.grid_msg = msg
        self.health.set("map", f"{msg.info.width}x{msg.info.height} @ {msg.info.resolution:.3f} m")

    def _on_agent_pose(self, msg: PoseStamped) -> None:
        position, _ = pose_to_position_rotation(msg.pose)
        self.agent_xy, self.agent_fresh = position[:2], True

    def _on_goal(self, msg: PoseStamped) -> None:
        from dechoi_ros.planning.dynaplan import DynaPlanConfig
        from dechoi_ros.planning.online import OnlineDynaPlan
        from dechoi_ros.planning.timing import pickup_steps_for, step_seconds_for  # torch-free

        position, _ = pose_to_position_rotation(msg.pose)
        p, goal_t = self.params, time_to_seconds(msg.header.stamp)
        if p.clock_progress:  # first: a bag's goal is refused for its clock, whatever else has arrived yet
            check_clock_skew(goal_t, self._now(), p.max_clock_skew_s, "goal")  # (the agent walks on this clock)
        if self.grid is None:
            raise DechoiError("no map received yet: publish one on 'map' (transient local) before the goal")
        if self.agent_xy is None:
            raise DechoiError("no agent_pose received yet: publish where the agent is before the goal")
        self.health.count("requests")
        t0 = time.perf_counter()
        step_s = step_seconds_for(self.grid.resolution, p.pace_m_s)
        cfg = DynaPlanConfig(agent_radius_m=p.agent_radius_m, pickup_steps=pickup_steps_for(step_s, p.pickup_s))
        online = OnlineDynaPlan(self.grid, position[:2], cfg, step_seconds=step_s,
                                default_radius_m=p.counterpart_radius_m,
                                commit_steps=pickup_steps_for(step_s, p.commit_s))
        start_t = goal_t if goal_t > 0 else self._now()  # a replayed goal starts at its own stamp
        if self.predictions is not None:
            ids, means, covs, current = self.predictions
            online.update(start_t, ids, means, covs, current)
        update = online.start(self.agent_xy, start_t)
        self.online, self.agent_fresh, self._reached_sent = online, False, False
        self.header = Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id or p.frame_id)
        self._publish(update)
        self.health.served(time.perf_counter() - t0)

    def _on_predictions(self, msg: MultiDOFJointTrajectory) -> None:
        from dechoi_ros.planning.prediction import observed_positions  # numpy only

        t_in = time.perf_counter()
        ids, means, covs = multidof_to_predictions(msg)
        stamp = time_to_seconds(msg.header.stamp)
        if self.params.clock_progress:
            check_clock_skew(stamp, self._now(), self.params.max_clock_skew_s, "predicted_obstacles")
        observed = stamp - 0.4 if stamp > 0.4 else self._now()  # header = the first predicted step
        if len(ids) and means.shape[1] != 12:
            raise MessageError(f"predicted_obstacles has {means.shape[1]} points, the planner takes 12")
        self.predictions = (list(ids), means, covs, observed_positions(means))
        self._advance(t_in, observed)

    # ------------------------------------------------------------------ work
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _tick(self) -> None:
        if not self.params.clock_progress:
            return
        try:
            self._advance(time.perf_counter(), self._now())
        except DechoiError as err:
            self.health.reject("progress", str(err))

    def _advance(self, t_in: float, time_s: float) -> None:
        if self.online is None:
            return
        if self.online.reached:
            if not self._reached_sent:
                self._reached_sent = True
                self._event({"kind": "reached", "step": self.online.reached_step, "reason": "goal reached"})
            return
        ids, means, covs, current = self.predictions if self.predictions is not None else \
            ([], np.zeros((0, 12, 2)), None, np.zeros((0, 2)))
        agent = self.agent_xy if self.agent_fresh else None
        self.agent_fresh = False
        time_s = max(time_s, self.online.start_time)
        update = self.online.update(time_s, ids, means, covs, current, agent_xy=agent)
        if update is not None:
            self._publish(update, t_in)
        elif len(ids):
            self._publish_risk()

    def _publish(self, update, t_in: float | None = None) -> None:
        online = self.online
        path = array_to_path(update.points, self.header.frame_id, online.time_of_step(update.step),
                             dt=online.step_seconds)
        path.header.stamp = self.header.stamp
        self.plan_pub.publish(path)
        latency = update.latency_ms if t_in is None else (time.perf_counter() - t_in) * 1e3
        self._event({"kind": update.kind, "step": update.step, "time_s": round(update.time_s, 4),
                     "wait_steps": update.wait_steps, "wait_s": round(update.wait_steps * online.step_seconds, 3),
                     "reason": update.reason, "counterpart": update.counterpart,
                     "predicted_collision": bool(update.predicted_collision), "latency_ms": round(latency, 2),
                     "plan_cells": int(len(update.cells))})
        if update.kind != "plan":
            self.health.count(f"events/{update.kind}")
            self.health.set("last_replan_ms", f"{latency:.2f}")
        self._publish_risk(force=True)

    def _event(self, fields: dict) -> None:
        key = stamp_key(self.header)
        self.event_pub.publish(String(data=json.dumps({"goal_stamp": list(key), **fields})))

    def _publish_risk(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.predictions is None or self.grid_msg is None or self.online is None:
            return
        if not force and now - self._risk_t < self.params.risk_map_period_s:
            return
        self._risk_t = now
        ids, means, covs, current = self.predictions
        risk = self.online.risk_map(current, means, covs) if len(ids) else np.zeros(self.grid.shape)
        header = Header(stamp=self.header.stamp, frame_id=self.header.frame_id)
        self.risk_pub.publish(risk_to_occupancy_grid(risk, self.grid_msg.info, header))


def main(args=None) -> None:
    node_main(DynaPlanNode, args)


if __name__ == "__main__":
    main()
