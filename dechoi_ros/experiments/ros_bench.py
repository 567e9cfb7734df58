"""``dechoi bench ros``: speed and memory of the live graph, measured through its topics.

The benchmark starts the graph itself (``dechoi launch --mode process|children`` as a child
process group, on its own ROS_DOMAIN_ID with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and talks
to it from a client node in this process, exactly as a user's node would:

1. goal -> first joint_trajectory: ``--requests`` seeded goals 0.5-2.0 m from the object
   centroid (largebox at (1.2, 0, 0), the person at the origin facing it), the shipped
   defaults of config/dechoi.yaml, one request at a time (the next goal only after the
   answer); median and p95 against the 1.0 s target. The library alone
   (:func:`~dechoi_ros.synthesis.staged.generate_paths` + ``generate_actions`` in this
   process, on the same requests, before any graph runs) is the reference.
2. the first request after start: process start -> every node discovered, -> the graph
   ready (the generators warm up before they advertise, so "every topic matched" means
   warmed up), and the latency of the first request.
3. re-plan: a procedural scene's map, an agent_pose and a goal to dynaplan; then a
   predicted_obstacles message of a counterpart that crosses the current plan about 1-2 s
   ahead of the agent; publish -> the updated ``plan`` (and the node's own ``latency_ms``
   of the replan_events JSON); the goal is re-sent (after an empty prediction) between
   repetitions. Target: median <= 50 ms. dynaplan runs on message stamps (``clock_progress: false``,
   :func:`stamped_replan_config`), so a crossing that waits in a busy node's queue is still read at its
   own time; everything else is the parameter file as given.
4. obstacle_predictor: PoseArrays of 5 / 20 / 50 walking counterparts on obstacle_poses at
   10 Hz; publish -> predicted_obstacles carrying that stamp. Social-STGCNN (the default)
   in the live graph; the constant-velocity predictor in a standalone obstacle_predictor
   process (``-p predictor:=cv``: the parameter is read-only), started after the graphs.
5. memory: VmRSS (and PSS, which counts pages shared between processes once) of the
   launcher and all its descendants, after warm-up, after the requests and at the end.
6. both launch modes, one after the other, each on a fresh graph.

Writes ``ros_bench.md`` and ``ros_bench.json`` into ``--out`` (docs/results by default);
progress on stderr. The graph is stopped (SIGINT, then SIGKILL of its process group after a
grace period) at the end, on Ctrl-C, on SIGTERM and on error.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.experiments.machine import machine_info
from dechoi_ros.ros_tools.bench_client import FRAME, BenchClient, client_on
from dechoi_ros.ros_tools.graph import MODES, GraphProcess, graph_env, launch_argv, log
from dechoi_ros.settings import REPO_DIR

INSTRUCTION = "Lift the box, move the box, and put down the box."
OBJECT = "largebox"
OBJECT_POSITION = (1.2, 0.0, 0.0)
GOAL_RANGE_M = (0.5, 2.0)
TARGET_REQUEST_S = 1.0
#: issue 21: the graph's goal -> first joint_trajectory at most this times the library's time for the same requests
TARGET_GRAPH_RATIO = 1.15
TARGET_REPLAN_MS = 50.0
COUNTERPARTS = (5, 20, 50)
PREDICTOR_RATE_HZ = 10.0
PREDICTOR_WARMUP_MSGS = 5  # the first PoseArrays of each size are not counted (tracks and torch warm up)
PRED_STEP_S = 0.4
PRED_LEN = 12
CROSSING_SPEED = 0.8  # m/s of the counterpart that crosses the plan
#: nodes and the topics each must have matched before the graph counts as ready
GRAPH_NODES = ("obstacle_predictor", "dynaplan", "trajectory_generator", "action_generator")


def summary(values: Sequence[float]) -> dict[str, float | int | None]:
    """n, median, p95, min, max of ``values`` (None where there are none)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return {"n": 0, "median": None, "p95": None, "min": None, "max": None}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "min": float(v.min()), "max": float(v.max())}


# ---------------------------------------------------------------- the graph's configuration
def stamped_replan_config(config: Path | None, out_dir: Path) -> Path:
    """``config`` with dynaplan's ``clock_progress: false``, written into ``out_dir``.

    Why: with the clock, dynaplan walks the agent along its plan between messages, so a crossing 1.2-2.4 s
    ahead that waits longer than that in a busy node's queue is already behind the agent when it is read,
    and the node rightly does not re-plan: the event would measure the queue, then miss. On message stamps
    the crossing is read at the time it was sent; the decision and its cost are the same.
    """
    import yaml

    from dechoi_ros.nodes.launcher import default_config

    path = Path(config) if config is not None else default_config()
    doc = yaml.safe_load(path.read_text()) or {}
    doc.setdefault("/dechoi/dynaplan", {}).setdefault("ros__parameters", {})["clock_progress"] = False
    out = Path(out_dir) / "bench_params.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def predictor_argv(config: Path | None, predictor: str) -> list[str]:
    argv = [sys.executable, "-m", "dechoi_ros.nodes.obstacle_predictor", "--ros-args"]
    if config is not None:
        argv += ["--params-file", str(config)]
    return argv + ["-p", f"predictor:={predictor}"]


# ---------------------------------------------------------------- requests and scenes
@dataclass
class Goal:
    centroid_xy: np.ndarray  # where the object's centroid should end (world xy)
    origin: np.ndarray  # the mesh origin's goal position (object_goal), z = 0: on the floor
    distance_m: float


