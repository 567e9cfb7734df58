"""CounterpartTracker: identities across PoseArray messages and resampled predictor histories."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.predictor.predictor import history_from_track
from dechoi_ros.planning.predictor.tracking import CounterpartTracker


def walkers(t):
    """Three people walking at constant velocity (m, m/s)."""
    starts = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    vels = np.array([[1.0, 0.0], [0.0, 0.8], [0.5, -0.5]])
    return starts + vels * t


def test_identities_survive_shuffled_order():
    rng = np.random.default_rng(0)
    tr = CounterpartTracker()
    first = tr.update(0.0, walkers(0.0))
    assert sorted(first) == [0, 1, 2]
    for n in range(1, 40):
        t = n * 0.1
        perm = rng.permutation(3)
        ids = tr.update(t, walkers(t)[perm])
        assert [ids[list(perm).index(k)] for k in range(3)] == first
    ids, last = tr.current()
    assert ids == [0, 1, 2]
    np.testing.assert_allclose(last[first], walkers(3.9))


def test_crossing_walkers_keep_their_ids():
    # Two walkers cross head-on with a small lateral offset: at the crossing they are 0.1 m apart.
    tr = CounterpartTracker(gate_m=1.0)
    a0, b0 = np.array([-3.0, 0.05]), np.array([3.0, -0.05])
    va, vb = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    for n in range(0, 61):
        t = n * 0.1
        pos = np.stack([a0 + va * t, b0 + vb * t])
        ids = tr.update(t, pos[::-1] if n % 2 else pos)
        ids = ids[::-1] if n % 2 else ids
        assert ids == [0, 1], f"swap at t={t:.1f}"
    _, hist = tr.histories()
    assert hist[0, -1, 0] > 2.5 and hist[1, -1, 0] < -2.5


def test_far_jump_beyond_the_gate_starts_a_new_track():
    tr = CounterpartTracker(gate_m=0.5)
    assert tr.update(0.0, [[0.0, 0.0]]) == [0]
    assert tr.update(0.1, [[0.05, 0.0]]) == [0]
    assert tr.update(0.2, [[3.0, 0.0]]) == [1]  # too far for track 0
    assert tr.current()[0] == [0, 1]  # track 0 is missing, not yet dropped


def test_appear_and_disappear():
    tr = CounterpartTracker(max_missing_s=1.2)
    assert tr.update(0.0, [[0.0, 0.0]]) == [0]
    assert tr.update(0.1, [[0.0, 0.0], [4.0, 4.0]]) == [0, 1]  # someone appears
    assert tr.update(0.2, [[4.0, 4.0]]) == [1]  # person 0 leaves the view
    assert tr.current()[0] == [0, 1]
    tr.update(1.3, [[4.0, 4.0]])  # 1.2 s after person 0 was last seen: still kept
    assert tr.current()[0] == [0, 1]
    tr.update(1.31, [[4.0, 4.0]])
    assert tr.current()[0] == [1]  # dropped
    assert tr.histories(5.0)[0] == []  # nobody seen within max_missing_s of t = 5
    # An empty message and a returning person: a new id, never a reused one.
    tr.update(1.4, np.zeros((0, 2)))
    assert tr.update(3.0, [[0.0, 0.0]]) == [2]
    assert tr.current()[0] == [2]


def constant_velocity_history(t_end, obs_len=8, step=0.4):
    ts = t_end - step * np.arange(obs_len - 1, -1, -1)
    return np.stack([1.0 + 0.9 * ts, -2.0 + 0.3 * ts], axis=1)


def test_histories_at_10hz_match_a_constant_velocity_walk():
    tr = CounterpartTracker()
    for n in range(0, 51):
        t = n * 0.1
        tr.update(t, [[1.0 + 0.9 * t, -2.0 + 0.3 * t]])
    ids, hist = tr.histories()
    assert ids == [0] and hist.shape == (1, 8, 2)
    np.testing.assert_allclose(hist[0], constant_velocity_history(5.0), atol=1e-9)
    # The same as the existing fixed-rate helper gives for the track as a whole.
    track = np.array([[1.0 + 0.9 * t, -2.0 + 0.3 * t] for t in np.arange(51) * 0.1])
    np.testing.assert_allclose(hist[0], history_from_track(track, fps=10.0), atol=1e-9)


def test_histories_from_irregular_stamps():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.02, 0.35, size=60))
    tr = CounterpartTracker()
    for t in times:
        tr.update(float(t), [[1.0 + 0.9 * t, -2.0 + 0.3 * t]])
    _, hist = tr.histories()
    np.testing.assert_allclose(hist[0], constant_velocity_history(times[-1]), atol=1e-9)
    # Bounded memory: only the window the history needs (plus one sample before it) is kept.
    track = tr._tracks[0]
    assert track.times[0] <= times[-1] - 7 * 0.4 < track.times[1]
    # A history at a later time sees the counterpart standing at its last position.
    _, later = tr.histories(times[-1] + 0.4)
    np.testing.assert_allclose(later[0, -1], later[0, -2])


def test_a_short_track_is_padded_at_the_front():
    tr = CounterpartTracker()
    tr.update(0.0, [[0.0, 0.0]])
    tr.update(0.5, [[0.5, 0.0]])
    tr.update(1.0, [[1.0, 0.0]])
    _, hist = tr.histories()
    expected = np.zeros((8, 2))
    expected[:, 0] = np.maximum(0.0, 1.0 - 0.4 * np.arange(7, -1, -1))
    np.testing.assert_allclose(hist[0], expected, atol=1e-12)


def test_refusals_raise_and_are_counted():
    tr = CounterpartTracker(max_tracks=3)
    tr.update(1.0, [[0.0, 0.0]])
    with pytest.raises(DechoiError, match="not after"):
        tr.update(1.0, [[0.0, 0.0]])  # repeated stamp
    with pytest.raises(DechoiError, match="not after"):
        tr.update(0.5, [[0.0, 0.0]])  # out of order
    with pytest.raises(DechoiError, match="finite"):
        tr.update(2.0, [[np.nan, 0.0]])
    with pytest.raises(DechoiError, match="finite"):
        tr.update(float("inf"), [[0.0, 0.0]])
    with pytest.raises(DechoiError, match="max_tracks"):
        tr.update(2.0, np.zeros((4, 2)))
    with pytest.raises(DechoiError, match=r"\(N, 2\)"):
        tr.update(2.0, np.zeros((2, 3)))
    assert tr.dropped_messages == 6
    # Nothing changed: the next good message continues the track.
    assert tr.update(2.0, [[0.1, 0.0]]) == [0]
    tr.reset()
    assert tr.current()[0] == [] and tr.last_time is None
    assert tr.update(0.0, [[0.0, 0.0]]) == [1]  # ids are never reused, even after a reset


def test_live_tracks_are_capped():
    tr = CounterpartTracker(max_tracks=2, max_missing_s=10.0)
    tr.update(0.0, [[0.0, 0.0], [5.0, 0.0]])
    tr.update(0.1, [[10.0, 0.0]])  # two missing, one new: the longest-missing goes
    assert len(tr) == 2 and tr.current()[0][-1] == 2


@settings(max_examples=40)
@given(st.integers(1, 6), st.integers(0, 10_000), st.integers(2, 12))
def test_ids_do_not_depend_on_the_order_of_the_poses(n, seed, steps):
    rng = np.random.default_rng(seed)
    # People at least 1.5 m apart walking at most 1.5 m/s, seen at 10 Hz.
    starts = rng.permutation(np.stack(np.meshgrid(np.arange(4), np.arange(4)), -1).reshape(-1, 2))[:n] * 1.5
    vels = rng.uniform(-1.5, 1.5, size=(n, 2))
    ordered, shuffled = CounterpartTracker(), CounterpartTracker()
    for k in range(steps):
        t = 0.1 * k
        pos = starts + vels * t
        perm = rng.permutation(n)
        a = ordered.update(t, pos)
        b = shuffled.update(t, pos[perm])
        assert [b[list(perm).index(i)] for i in range(n)] == a
    ia, ha = ordered.histories()
    ib, hb = shuffled.histories()
    assert ia == ib == sorted(a)
    np.testing.assert_allclose(ha, hb)
    last = starts + vels * 0.1 * (steps - 1)
    np.testing.assert_allclose(ha[:, -1], last[[a.index(i) for i in ia]])
