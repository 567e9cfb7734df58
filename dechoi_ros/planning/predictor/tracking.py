"""Identity of moving counterparts across PoseArray messages, and their resampled histories.

The ``obstacle_predictor`` node receives ``geometry_msgs/PoseArray`` messages:
one pose per moving counterpart, at any rate, with no identities, in any
order, and with a size that changes as people come and go.  A predictor
(Social-STGCNN, constant velocity) needs per counterpart its last ``obs_len``
positions ``step_s`` apart (0.4 s, the ETH/UCY rate), all ending at the same
instant.  :class:`CounterpartTracker` bridges the two; why it works this way:

- **Nearest match, optimally.**  Each live track predicts where it is now
  (last position + constant velocity x elapsed time; the velocity over about
  one ``step_s`` of the track, which is steadier than the last two samples of
  a 30 Hz stream).  The new positions are assigned to those predictions by
  ``scipy.optimize.linear_sum_assignment`` on the distances, with "leave the
  track unmatched" and "start a new track" each costing ``gate_m``, so a pair
  farther apart than the gate is never matched and the assignment is the
  cheapest overall (greedy nearest-first swaps identities where two people
  cross; constant-velocity prediction keeps two crossing walkers apart).
  The order of the positions in a message does not matter: even new ids are
  handed out in the order of the positions' (x, y), not of the message.
- **Appear, disappear.**  An unmatched position starts a new track with a new
  id; ids only increase and are never reused, so a downstream consumer can
  never confuse a newcomer with someone who left.  A track unseen for more than
  ``max_missing_s`` is dropped; until then it keeps its last position (the
  predictor sees it standing) and can be matched again.
- **Resampling by time, not by index.**  Messages arrive at irregular rates,
  so each track keeps its samples with their own timestamps and a history is
  read off by linear interpolation in time at ``t, t - step_s, ...`` for one
  common ``t`` (every history ends at the same instant, as the predictor's
  graph of simultaneous positions requires).  Times before a track was first
  seen take its first position (front padding, as
  :func:`~dechoi_ros.planning.predictor.predictor.history_from_track` does).
- **Bounded memory.**  A track keeps only the samples the history window
  needs (the newest ``(obs_len - 1) * step_s`` seconds plus one sample before),
  at most ``_MAX_SAMPLES``; at most ``max_tracks`` tracks live at once.
- **Refusals are loud and counted.**  A stamp not later than the last update
  (out of order or repeated), a non-finite position or more than
  ``max_tracks`` positions raise :class:`~dechoi_ros.errors.DechoiError` without
  changing any track; :attr:`CounterpartTracker.dropped_messages` counts them
  for the node's diagnostics.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from dechoi_ros.errors import DechoiError

#: Hard cap on the samples one track keeps (the time window normally keeps far fewer).
_MAX_SAMPLES = 4096
_FORBIDDEN = 1e12


@dataclass
class _Track:
    id: int
    times: deque = field(default_factory=lambda: deque(maxlen=_MAX_SAMPLES))
    xy: deque = field(default_factory=lambda: deque(maxlen=_MAX_SAMPLES))

    @property
    def last_t(self) -> float:
        return self.times[-1]

    @property
    def last_xy(self) -> np.ndarray:
        return self.xy[-1]

    def add(self, t: float, p: np.ndarray, keep_s: float) -> None:
        self.times.append(t)
        self.xy.append(p)
        cut = t - keep_s
        while len(self.times) > 2 and self.times[1] <= cut:  # keep one sample at or before the window start
            self.times.popleft()
            self.xy.popleft()

    def velocity(self, window_s: float) -> np.ndarray:
        """Mean velocity over the last ``window_s`` of the track (zero for a single sample)."""
        if len(self.times) < 2:
            return np.zeros(2)
        t = np.asarray(self.times)
        t_last = t[-1]
        t_from = max(t[0], t_last - window_s)
        if t_last - t_from <= 0:
            return np.zeros(2)
        xy = np.asarray(self.xy)
        p_from = np.array([np.interp(t_from, t, xy[:, d]) for d in range(2)])
        return (xy[-1] - p_from) / (t_last - t_from)

    def positions_at(self, ts: np.ndarray) -> np.ndarray:
        """Linear interpolation in time; before the first sample the first position, after the last the last."""
        t = np.asarray(self.times)
        xy = np.asarray(self.xy)
        return np.stack([np.interp(ts, t, xy[:, d]) for d in range(2)], axis=-1)


class CounterpartTracker:
    """Track ids for the positions of successive PoseArray messages, and their predictor histories."""

    def __init__(self, step_s: float = 0.4, obs_len: int = 8, gate_m: float = 1.0, max_missing_s: float = 1.2,
                 max_tracks: int = 200) -> None:
        for name, value in (("step_s", step_s), ("gate_m", gate_m), ("max_missing_s", max_missing_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DechoiError(f"{name} must be a positive number, got {value!r}")
        if int(obs_len) != obs_len or obs_len < 1:
            raise DechoiError(f"obs_len must be a positive integer, got {obs_len!r}")
        if int(max_tracks) != max_tracks or max_tracks < 1:
            raise DechoiError(f"max_tracks must be a positive integer, got {max_tracks!r}")
        self.step_s, self.obs_len, self.gate_m = float(step_s), int(obs_len), float(gate_m)
        self.max_missing_s, self.max_tracks = float(max_missing_s), int(max_tracks)
        self._keep_s = (self.obs_len - 1) * self.step_s
        self._tracks: dict[int, _Track] = {}
        self._next_id = 0
        self._last_time: float | None = None
        self._dropped = 0

    # -- state -------------------------------------------------------------------
    @property
    def dropped_messages(self) -> int:
        """Messages refused by :meth:`update` (out of order, repeated, non-finite, too many positions)."""
        return self._dropped

    @property
    def last_time(self) -> float | None:
        return self._last_time

    def __len__(self) -> int:
        return len(self._tracks)

    def reset(self) -> None:
        """Forget every track and the clock (a time jump: a replayed bag, a restarted simulation).

        Ids keep increasing across a reset, so an old id never names a new
        counterpart; :attr:`dropped_messages` keeps counting.
        """
        self._tracks.clear()
        self._last_time = None

    # -- input -------------------------------------------------------------------
    def _refuse(self, message: str) -> DechoiError:
        self._dropped += 1
        return DechoiError(message)

    def update(self, time_s: float, positions) -> list[int]:
        """Assign ids to the (N, 2) positions observed at ``time_s``; returns them in input order."""
        try:
            t = float(time_s)
        except (TypeError, ValueError):
            raise self._refuse(f"time_s must be a number, got {time_s!r}") from None
        if not math.isfinite(t):
            raise self._refuse(f"time_s must be finite, got {t}")
        if self._last_time is not None and t <= self._last_time:
            raise self._refuse(f"stamp {t:.6f} s is not after the last update at {self._last_time:.6f} s "
                               "(out of order or repeated)")
        try:
            pos = np.asarray(positions, dtype=float)
        except (TypeError, ValueError):
            raise self._refuse("positions must be an (N, 2) array of numbers") from None
        if pos.size == 0:
            pos = np.zeros((0, 2))
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise self._refuse(f"positions must be (N, 2), got shape {pos.shape}")
        if not np.isfinite(pos).all():
            raise self._refuse(f"positions must be finite (row {int(np.flatnonzero(~np.isfinite(pos).all(1))[0])})")
        if len(pos) > self.max_tracks:
            raise self._refuse(f"{len(pos)} positions is more than max_tracks={self.max_tracks}")

        for tid in [tid for tid, tr in self._tracks.items() if t - tr.last_t > self.max_missing_s]:
            del self._tracks[tid]
        live = list(self._tracks.values())
        ids = [-1] * len(pos)
        matched: set[int] = set()
        if live and len(pos):
            pred = np.stack([tr.last_xy + tr.velocity(self.step_s) * (t - tr.last_t) for tr in live])
            dist = np.linalg.norm(pred[:, None, :] - pos[None, :, :], axis=-1)  # (T, N)
            n_t, n_p = dist.shape
            # Augmented assignment: a track may stay unmatched and a position may start a track, each at the
            # gate's cost, so no match beyond the gate is ever made and the total is optimal.
            cost = np.full((n_t + n_p, n_p + n_t), _FORBIDDEN)
            cost[:n_t, :n_p] = np.where(dist <= self.gate_m, dist, _FORBIDDEN)
            cost[np.arange(n_t), n_p + np.arange(n_t)] = self.gate_m
            cost[n_t + np.arange(n_p), np.arange(n_p)] = self.gate_m
            cost[n_t:, n_p:] = 0.0
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols):
                if r < n_t and c < n_p and dist[r, c] <= self.gate_m:
                    ids[c] = live[r].id
                    matched.add(live[r].id)
        new = [i for i in range(len(pos)) if ids[i] < 0]
        for i in sorted(new, key=lambda i: (pos[i, 0], pos[i, 1])):  # ids independent of the message order
            tr = _Track(self._next_id)
            self._next_id += 1
            self._tracks[tr.id] = tr
            ids[i] = tr.id
        for i, p in enumerate(pos):
            self._tracks[ids[i]].add(t, p.copy(), self._keep_s)
        excess = len(self._tracks) - self.max_tracks
        if excess > 0:  # drop the longest-missing tracks not seen now
            missing = sorted((tr.last_t, tid) for tid, tr in self._tracks.items() if tr.last_t < t)
            for _, tid in missing[:excess]:
                del self._tracks[tid]
        self._last_time = t
        return ids

    # -- output ------------------------------------------------------------------
    def _live(self, time_s: float | None) -> list[_Track]:
        if time_s is None:
            return list(self._tracks.values())
        return [tr for tr in self._tracks.values() if time_s - tr.last_t <= self.max_missing_s]

    def histories(self, time_s: float | None = None) -> tuple[list[int], np.ndarray]:
        """Ids and (K, obs_len, 2) positions at ``time_s - (obs_len-1) step_s, ..., time_s`` (newest last).

        ``time_s`` defaults to the last update; tracks missing for more than
        ``max_missing_s`` at ``time_s`` are left out.  Ids come in increasing order.
        """
        if time_s is None:
            if self._last_time is None:
                return [], np.zeros((0, self.obs_len, 2))
            t_ref = self._last_time
        else:
            t_ref = float(time_s)
            if not math.isfinite(t_ref):
                raise DechoiError(f"time_s must be finite, got {t_ref}")
        tracks = self._live(None if time_s is None else t_ref)
        ts = t_ref - self.step_s * np.arange(self.obs_len - 1, -1, -1)
        if not tracks:
            return [], np.zeros((0, self.obs_len, 2))
        return [tr.id for tr in tracks], np.stack([tr.positions_at(ts) for tr in tracks])

    def current(self) -> tuple[list[int], np.ndarray]:
        """Ids (increasing) and last observed positions (K, 2) of the live tracks."""
        tracks = list(self._tracks.values())
        if not tracks:
            return [], np.zeros((0, 2))
        return [tr.id for tr in tracks], np.stack([tr.last_xy for tr in tracks])