def request_goals(n: int, seed: int) -> list[Goal]:
    """``n`` seeded goals 0.5-2.0 m (uniform) from the object centroid, any direction."""
    from dechoi_ros.objects.catalog import resolve_object

    offset = np.asarray(resolve_object(OBJECT).vertices, float).mean(axis=0)
    centroid = np.asarray(OBJECT_POSITION, float)[:2] + offset[:2]
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r, a = rng.uniform(*GOAL_RANGE_M), rng.uniform(-math.pi, math.pi)
        xy = centroid + r * np.array([math.cos(a), math.sin(a)])
        out.append(Goal(xy, np.array([xy[0] - offset[0], xy[1] - offset[1], 0.0]), float(r)))
    return out


def library_requests(goals: Sequence[Goal]):
    """The SynthesisRequests the generator nodes build from these goals under the shipped defaults."""
    from dechoi_ros.nodes.conditions import Pose, Snapshot, build_request
    from dechoi_ros.nodes.generator_inputs import GENERATOR_PARAMS
    from dechoi_ros.objects.catalog import resolve_object

    offset = np.asarray(resolve_object(OBJECT).vertices, float).mean(axis=0)
    options = {s.name: s.default for s in GENERATOR_PARAMS}
    snap = Snapshot(INSTRUCTION, OBJECT, Pose(np.asarray(OBJECT_POSITION, float), np.eye(3), FRAME), None, None)
    return [build_request(snap, g.origin, np.eye(3), FRAME, offset, options) for g in goals]


@dataclass
class Scene:
    grid: Any  # the SceneGrid the map message carries
    start: np.ndarray
    goal: np.ndarray
    seed: int
    size_xy: tuple[float, float]
    furniture: int


def replan_scene(seed: int, margin_m: float = 0.3, min_distance_m: float = 3.0) -> Scene:
    """A seeded procedural room, its grid, and an agent start and goal >= ``min_distance_m`` apart on free cells."""
    from dechoi_ros.planning.grid import inflate, largest_free_component, project_scene
    from dechoi_ros.planning.scene import procedural_scene

    scene = procedural_scene(seed)
    grid = project_scene(scene.scene)
    free = largest_free_component(inflate(grid, margin_m + 0.1))  # a little more than the node inflates
    cells = np.argwhere(free)
    if len(cells) < 2:
        raise DechoiError(f"scene seed {seed} has no free space")
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        a, b = cells[rng.integers(len(cells), size=2)]
        pa, pb = grid.cell_to_world(a), grid.cell_to_world(b)
        if np.linalg.norm(pa - pb) >= min_distance_m:
            return Scene(grid, pa, pb, seed, tuple(scene.size_xy), len(scene.furniture))
    raise DechoiError(f"scene seed {seed} has no two free cells {min_distance_m} m apart")


def crossing_predictions(plan_xy: np.ndarray, plan_t: np.ndarray, now_s: float, rng) -> tuple[np.ndarray, float]:
    """Means (1, 12, 2) of a counterpart that walks across the plan where the agent is 1.2-2.4 s from now."""
    ahead = rng.uniform(1.2, 2.4)
    i = int(np.clip(np.argmin(np.abs(plan_t - (now_s + ahead))), 1, len(plan_xy) - 2))
    j0, j1 = max(0, i - 3), min(len(plan_xy) - 1, i + 3)
    d = plan_xy[j1] - plan_xy[j0]
    if np.linalg.norm(d) < 1e-9:
        d = np.array([1.0, 0.0])
    d = d / np.linalg.norm(d)
    n = np.array([-d[1], d[0]]) * (1 if rng.random() < 0.5 else -1)
    dt = max(0.4, float(plan_t[i] - now_s))
    current = plan_xy[i] - n * CROSSING_SPEED * dt
    steps = PRED_STEP_S * np.arange(1, PRED_LEN + 1)
    means = current[None] + n[None] * CROSSING_SPEED * steps[:, None]
    return means[None], dt


# ---------------------------------------------------------------- measurements
def send_conditions(client: BenchClient) -> None:
    from std_msgs.msg import String

    client.pubs["object_name"].publish(String(data=OBJECT))
    client.pubs["instruction"].publish(String(data=INSTRUCTION))
    client.pubs["object_pose"].publish(client.pose(OBJECT_POSITION))
    time.sleep(0.3)  # conditions before the first goal (reliable; separate topics, so no order guarantee)


def one_request(client: BenchClient, goal: Goal, graph: GraphProcess, timeout_s: float) -> dict[str, float | None]:
    """Publish one object_goal; seconds to the first joint_trajectory and to the object_path with its stamp."""
    from msg_adapters.stamps import stamp_key

    msg = client.pose(goal.origin)
    key = stamp_key(msg.header)
    t0 = time.perf_counter()
    client.pubs["object_goal"].publish(msg)
    deadline = time.monotonic() + timeout_s
    ok = False
    while not ok and time.monotonic() < deadline:
        ok = client.wait(lambda: key in client.inbox.joint, min(1.0, max(0.01, deadline - time.monotonic())))
        graph.check()
    box = client.inbox
    with box.cv:
        joint, path = box.joint.get(key), box.object_path.get(key)
    return {"joint_trajectory_s": None if joint is None else joint - t0,
            "object_path_s": None if path is None else path - t0, "goal_distance_m": goal.distance_m}


def run_requests(client: BenchClient, goals: Sequence[Goal], graph: GraphProcess, timeout_s: float,
                 label: str) -> list[dict]:
    from tqdm import tqdm

    out = []
    bar = tqdm(goals, desc=f"{label}: requests", file=sys.stderr, unit="req", leave=False)
    for goal in bar:
        r = one_request(client, goal, graph, timeout_s)
        out.append(r)
        if r["joint_trajectory_s"] is not None:
            bar.set_postfix_str(f"last {r['joint_trajectory_s']:.2f} s")
        else:
            log(f"{label}: no answer within {timeout_s:.0f} s (goal {goal.origin[:2].round(2).tolist()})")
    bar.close()
    return out


