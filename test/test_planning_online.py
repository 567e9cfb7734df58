"""OnlineDynaPlan: the re-planner of the dynaplan node, driven by time and outside predictions."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.dynaplan import EVENT_KINDS
from dechoi_ros.planning.grid import SceneGrid
from dechoi_ros.planning.online import ExternalPredictions, OnlineDynaPlan, PlanUpdate

DT = 0.05  # one 5 cm cell a step: 1 m/s
NONE = ([], np.zeros((0, 12, 2)), None, np.zeros((0, 2)))


def room(h=100, w=200, block=True):
    """A walled room, optionally with a table-sized block in the middle of the straight line."""
    occ = np.zeros((h, w), bool)
    occ[0] = occ[-1] = True
    occ[:, 0] = occ[:, -1] = True
    if block:
        occ[35:65, 90:110] = True
    return SceneGrid(occ)


def cv(positions, velocities, pred_len=12, step=0.4):
    """Constant-velocity predictions (K, pred_len, 2) of counterparts at ``positions`` (K, 2)."""
    pos = np.asarray(positions, float).reshape(-1, 2)
    vel = np.asarray(velocities, float).reshape(-1, 2)
    k = np.arange(1, pred_len + 1)[None, :, None]
    return pos[:, None] + vel[:, None] * step * k


def is_walk(cells, grid):
    cells = np.asarray(cells)
    steps = np.abs(np.diff(cells, axis=0)).max(axis=1) if len(cells) > 1 else np.zeros(0)
    return bool(np.all(steps <= 1) and not grid.occupied[cells[:, 0], cells[:, 1]].any())


def test_start_plans_around_static_obstacles():
    grid = room()
    planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT)
    first = planner.start((0.5, 2.5))
    assert isinstance(first, PlanUpdate) and first.kind == "plan" and first.kind in EVENT_KINDS
    assert tuple(first.cells[0]) == tuple(grid.world_to_cell((0.5, 2.5)))
    assert tuple(first.cells[-1]) == planner.goal
    assert is_walk(first.cells, grid)
    assert first.wait_steps == 0 and not first.predicted_collision and first.counterpart is None
    np.testing.assert_allclose(first.points, grid.cell_to_world(first.cells))
    assert planner.plan is first and planner.executed.tolist() == [list(first.cells[0])]
    assert "risk-free" in first.reason and first.latency_ms > 0
    assert isinstance(planner.predictor, ExternalPredictions)
    with pytest.raises(DechoiError, match="from outside"):
        planner.predictor.predict([np.zeros((8, 2))])


def test_dead_reckoning_appends_one_cell_a_step_and_never_rewrites():
    grid = room()
    planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT)
    cells = planner.start((0.5, 2.5), time_s=10.0).cells  # the episode starts at t = 10 s
    before = planner.executed
    for k in (3, 3, 7, 20):
        assert planner.update(10.0 + k * DT + 0.01, *NONE) is None
        now = planner.executed
        assert len(now) == k + 1 and planner.step == k
        np.testing.assert_array_equal(now[: len(before)], before)  # append-only
        np.testing.assert_array_equal(now, cells[: k + 1])
        before = now
    planner.update(10.0 + 5 * DT, *NONE)  # an older stamp: nothing is walked back
    np.testing.assert_array_equal(planner.executed, before)
    planner.update(10.0 + 10_000 * DT, *NONE)  # long after: the agent stands at the goal
    assert planner.reached and len(planner.executed) == len(cells)
    np.testing.assert_array_equal(planner.executed, cells)


def test_a_counterpart_crossing_the_plan_triggers_a_detour_from_the_current_cell():
    grid = room(block=False)
    planner = OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT)
    planner.start((0.5, 2.5))
    # Far away and walking away: the plan stands.
    assert planner.update(0.5, [7], cv([[9.0, 4.5]], [[1.0, 0.0]]), None, [[9.0, 4.5]]) is None
    # Head-on along the agent's line, 4 m ahead at 1 m/s: contact within the horizon.
    assert planner.step == 10
    here = tuple(planner.executed[-1])
    up = planner.update(0.5 + 0.01, [3], cv([[5.0, 2.45]], [[-1.0, 0.0]]), None, [[5.0, 2.45]])
    assert up is not None and up.kind in ("detour", "wait") and up.counterpart == 3
    assert tuple(up.cells[0]) == here and tuple(up.cells[-1]) == planner.goal
    assert "counterpart 3 predicted within" in up.reason and "old plan" in up.reason
    assert up.step == 10 and up.time_s == pytest.approx(0.5) and up.latency_ms > 0
    assert planner.plan is up and not up.predicted_collision
    # Step by step over the 4.8 s horizon, the new plan keeps the discs (0.25 m + 0.25 m) apart.
    j = np.arange(1, 97)
    track = np.array([5.0, 2.45]) + np.array([-1.0, 0.0]) * (j * DT)[:, None]
    agent = up.points[np.minimum(j, len(up.points) - 1)]
    assert np.linalg.norm(agent - track, axis=1).min() >= 0.5
    # Dead reckoning then follows the new plan.
    planner.update(0.5 + 4 * DT + 0.01, *NONE)
    np.testing.assert_array_equal(planner.executed[-5:], up.cells[:5])


def test_waits_when_a_counterpart_crosses_the_only_corridor():
    occ = np.ones((121, 161), bool)
    occ[54:67, 5:156] = False  # the agent's corridor, west to east
    occ[5:116, 74:87] = False  # crossed by a north-south corridor
    grid = SceneGrid(occ)
    planner = OnlineDynaPlan(grid, grid.cell_to_world((60, 150)), step_seconds=DT)
    planner.start(grid.cell_to_world((60, 10)))
    t = 30 * DT
    planner.update(t, *NONE)
    here = tuple(planner.executed[-1])
    # A person walking south down the crossing corridor reaches the crossing just as the agent would.
    cross = grid.cell_to_world((60, 80))
    pos = cross + [0.0, 2.2]
    gauss = np.repeat((0.01 * np.eye(2))[None, None], 12, axis=1)
    up = planner.update(t, [5], cv([pos], [[0.0, -1.0]]), gauss, [pos])
    assert up is not None and up.kind == "wait" and up.wait_steps > 0
    assert np.all(up.cells[: up.wait_steps + 1] == here)
    assert "wait" in up.reason and up.counterpart == 5


def test_measured_pose_near_the_plan_resyncs_and_far_from_it_replans():
    grid = room()
    planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT)
    cells = planner.start((0.5, 2.5)).cells
    # Measured one cell off the plan, on schedule: the plan stands and the agent is put on it.
    xy = grid.cell_to_world(cells[10] + [1, 0])
    assert planner.update(10 * DT, *NONE, agent_xy=xy) is None
    np.testing.assert_array_equal(planner.executed, cells[:11])
    # Measured lagging behind dead reckoning, on the plan: it walks back along the plan.
    assert planner.update(14 * DT, *NONE, agent_xy=grid.cell_to_world(cells[8])) is None
    assert tuple(planner.executed[-1]) == tuple(cells[8]) and is_walk(planner.executed, grid)
    # Pushed 1 m sideways: re-plan from there.
    far = grid.cell_to_world(cells[8]) + [0.0, 1.0]
    up = planner.update(15 * DT, *NONE, agent_xy=far)
    assert up is not None and up.kind == "detour" and "off the plan" in up.reason
    assert tuple(up.cells[0]) == tuple(grid.world_to_cell(far)) == tuple(planner.executed[-1])
    assert is_walk(planner.executed, grid)


def test_predictions_before_start_shape_the_first_plan():
    grid = room(block=False)
    planner = OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT)
    standing = np.repeat([[[5.0, 2.5]]], 12, axis=1)
    assert planner.update(0.0, [1], standing, None, [[5.0, 2.5]]) is None
    first = planner.start((0.5, 2.5))
    assert first.kind in ("plan", "detour")
    assert np.linalg.norm(first.points - [5.0, 2.5], axis=1).min() >= 0.5


def test_bad_inputs_raise():
    grid = room()
    with pytest.raises(DechoiError, match="inside an obstacle"):
        OnlineDynaPlan(grid, (5.0, 2.5), step_seconds=DT)
    with pytest.raises(DechoiError, match=r"off the map \(bounds"):
        OnlineDynaPlan(grid, (50.0, 2.5), step_seconds=DT)
    with pytest.raises(DechoiError, match="finite"):
        OnlineDynaPlan(grid, (np.nan, 2.5), step_seconds=DT)
    with pytest.raises(DechoiError):
        OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=0.0)
    occ = grid.occupied.copy()
    occ[:, 150] = True  # a wall cuts the goal off
    with pytest.raises(DechoiError, match="no path to the goal: .*unreachable"):
        OnlineDynaPlan(SceneGrid(occ), (9.0, 2.5), step_seconds=DT).start((0.5, 2.5))
    planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT)
    # A start inside an obstacle is moved to the nearest free cell within 0.5 m, else refused.
    near_edge = grid.cell_to_world((50, 91))
    assert tuple(planner.start(near_edge).cells[0]) == (50, 89)
    with pytest.raises(DechoiError, match="inside an obstacle"):
        planner.start((5.0, 2.5))
    with pytest.raises(DechoiError, match="finite"):
        planner.start((np.inf, 2.5))
    planner.start((0.5, 2.5))
    good = cv([[5.0, 4.0]], [[0.0, 0.0]])
    with pytest.raises(DechoiError, match="means must be"):
        planner.update(0.1, [1], good[:, :5], None, [[5.0, 4.0]])
    with pytest.raises(DechoiError, match="means must be"):
        planner.update(0.1, [1, 2], good, None, [[5.0, 4.0]])
    with pytest.raises(DechoiError, match="finite"):
        planner.update(0.1, [1], np.where(np.arange(12)[None, :, None] == 3, np.nan, good), None, [[5.0, 4.0]])
    with pytest.raises(DechoiError, match="finite"):
        planner.update(float("nan"), [1], good, None, [[5.0, 4.0]])
    with pytest.raises(DechoiError, match="covs"):
        planner.update(0.1, [1], good, -np.ones((1, 12, 2, 2)), [[5.0, 4.0]])
    with pytest.raises(DechoiError, match="radii"):
        planner.update(0.1, [1], good, None, [[5.0, 4.0]], radii=[-1.0])
    with pytest.raises(DechoiError, match="agent_xy must be finite"):
        planner.update(0.1, [1], good, None, [[5.0, 4.0]], agent_xy=(np.nan, 0.0))
    assert planner.executed.tolist() == [list(grid.world_to_cell((0.5, 2.5)))]  # refused updates change nothing


FREE_ROOM = room(40, 60, block=False)
_occ = FREE_ROOM.occupied.copy()
_occ[10:30, 25:32] = True
SMALL = SceneGrid(_occ)


@settings(max_examples=25)
@given(st.lists(st.tuples(st.floats(0.0, 0.6), st.booleans(), st.floats(0.2, 2.8), st.floats(0.2, 1.8),
                          st.integers(0, 3), st.integers(0, 10_000)), min_size=1, max_size=12))
def test_executed_is_an_eight_connected_walk_on_free_cells(events):
    planner = OnlineDynaPlan(SMALL, (2.7, 1.0), step_seconds=DT)
    planner.start((0.2, 1.0))
    t = 0.0
    seen = planner.executed
    for dt, measured, x, y, k, seed in events:
        t += dt
        rng = np.random.default_rng(seed)
        pos = rng.uniform([0.2, 0.2], [2.8, 1.8], size=(k, 2))
        vel = rng.uniform(-1.2, 1.2, size=(k, 2))
        agent = (x, y) if measured else None
        try:
            up = planner.update(t, list(range(k)), cv(pos, vel).reshape(k, 12, 2), None, pos.reshape(k, 2),
                                agent_xy=agent)
        except DechoiError as err:
            assert measured and "inside an obstacle" in str(err)  # a pose deep inside the block
            continue
        now = planner.executed
        np.testing.assert_array_equal(now[: len(seen)], seen)
        seen = now
        assert is_walk(now, SMALL)
        if up is not None:
            assert tuple(up.cells[0]) == tuple(now[-1]) and is_walk(up.cells, SMALL)


def test_public_state_for_the_node():
    """What the dynaplan node reads: the episode start, plan-step times and the risk map of predictions."""
    from dechoi_ros.planning.prediction import observed_positions
    from dechoi_ros.planning.timing import step_seconds_for

    grid = room()
    planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT, default_radius_m=0.3)
    assert planner.start_time == 0.0
    planner.start((0.5, 2.5), time_s=12.5)
    assert planner.start_time == 12.5 and planner.time_of_step(4) == pytest.approx(12.5 + 4 * DT)
    means = cv([[4.5, 4.0]], [[0.0, -1.0]])
    current = observed_positions(means)
    np.testing.assert_allclose(current, [[4.5, 4.0]])  # one 0.4 s step back from the first predicted step
    risk = planner.risk_map(current, means)
    assert risk.shape == grid.shape and risk.max() > 0
    np.testing.assert_array_equal(planner.planner.radii, [0.3])
    assert not planner.risk_map(np.zeros((0, 2)), np.zeros((0, 12, 2))).any()
    assert observed_positions(np.zeros((0, 12, 2))).shape == (0, 2)
    np.testing.assert_allclose(observed_positions(means[:, :1]), means[:, 0])
    assert step_seconds_for(0.05, 0.5) == pytest.approx(0.128, abs=1e-3)


def test_the_pickup_holds_the_start_through_the_first_plan_and_any_replan_before_it_ends():
    from dechoi_ros.planning.dynaplan import DynaPlanConfig

    grid = room(block=False)
    pickup = 20
    planner = OnlineDynaPlan(grid, (9.5, 2.5), DynaPlanConfig(pickup_steps=pickup), step_seconds=DT)
    first = planner.start((0.5, 2.5))
    start = tuple(first.cells[0])
    assert np.all(first.cells[: pickup + 1] == start) and "pickup" in first.reason
    # dead reckoning during the pickup keeps the agent at its start
    planner.update(10 * DT + 1e-3, *NONE)
    assert planner.step == 10 and tuple(planner.executed[-1]) == start
    # a head-on counterpart during the pickup: the new plan still holds the start until step 20
    up = planner.update(10 * DT + 2e-3, [3], cv([[4.0, 2.45]], [[-1.0, 0.0]]), None, [[4.0, 2.45]])
    assert up is not None and up.step == 10
    assert np.all(up.cells[: pickup - 10 + 1] == start)
    # after the pickup the agent moves
    planner.update(40 * DT + 1e-3, *NONE)
    assert tuple(planner.executed[-1]) != start


def test_shift_predictions_advance_the_counterparts():
    from dechoi_ros.planning.online import shift_predictions
    from dechoi_ros.planning.prediction import GaussianPrediction

    grid = room(block=False)
    planner = OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT)
    means = cv([[5.0, 2.0]], [[-1.0, 0.0]])[0]  # 1 m/s along -x, 0.4 s apart = 8 steps of 0.05 s
    spread = np.repeat((0.01 * np.eye(2))[None], 12, axis=0) * np.arange(1, 13)[:, None, None]
    preds = [GaussianPrediction(means, spread)]
    tracks = planner.planner.tracks([np.array([5.0, 2.0])], preds)
    now, ahead = shift_predictions([np.array([5.0, 2.0])], preds, tracks, 20, planner.pred_stride)
    np.testing.assert_allclose(now[0], [5.0 - 20 * DT, 2.0], atol=1e-9)
    np.testing.assert_allclose(ahead[0].mean[:, 0], 5.0 - (20 + 8 * np.arange(1, 13)) * DT, atol=1e-9)  # continued
    assert ahead[0].cov[0, 0, 0] > preds[0].cov[0, 0, 0]  # later steps keep their larger spread
    same_now, same = shift_predictions([np.array([5.0, 2.0])], preds, tracks, 0, planner.pred_stride)
    assert same[0] is preds[0]


def test_a_committed_planner_keeps_its_plan_for_the_commitment_and_decides_from_there():
    grid = room(block=False)
    commit = 30  # 1.5 s at 0.05 s a step
    plain = OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT)
    committed = OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT, commit_steps=commit)
    for p in (plain, committed):
        p.start((0.5, 2.5))
        p.update(0.5, *NONE)
    old_future = committed._cells[committed._cursor:].copy()
    # head-on, 6 m ahead at 1 m/s: contact in ~2.5 s, beyond the 1.5 s commitment
    args = ([3], cv([[6.0, 2.45]], [[-1.0, 0.0]]), None, [[6.0, 2.45]])
    a = plain.update(0.5 + 1e-3, *args)
    b = committed.update(0.5 + 1e-3, *args)
    assert a is not None and b is not None and b.kind in ("detour", "wait")
    np.testing.assert_array_equal(b.cells[:commit + 1], old_future[:commit + 1])  # the plan stands until then
    assert not np.array_equal(a.cells[:commit + 1], old_future[:commit + 1])  # the plain one turns at once
    assert "committed" in b.reason and not b.predicted_collision
    j = np.arange(1, 97)
    track = np.array([6.0, 2.45]) + np.array([-1.0, 0.0]) * (j * DT)[:, None]
    agent = b.points[np.minimum(j, len(b.points) - 1)]
    assert np.linalg.norm(agent - track, axis=1).min() >= 0.5  # still keeps the discs apart
    with pytest.raises(DechoiError, match="commit_steps"):
        OnlineDynaPlan(grid, (9.5, 2.5), step_seconds=DT, commit_steps=-1)


def test_the_arrival_step_does_not_depend_on_when_the_next_update_comes():
    """A dropped or late prediction message moves `step` past the arrival; `reached_step` stays where the agent
    arrived (the dynaplan node reports it, so two replays of one bag report one arrival)."""
    grid = room()
    arrivals = []
    for late in (0, 1, 7):
        planner = OnlineDynaPlan(grid, (9.0, 2.5), step_seconds=DT)
        cells = planner.start((0.5, 2.5), time_s=10.0).cells
        planner.update(10.0 + (len(cells) - 3) * DT + 0.01, *NONE)
        assert not planner.reached and planner.reached_step is None
        planner.update(10.0 + (len(cells) - 1 + late) * DT + 0.01, *NONE)
        assert planner.reached and planner.step == len(cells) - 1 + late
        arrivals.append(planner.reached_step)
    assert arrivals == [len(cells) - 1] * 3