def request_stats(rows: Sequence[dict]) -> dict[str, Any]:
    lat = [r["joint_trajectory_s"] for r in rows]
    stats = summary(lat)
    return {"latencies_s": lat, "object_path_s": [r["object_path_s"] for r in rows],
            "goal_distance_m": [r["goal_distance_m"] for r in rows],
            "joint_trajectory": stats, "object_path": summary([r["object_path_s"] for r in rows]),
            "failures": sum(x is None for x in lat), "target_median_s": TARGET_REQUEST_S,
            "met": stats["median"] is not None and stats["median"] <= TARGET_REQUEST_S
            and not any(x is None for x in lat)}


def library_reference(goals: Sequence[Goal]) -> dict[str, Any]:
    """generate_paths + generate_actions in this process on the requests the nodes build from ``goals``."""
    import torch
    from tqdm import tqdm

    from dechoi_ros.nodes.models import shared_pipeline, text_features
    from dechoi_ros.synthesis.staged import generate_actions, generate_paths

    t0 = time.perf_counter()
    pipeline = shared_pipeline()
    requests = library_requests(goals)
    warm = requests[0]
    generate_actions(warm, generate_paths(warm, pipeline), pipeline)
    load_s = time.perf_counter() - t0
    total, paths_s, meta = [], [], {}
    for req in tqdm(requests, desc="library: requests", file=sys.stderr, unit="req", leave=False):
        t0 = time.perf_counter()
        feats = text_features(pipeline, req.instruction)
        plan = generate_paths(req, pipeline, text_features=feats)
        t1 = time.perf_counter()
        generate_actions(req, plan, pipeline, text_features=feats)
        total.append(time.perf_counter() - t0)
        paths_s.append(t1 - t0)
        meta = plan.metadata
    return {"latencies_s": total, "paths_s": paths_s, "total": summary(total), "paths": summary(paths_s),
            "load_and_warmup_s": load_s, "torch_threads": torch.get_num_threads(),
            "sampler": meta.get("sampler"), "steps": meta.get("steps"), "guidance": meta.get("guidance") is not None}


def measure_replan(client: BenchClient, graph: GraphProcess, reps: int, seed: int, label: str,
                   timeout_s: float = 5.0) -> dict[str, Any]:
    """Crossing predictions -> the updated plan, ``reps`` times (one goal each).

    ``timeout_s`` bounds each wait (the goal's plan, then the answer to the crossing). An event with no
    answer in time is a miss; its row says what did come back after it (event kinds, plans), so a report
    tells a slow node from one that decided not to re-plan.
    """
    from tqdm import tqdm

    from msg_adapters.multidof import predictions_to_multidof
    from msg_adapters.occupancy_grid import scene_grid_to_occupancy_grid
    from msg_adapters.stamps import stamp_key, time_to_ns

    scene = replan_scene(seed)
    client.pubs["map"].publish(scene_grid_to_occupancy_grid(scene.grid, FRAME, client.now().to_msg()))
    rng = np.random.default_rng(seed)
    empty = lambda: predictions_to_multidof(np.zeros((0, PRED_LEN, 2)), None, [], PRED_STEP_S, FRAME,  # noqa: E731
                                            client.now().to_msg())
    box = client.inbox
    rows, misses = [], 0
    time.sleep(0.3)
    bar = tqdm(range(reps), desc=f"{label}: re-plans", file=sys.stderr, unit="ev", leave=False)
    for i in bar:
        graph.check()
        # reset: no counterparts, the agent at the start, a fresh goal (a new episode)
        client.pubs["predicted_obstacles"].publish(empty())
        for _ in range(3):
            client.pubs["agent_pose"].publish(client.pose(scene.start))
            time.sleep(0.05)
        time.sleep(0.15)
        plan = None
        for attempt in range(3):
            goal = client.pose(scene.goal)
            key = stamp_key(goal.header)
            client.pubs["goal"].publish(goal)
            ok = client.wait(lambda: any(k == key for _, k, _ in box.plans), timeout_s)
            if ok:
                with box.cv:
                    plan = next(m for _, k, m in box.plans if k == key)
                break
            client.pubs["agent_pose"].publish(client.pose(scene.start))
            time.sleep(0.3)
        if plan is None:
            raise DechoiError(f"dynaplan sent no plan for a goal within {timeout_s:g} s (3 tries); log "
                              f"({graph.log_path}):\n"
                              f"{graph.log_tail()}")
        xy = np.array([[p.pose.position.x, p.pose.position.y] for p in plan.poses])
        t_pose = np.array([time_to_ns(p.header.stamp) * 1e-9 for p in plan.poses])
        now = client.now()
        means, ahead = crossing_predictions(xy, t_pose, now.nanoseconds * 1e-9, rng)
        covs = np.zeros((1, PRED_LEN, 2, 2))
        covs[..., 0, 0] = covs[..., 1, 1] = 0.01 * (1 + np.arange(PRED_LEN))
        msg = predictions_to_multidof(means, covs, [1000 + i], PRED_STEP_S, FRAME, now.to_msg())
        with box.cv:
            n_plans, n_events = len(box.plans), len(box.events)
        t0 = time.perf_counter()
        client.pubs["predicted_obstacles"].publish(msg)

        def answered():
            plan_t = next((t for t, k, _ in box.plans[n_plans:] if k == key and t >= t0), None)
            ev = next((e for t, e in box.events[n_events:] if tuple(e.get("goal_stamp", ())) == key
                       and e.get("kind") not in ("plan", "reached") and t >= t0), None)
            return (plan_t, ev) if plan_t is not None and ev is not None else None

        got = client.wait(answered, timeout_s)
        if not got:
            misses += 1
            with box.cv:
                seen = {"events": [{k: e.get(k) for k in ("kind", "goal_stamp", "latency_ms", "reason")}
                                   for t, e in box.events[n_events:] if t >= t0],
                        "plans_for_goal": sum(1 for t, k, _ in box.plans[n_plans:] if k == key and t >= t0)}
            rows.append({"plan_ms": None, "node_latency_ms": None, "kind": None, "crossing_ahead_s": ahead,
                         "miss": seen})
            log(f"{label}: re-plan event {i + 1}: no answer within {timeout_s:g} s (crossing {ahead:.2f} s "
                f"ahead; after it: {len(seen['events'])} event(s) {[e['kind'] for e in seen['events']]}, "
                f"{seen['plans_for_goal']} plan(s) of this goal)")
            continue
        plan_t, ev = got
        rows.append({"plan_ms": (plan_t - t0) * 1e3, "node_latency_ms": ev.get("latency_ms"), "kind": ev.get("kind"),
                     "crossing_ahead_s": ahead, "counterpart": ev.get("counterpart")})
        bar.set_postfix_str(f"{ev.get('kind')} {rows[-1]['plan_ms']:.1f} ms")
        time.sleep(0.1)
    bar.close()
    client.pubs["predicted_obstacles"].publish(empty())
    lat = [r["plan_ms"] for r in rows]
    stats = summary(lat)
    kinds: dict[str, int] = {}
    for r in rows:
        if r["kind"]:
            kinds[r["kind"]] = kinds.get(r["kind"], 0) + 1
    overhead = [r["plan_ms"] - r["node_latency_ms"] for r in rows
                if r["plan_ms"] is not None and r["node_latency_ms"] is not None]
    result = {"events": rows, "plan_ms": stats, "node_latency_ms": summary([r["node_latency_ms"] for r in rows]),
              "first_plan_ms": rows[0]["plan_ms"] if rows else None, "topic_overhead_ms": summary(overhead),
              "kinds": kinds, "misses": misses, "target_median_ms": TARGET_REPLAN_MS,
              "met": stats["median"] is not None and stats["median"] <= TARGET_REPLAN_MS,
              "scene": {"seed": scene.seed, "size_m": [round(float(s), 2) for s in scene.size_xy],
                        "furniture": scene.furniture, "grid": list(scene.grid.shape),
                        "resolution_m": scene.grid.resolution, "start": scene.start.round(3).tolist(),
                        "goal": scene.goal.round(3).tolist()}}
    if misses:  # the graph's own words on what it did instead (its log is a temporary file)
        result["graph_log_tail"] = graph.log_tail(40)
    return result


def counterparts(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (n, 2) 2 m apart on a grid, and walking velocities (n, 2) of 0.5-1.3 m/s."""
    rng = np.random.default_rng(seed + n)
    side = int(math.ceil(math.sqrt(n)))
    grid = np.array([(2.0 * (k % side), 2.0 * (k // side)) for k in range(n)], float)
    angle, speed = rng.uniform(-math.pi, math.pi, n), rng.uniform(0.5, 1.3, n)
    return grid, np.stack([speed * np.cos(angle), speed * np.sin(angle)], axis=1)


def measure_predictor(client: BenchClient, graph: GraphProcess, sizes: Sequence[int], seconds: float, seed: int,
                      label: str) -> dict[str, Any]:
    """PoseArrays at 10 Hz -> predicted_obstacles with the same stamp (or that stamp + 0.4 s), per size."""
    from tqdm import tqdm

    from msg_adapters.poses import array_to_pose_array
    from msg_adapters.stamps import stamp_key

    box = client.inbox
    out: dict[str, Any] = {}
    offset_ns = int(PRED_STEP_S * 1e9)
    for n in sizes:
        graph.check()
        start, vel = counterparts(n, seed)
        count = max(PREDICTOR_WARMUP_MSGS + 2, int(round(seconds * PREDICTOR_RATE_HZ)))
        sent: dict[tuple[int, int], tuple[int, float]] = {}
        with box.cv:
            box.predictions.clear()
            box.record_predictions = True
        t_next = time.perf_counter()
        for k in tqdm(range(count), desc=f"{label}: {n} counterparts", file=sys.stderr, unit="msg", leave=False):
            msg = array_to_pose_array(start + vel * (k / PREDICTOR_RATE_HZ), FRAME, client.now().to_msg())
            sent[stamp_key(msg.header)] = (k, time.perf_counter())
            client.pubs["obstacle_poses"].publish(msg)
            t_next += 1.0 / PREDICTOR_RATE_HZ
            time.sleep(max(0.0, t_next - time.perf_counter()))
        client.wait(lambda: False, 1.5)  # the tail
        with box.cv:
            box.record_predictions = False
            arrivals = list(box.predictions)
        lat, ks, offsets, matched = [], [], set(), 0
        for t, key, k_joints in arrivals:
            hit = sent.get(key)
            off = 0.0
            if hit is None:  # stamped with the time of the first predicted step (the adapter's contract)
                ns = key[0] * 1_000_000_000 + key[1] - offset_ns
                hit, off = sent.get(divmod(ns, 1_000_000_000)), PRED_STEP_S
            if hit is None:
                continue
            matched += 1
            offsets.add(off)
            if hit[0] >= PREDICTOR_WARMUP_MSGS:
                lat.append((t - hit[1]) * 1e3)
                ks.append(k_joints)
        counted = count - PREDICTOR_WARMUP_MSGS
        out[str(n)] = {"counterparts": n, "sent": count, "counted": counted, "answered": len(lat),
                       "matched_all": matched, "latencies_ms": lat, "latency_ms": summary(lat),
                       "counterparts_in_answers": sorted(set(ks)), "stamp_offsets_s": sorted(offsets)}
        s = out[str(n)]["latency_ms"]
        log(f"{label}: {n} counterparts: {len(lat)}/{counted} answered, median "
            f"{_fmt(s['median'], 1)} ms, p95 {_fmt(s['p95'], 1)} ms")
        time.sleep(1.6)  # tracks expire (max_missing_s 1.2) before the next size
    return out


# ---------------------------------------------------------------- one mode, one run
def run_mode(mode: str, args, goals: Sequence[Goal], domain_id: int, log_dir: Path) -> dict[str, Any]:
    log(f"{mode}: starting the graph (dechoi launch --mode {mode}, ROS_DOMAIN_ID={domain_id})")
    graph = GraphProcess(f"launch_{mode}", launch_argv(mode, args.graph_config), graph_env(domain_id), log_dir)
    result: dict[str, Any] = {"mode": mode}
    try:
        with client_on(domain_id) as client:
            discovered_s, ready_s = client.wait_for_graph(graph, GRAPH_NODES, args.ready_timeout)
            result["memory"] = {"after_warmup": graph.memory()}
            log(f"{mode}: nodes discovered after {discovered_s:.1f} s, graph ready after {ready_s:.1f} s, "
                f"RSS {result['memory']['after_warmup']['rss_mib']:.0f} MiB")
            send_conditions(client)
            first = one_request(client, goals[0], graph, args.timeout)
            first_s = first["joint_trajectory_s"]
            answer_from_start = None if first_s is None else time.perf_counter() - graph.t_start
            result["startup"] = {"discovered_s": discovered_s, "ready_s": ready_s, "first_request_s": first_s,
                                 "first_object_path_s": first["object_path_s"],
                                 "first_answer_from_start_s": answer_from_start}
            log(f"{mode}: first request {_fmt(first_s, 3)} s")
            rows = run_requests(client, goals[1:], graph, args.timeout, mode)
            result["requests"] = request_stats(rows)
            s = result["requests"]["joint_trajectory"]
            log(f"{mode}: goal -> joint_trajectory median {_fmt(s['median'], 3)} s, p95 {_fmt(s['p95'], 3)} s "
                f"({result['requests']['failures']} without answer)")
            time.sleep(4.5)  # the last motion's joint_states stream ends (4 s) before memory is read
            result["memory"]["after_requests"] = graph.memory()
            if not args.skip_predictor:
                result["predictor"] = {"social-stgcnn": measure_predictor(
                    client, graph, args.counterparts, args.predictor_seconds, args.seed, f"{mode}: social-stgcnn")}
            if not args.skip_replan:
                result["replan"] = measure_replan(client, graph, args.replans, args.seed, mode,
                                                  args.replan_timeout)
                r = result["replan"]
                log(f"{mode}: re-plan median {_fmt(r['plan_ms']['median'], 1)} ms, p95 "
                    f"{_fmt(r['plan_ms']['p95'], 1)} ms (node {_fmt(r['node_latency_ms']['median'], 1)} ms), "
                    f"{r['misses']} misses")
            result["memory"]["end"] = graph.memory()
    finally:
        code = graph.stop()
        result["graph_exit_code"] = code
        log(f"{mode}: graph stopped (exit code {code})")
    return result


def run_replan_alone(args, domain_id: int, log_dir: Path) -> dict[str, Any]:
    """The re-plan measurement on a dynaplan node alone: the decision without generators sharing the CPU
    (in the whole graph a goal also starts a long sequence in the generators)."""
    log(f"dynaplan alone: starting a standalone dynaplan node (ROS_DOMAIN_ID={domain_id})")
    argv = [sys.executable, "-m", "dechoi_ros.nodes.dynaplan", "--ros-args"]
    argv += ["--params-file", str(args.graph_config)]
    graph = GraphProcess("dynaplan_alone", argv, graph_env(domain_id), log_dir)
    try:
        with client_on(domain_id) as client:
            client.wait_for_graph(graph, ("dynaplan",), args.ready_timeout)
            return measure_replan(client, graph, args.replans, args.seed, "dynaplan alone", args.replan_timeout)
    finally:
        graph.stop()


def run_cv_predictor(args, domain_id: int, log_dir: Path) -> dict[str, Any]:
    log(f"cv: starting a standalone obstacle_predictor (predictor:=cv, ROS_DOMAIN_ID={domain_id})")
    graph = GraphProcess("obstacle_predictor_cv", predictor_argv(args.config, "cv"), graph_env(domain_id), log_dir)
    try:
        with client_on(domain_id) as client:
            _, ready_s = client.wait_for_graph(graph, ("obstacle_predictor",), args.ready_timeout)
            result = measure_predictor(client, graph, args.counterparts, args.predictor_seconds, args.seed, "cv")
            return {"ready_s": ready_s, "sizes": result, "memory": graph.memory()}
    finally:
        graph.stop()


# ---------------------------------------------------------------- report
def _fmt(x, digits: int = 2, unit: str = "") -> str:
    return "-" if x is None else f"{x:.{digits}f}{unit}"


def _rel(path: Path | None) -> str:
    if path is None:
        return "-"
    try:
        return str(Path(path).resolve().relative_to(REPO_DIR))
    except ValueError:
        return str(path)


def _target_cell(median, target, unit: str, digits: int, met: bool | None, failures: int = 0) -> str:
    if median is None:
        return "no data"
    verdict = "met" if median <= target else f"gap {median - target:.{digits}f} {unit}"
    extra = f", {failures} without answer" if failures else ""
    return f"{median:.{digits}f} {unit}: {verdict}{extra}"


def write_report(report: dict[str, Any], out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "ros_bench.json", out / "ros_bench.md"
    json_path.write_text(json.dumps(report, indent=1) + "\n")
    md_path.write_text(render_markdown(report, json_path.name) + "\n")
    return md_path, json_path


def render_markdown(r: dict[str, Any], json_name: str) -> str:
    m = r["machine"]
    modes = list(r["modes"])
    lib = r.get("library")
    load = ", ".join(f"{x:.2f}" for x in m["loadavg_start"])
    lines = [
        "# ROS 2 graph: speed and memory through the live topics",
        "",
        f"Command: `{r['command']}`",
        f"Date: {r['date']}. Commit: {m['commit'] or '-'}. Machine: {m['machine']}, `nproc` {m['nproc']} "
        f"({m['cpu'] or 'cpu unknown'}), {_fmt(m['memory_total_mib'] and m['memory_total_mib'] / 1024, 0)} GiB RAM, "
        f"load average at start {load}; torch threads per process: "
        + (f"torch's default ({m['torch_default_threads']} here)" if m.get("omp_num_threads") is None else
           f"OMP_NUM_THREADS={m['omp_num_threads']} (inherited by the graph)")
        + f"; rmw {m['rmw']}; ROS_DOMAIN_ID {r['domain_id']} with "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.",
        f"Requests: N = {r['requests']} per mode after the first one; seeded goals (seed {r['seed']}) "
        f"{GOAL_RANGE_M[0]}-{GOAL_RANGE_M[1]} m from the object centroid in any direction, {OBJECT} at "
        f"({', '.join(f'{v:g}' for v in OBJECT_POSITION)}), the person at the origin facing it, instruction "
        f"\"{INSTRUCTION}\"; parameters {r['config']} (the shipped defaults"
        + (f": sampler {lib['sampler']}-{lib['steps']}, guidance {'on' if lib['guidance'] else 'off'}" if lib and
           lib.get("sampler") else "") + "); one request at a time (the next goal after the answer).",
        f"Raw numbers: {json_name} beside this page.",
        "",
        "## Targets",
        "",
        "| target | " + " | ".join(modes) + " |",
        "|---|" + "---|" * len(modes),
    ]
    row = ["goal -> first joint_trajectory, median <= 1.0 s"]
    for mode in modes:
        q = r["modes"][mode].get("requests")
        row.append("-" if q is None else _target_cell(q["joint_trajectory"]["median"], TARGET_REQUEST_S, "s", 2,
                                                      q["met"], q["failures"]))
    lines.append("| " + " | ".join(row) + " |")
    row = ["re-plan event -> updated plan, median <= 50 ms"]
    for mode in modes:
        p = r["modes"][mode].get("replan")
        row.append("skipped" if p is None else _target_cell(p["plan_ms"]["median"], TARGET_REPLAN_MS, "ms", 1,
                                                            p["met"], p["misses"]))
    lines.append("| " + " | ".join(row) + " |")
    lib_median = (r.get("library") or {}).get("total", {}).get("median")
    if lib_median:
        row = [f"goal -> first joint_trajectory <= {TARGET_GRAPH_RATIO}x the library alone (same run), median"]
        for mode in modes:
            q = r["modes"][mode].get("requests")
            med = None if q is None else q["joint_trajectory"]["median"]
            ratio = None if med is None else med / lib_median
            verdict = "-" if ratio is None else "met" if ratio <= TARGET_GRAPH_RATIO else "missed"
            row.append("-" if ratio is None else f"{ratio:.2f}x ({med:.3f} / {lib_median:.3f} s): {verdict}")
        lines.append("| " + " | ".join(row) + " |")
    alone = r.get("replan_alone")
    if alone:
        lines.append("| re-plan, dynaplan node alone (no generators on the CPU), median <= 50 ms | "
                     + " | ".join([_target_cell(alone["plan_ms"]["median"], TARGET_REPLAN_MS, "ms", 1, alone["met"],
                                                alone["misses"])] * len(modes)) + " |")

    def mrow(label: str, get: Callable[[dict], Any], digits: int = 2) -> str:
        cells = []
        for mode in modes:
            try:
                cells.append(_fmt(get(r["modes"][mode]), digits))
            except (KeyError, TypeError):
                cells.append("-")
        return f"| {label} | " + " | ".join(cells) + " |"

    lines += [
        "",
        "## Launch modes side by side",
        "",
        "| measure | " + " | ".join(modes) + " |",
        "|---|" + "---|" * len(modes),
        mrow("start -> every node discovered (s)", lambda d: d["startup"]["discovered_s"], 1),
        mrow("start -> graph ready: warmed up, every topic matched (s)", lambda d: d["startup"]["ready_s"], 1),
        mrow("first request: goal -> joint_trajectory (s)", lambda d: d["startup"]["first_request_s"], 3),
        mrow("start -> first answer (s)", lambda d: d["startup"]["first_answer_from_start_s"], 1),
        mrow(f"goal -> joint_trajectory, median of {r['requests']} (s)",
             lambda d: d["requests"]["joint_trajectory"]["median"], 3),
        mrow("goal -> joint_trajectory, p95 (s)", lambda d: d["requests"]["joint_trajectory"]["p95"], 3),
        mrow("goal -> object_path (TG stage), median (s)", lambda d: d["requests"]["object_path"]["median"], 3),
        mrow("goal -> object_path, p95 (s)", lambda d: d["requests"]["object_path"]["p95"], 3),
        mrow("requests without answer", lambda d: d["requests"]["failures"], 0),
        mrow("processes", lambda d: d["memory"]["after_warmup"]["count"], 0),
        mrow("RSS after warm-up, sum (MiB)", lambda d: d["memory"]["after_warmup"]["rss_mib"], 0),
        mrow("PSS after warm-up, sum (MiB)", lambda d: d["memory"]["after_warmup"]["pss_mib"], 0),
        mrow("RSS after the requests (MiB)", lambda d: d["memory"]["after_requests"]["rss_mib"], 0),
        mrow("PSS after the requests (MiB)", lambda d: d["memory"]["after_requests"]["pss_mib"], 0),
        mrow("RSS at the end, after predictor and re-plan runs (MiB)", lambda d: d["memory"]["end"]["rss_mib"], 0),
        mrow("peak RSS (VmHWM), sum at the end (MiB)", lambda d: d["memory"]["end"]["hwm_mib"], 0),
    ]
    if lib:
        lines += [
            "",
            f"Library alone, same {lib['total']['n']} requests in the benchmark's process before any graph ran "
            f"(text features + `generate_paths` + `generate_actions`, as the two nodes call them): median "
            f"{_fmt(lib['total']['median'], 3)} s, p95 {_fmt(lib['total']['p95'], 3)} s; `generate_paths` alone "
            f"median {_fmt(lib['paths']['median'], 3)} s.",
        ]
        for mode in modes:
            q = r["modes"][mode].get("requests")
            if q and q["joint_trajectory"]["median"] is not None and lib["total"]["median"]:
                over = q["joint_trajectory"]["median"] - lib["total"]["median"]
                lines.append(f"- {mode}: graph median minus library median {over * 1e3:+.0f} ms (what the topics, "
                             f"the two nodes and the stage hand-over add; noise where it is negative).")
    lines += ["", "## Re-plan: predicted_obstacles crossing the plan -> updated plan", ""]
    rp = {f"{mode} graph": r["modes"][mode].get("replan") for mode in modes if r["modes"][mode].get("replan")}
    if r.get("replan_alone"):
        rp["dynaplan alone"] = r["replan_alone"]
    if rp:
        sc = next(iter(rp.values()))["scene"]
        lines += [
            f"Scene: procedural room seed {sc['seed']} ({sc['size_m'][0]} x {sc['size_m'][1]} m, {sc['furniture']} "
            f"furniture pieces), grid {sc['grid'][0]} x {sc['grid'][1]} at {sc['resolution_m']} m on `map`; agent "
            f"at ({sc['start'][0]:.2f}, {sc['start'][1]:.2f}) on `agent_pose`, goal "
            f"({sc['goal'][0]:.2f}, {sc['goal'][1]:.2f}) on `goal`. Each event: one counterpart predicted to walk "
            f"across the current plan at {CROSSING_SPEED} m/s where the agent will be 1.2-2.4 s later; measured "
            "from publishing predicted_obstacles to receiving `plan` (the node's own `latency_ms` of "
            "replan_events is its message-in to plan-out time). The goal is re-sent after an empty prediction "
            "before each event. dynaplan runs with `clock_progress: false` (the agent moves at message stamps "
            "only), so a crossing that waits in a busy node's queue is read at its own time, not after the "
            "agent has walked past it.",
            "",
            "| mode | events | plan median (ms) | p95 (ms) | first event (ms) | node latency_ms median | p95 | "
            "topics' share, median (ms) | decisions | no re-plan |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for mode, p in rp.items():
            kinds = ", ".join(f"{k} {v}" for k, v in sorted(p["kinds"].items())) or "-"
            lines.append(f"| {mode} | {p['plan_ms']['n']} | {_fmt(p['plan_ms']['median'], 1)} | "
                         f"{_fmt(p['plan_ms']['p95'], 1)} | {_fmt(p['first_plan_ms'], 1)} | "
                         f"{_fmt(p['node_latency_ms']['median'], 1)} | {_fmt(p['node_latency_ms']['p95'], 1)} | "
                         f"{_fmt(p['topic_overhead_ms']['median'], 1)} | {kinds} | {p['misses']} |")
        lines += ["", "The node's latency_ms is the planner's decision (DynaPlan's collision check and "
                  "detour-or-wait) inside the callback; the topics' share is the rest (publish, DDS, the "
                  "node's executor, the answer back)."]
    else:
        lines.append("Skipped (--skip-replan).")
    lines += ["", "## obstacle_predictor: PoseArray -> predicted_obstacles", ""]
    prow = []
    for mode in modes:
        for name, sizes in (r["modes"][mode].get("predictor") or {}).items():
            prow += [(name, f"{mode} graph", s) for s in sizes.values()]
    if r.get("predictor_cv"):
        prow += [("cv", "standalone node", s) for s in r["predictor_cv"]["sizes"].values()]
    if prow:
        lines += [
            f"PoseArrays of walking counterparts (0.5-1.3 m/s, 2 m apart) on `obstacle_poses` at "
            f"{PREDICTOR_RATE_HZ:.0f} Hz for {r['predictor_seconds']:g} s per size; latency from publishing to "
            f"receiving the predicted_obstacles message with that stamp; the first {PREDICTOR_WARMUP_MSGS} "
            "PoseArrays of each size are not counted. The node keeps only the newest waiting PoseArray "
            "(newest wins), so a PoseArray that arrives while a prediction runs may get no answer.",
            "",
            "| predictor | where | counterparts | answered / sent | median (ms) | p95 (ms) |",
            "|---|---|---|---|---|---|",
        ]
        for name, where, s in prow:
            lines.append(f"| {name} | {where} | {s['counterparts']} | {s['answered']} / {s['counted']} | "
                         f"{_fmt(s['latency_ms']['median'], 1)} | {_fmt(s['latency_ms']['p95'], 1)} |")
        offs = sorted({o for _, _, s in prow for o in s["stamp_offsets_s"]})
        if offs:
            lines.append("")
            lines.append("Answers carried the PoseArray's stamp" + (" + 0.4 s" if offs == [PRED_STEP_S] else
                                                                   "" if offs == [0.0] else " (+0 / +0.4 s mixed)")
                         + ".")
    else:
        lines.append("Skipped (--skip-predictor).")
    busy = m["loadavg_start"][0] > 0.5 * (m["affinity"] or 1)
    lines += [
        "",
        "## Notes",
        "",
        "- Every number is measured through the topics by a client node in the benchmark's process, on a graph "
        "the benchmark starts and stops itself (`dechoi launch --mode MODE`), one mode after the other.",
        "- Memory: VmRSS of the launcher and every descendant from /proc; RSS counts pages shared between the "
        "processes of `children` (torch, the Python runtime) once per process, PSS shares them out, so PSS is "
        "the fairer total. After warm-up = when the graph is ready (the generators warm up before they "
        "advertise).",
        "- While a motion plays, the action generator streams joint_states at 30 Hz (4 s); the next request "
        "starts right after the answer, so it competes with that stream, as in real use.",
        f"- Per-process memory, raw latencies and the re-plan events: {json_name}.",
    ]
    if busy:
        lines.append(f"- The load average at start ({load}) shows a shared, busy machine: the timings are "
                     "pessimistic and noisy; rerun on a quiet machine for the committed page.")
    return "\n".join(lines)


# ---------------------------------------------------------------- main
def build_parser(parser_class: type[argparse.ArgumentParser] = argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``dechoi bench ros``; the CLI hands its own parser class (one-line usage errors)."""
    from dechoi_ros.nodes.launcher import default_config

    p = parser_class(prog="dechoi bench ros", description=__doc__.split("\n\n")[0],
                     epilog="Writes OUT/ros_bench.md and OUT/ros_bench.json.")
    p.add_argument("--requests", type=int, default=20, help="timed requests per mode after the first (default 20)")
    p.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES), help="launch modes (default both)")
    p.add_argument("--out", default=str(REPO_DIR / "docs" / "results"), help="folder for ros_bench.md/.json")
    p.add_argument("--config", default=str(default_config()), help="parameter file of the graph")
    p.add_argument("--seed", type=int, default=0, help="seed of the goals, the scene and the counterparts")
    p.add_argument("--replans", type=int, default=20, help="re-plan events per mode (default 20)")
    p.add_argument("--counterparts", type=int, nargs="+", default=list(COUNTERPARTS),
                   help="counterpart counts of the predictor runs (default 5 20 50)")
    p.add_argument("--predictor-seconds", type=float, default=4.0, help="seconds of 10 Hz PoseArrays per size")
    p.add_argument("--skip-predictor", action="store_true", help="no obstacle_predictor runs")
    p.add_argument("--skip-cv", action="store_true", help="no standalone constant-velocity predictor run")
    p.add_argument("--skip-replan", action="store_true", help="no re-plan events")
    p.add_argument("--skip-library", action="store_true", help="no in-process library reference")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for one answer")
    p.add_argument("--replan-timeout", type=float, default=5.0,
                   help="seconds to wait for dynaplan's plan of a goal and for its answer to a crossing (default 5)")
    p.add_argument("--ready-timeout", type=float, default=300.0, help="seconds to wait for a graph to be ready")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of the benchmark's graphs (default: 40-99 from the process id)")
    return p


def main(argv: Sequence[str] | None = None,
         parser_class: type[argparse.ArgumentParser] = argparse.ArgumentParser) -> int:
    args = build_parser(parser_class).parse_args(argv)
    if args.requests < 1 or args.replans < 0 or args.predictor_seconds <= 0 or args.replan_timeout <= 0:
        raise DechoiError("--requests must be >= 1, --replans >= 0, --predictor-seconds > 0 and "
                          "--replan-timeout > 0")
    if any(n < 1 for n in args.counterparts):
        raise DechoiError("--counterparts must be positive")
    args.config = Path(args.config) if args.config else None
    if args.config is not None and not args.config.is_file():
        raise DechoiError(f"parameter file not found: {args.config}")
    domain = args.domain_id if args.domain_id is not None else 40 + os.getpid() % 60
    if not 0 <= domain <= 232:
        raise DechoiError(f"--domain-id must be in 0..232, got {domain}")
    modes = list(dict.fromkeys(args.modes))
    given = list(sys.argv[1:] if argv is None else argv)
    report: dict[str, Any] = {
        "command": " ".join(["dechoi bench ros", *given]),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine_info(), "domain_id": domain, "requests": args.requests, "seed": args.seed,
        "config": _rel(args.config), "predictor_seconds": args.predictor_seconds, "replans": args.replans,
        "counterparts": args.counterparts, "targets": {"request_median_s": TARGET_REQUEST_S,
                                                       "replan_median_ms": TARGET_REPLAN_MS},
        "library": None, "modes": {}, "predictor_cv": None,
    }
    goals = request_goals(args.requests + 1, args.seed)

    old_handlers = {}
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C and SIGTERM both end in KeyboardInterrupt, so every graph is stopped on the way out
        # (SIGINT explicitly too: a shell starts background jobs with SIGINT ignored).
        def on_signal(signum, frame):
            raise KeyboardInterrupt

        old_handlers = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    old_range = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # for this process's client contexts
    try:
        with tempfile.TemporaryDirectory(prefix="dechoi_bench_ros_") as tmp:
            log_dir = Path(tmp)
            args.graph_config = stamped_replan_config(args.config, log_dir)
            if not args.skip_library:
                log("library: loading the pipeline and timing the requests in this process")
                report["library"] = library_reference(goals[1:])
                s = report["library"]["total"]
                log(f"library: median {_fmt(s['median'], 3)} s, p95 {_fmt(s['p95'], 3)} s")
            for mode in modes:
                report["modes"][mode] = run_mode(mode, args, goals, domain, log_dir)
            if not args.skip_predictor and not args.skip_cv:
                report["predictor_cv"] = run_cv_predictor(args, domain, log_dir)
            if not args.skip_replan:
                report["replan_alone"] = run_replan_alone(args, domain, log_dir)
    finally:
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
        if old_range is None:
            os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        else:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = old_range
    md, js = write_report(report, Path(args.out))
    log(f"wrote {_rel(md)} and {_rel(js)}")
    print(json.dumps({"markdown": str(md), "json": str(js), "modes": {
        m: {"request_median_s": d.get("requests", {}).get("joint_trajectory", {}).get("median"),
            "replan_median_ms": (d.get("replan") or {}).get("plan_ms", {}).get("median")}
        for m, d in report["modes"].items()}}, indent=1))
    return 0
