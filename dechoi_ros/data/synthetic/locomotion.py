"""Walking with planted feet: footstep planning, swing trajectories and kicks.

The pelvis path comes first (from the timeline); feet follow it. Each foot
stays planted until its ideal place (under the hip, a little ahead along the
path) has drifted too far, then swings there along a minimum-jerk arc while
the other foot holds. Turning in place, side steps, walking backwards and
standing still all fall out of the same rule. A small smooth drift is added to
planted feet, at the level of foot skating in real motion capture.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.ndimage import gaussian_filter1d

from dechoi_ros.data.layout import FPS
from dechoi_ros.data.synthetic.ik import heading_vectors
from dechoi_ros.data.synthetic.subjects import SubjectBody


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 0 -> 1 (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def angle_diff(a, b):
    """Wrapped a - b in (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class Kick:
    """One kick: foot ``side`` swings from ``start`` to hit ``impact`` (ankle target) at ``t_impact``."""

    side: int
    t_start: int
    t_impact: int
    t_end: int
    impact_ankle: np.ndarray  # (3,)
    direction: np.ndarray     # (3,) unit, floor plane


@dataclass
class FeetTrack:
    ankles: np.ndarray      # (T, 2, 3)
    yaw: np.ndarray         # (T, 2)
    pitch: np.ndarray       # (T, 2)
    stance: np.ndarray      # (T, 2) bool
    num_steps: int


def plan_feet(body: SubjectBody, pelvis_xy: np.ndarray, heading: np.ndarray, rng: np.random.Generator,
              kicks: list[Kick] | None = None) -> FeetTrack:
    """Footsteps and swing arcs for a pelvis path (T, 2) and heading (T,)."""
    T = len(pelvis_xy)
    kicks = kicks or []
    ankle_h = body.ankle_height
    rest = body.rest_joints
    # Ideal ankle placement in the body frame (forward, left) from the rest pose.
    ideal_fw = np.array([rest[7, 2] - rest[0, 2], rest[8, 2] - rest[0, 2]])
    ideal_left = np.array([rest[7, 0] - rest[0, 0], rest[8, 0] - rest[0, 0]]) * rng.uniform(1.0, 1.25)
    toe_out = rng.uniform(0.0, 0.12)
    swing_frames = int(round(rng.uniform(0.36, 0.44) * FPS))
    lead = int(round(rng.uniform(0.16, 0.24) * FPS))
    min_support = max(2, int(round(0.08 * FPS)))
    threshold = rng.uniform(0.05, 0.08)
    clearance = rng.uniform(0.06, 0.10)

    fw, left = heading_vectors(heading)

    def ideal(side: int, t: int) -> tuple[np.ndarray, float]:
        t = int(np.clip(t, 0, T - 1))
        pos = pelvis_xy[t] + fw[t, :2] * ideal_fw[side] + left[t, :2] * ideal_left[side]
        yaw = heading[t] + (toe_out if side == 0 else -toe_out)
        return pos, yaw

    planted = [ideal(s, 0)[0].copy() for s in (0, 1)]
    planted_yaw = [ideal(s, 0)[1] for s in (0, 1)]
    ankles = np.zeros((T, 2, 3))
    yaw = np.zeros((T, 2))
    pitch = np.zeros((T, 2))
    stance = np.ones((T, 2), dtype=bool)
    swing = None  # (side, t0, t1, start, end, yaw0, yaw1)
    last_land = -min_support
    last_side = int(rng.integers(2))
    steps = 0
    kick_frames = {}
    for k in kicks:
        kick_frames.update({t: k for t in range(k.t_start, k.t_end + 1)})
    t = 0
    while t < T:
        if t in kick_frames and swing is None:
            k = kick_frames[t]
            _fill_kick(k, planted, planted_yaw, ankle_h, ankles, yaw, pitch, stance, T)
            for tt in range(k.t_start, min(k.t_end, T - 1) + 1):
                other = 1 - k.side
                ankles[tt, other, :2] = planted[other]
                ankles[tt, other, 2] = ankle_h
                yaw[tt, other] = planted_yaw[other]
            planted[k.side] = ankles[min(k.t_end, T - 1), k.side, :2].copy()
            planted_yaw[k.side] = yaw[min(k.t_end, T - 1), k.side]
            last_land, last_side = k.t_end, k.side
            t = k.t_end + 1
            continue
        if swing is not None and t >= swing[2]:
            side = swing[0]
            planted[side], planted_yaw[side] = swing[4].copy(), swing[6]
            swing, last_land, last_side = None, t, side
        if swing is None and t - last_land >= min_support and t < T - 2:
            t1 = min(t + swing_frames, T - 1)
            next_kick = min([k.t_start for k in kicks if k.t_start > t], default=T + 10)
            if t1 < next_kick - 1:
                errs = []
                for s in (0, 1):
                    pos, yw = ideal(s, t1 + lead)
                    errs.append(np.linalg.norm(planted[s] - pos) + 0.15 * abs(angle_diff(planted_yaw[s], yw)))
                other = 1 - last_side
                side = None
                if errs[other] > threshold * 0.6 and max(errs) > threshold:
                    side = other
                elif errs[last_side] > threshold * 1.6:
                    side = last_side
                # A foot left far behind the hips steps now, whatever the alternation says.
                lag = [np.linalg.norm(planted[s] - ideal(s, t)[0]) for s in (0, 1)]
                if max(lag) > 0.42:
                    side = int(np.argmax(lag))
                if side is not None:
                    pos, yw = ideal(side, t1 + lead)
                    swing = (side, t, t1, planted[side].copy(), pos, planted_yaw[side], yw)
                    steps += 1
        for s in (0, 1):
            if swing is not None and swing[0] == s:
                _, t0, t1, start, end, y0, y1 = swing
                u = (t - t0) / max(t1 - t0, 1)
                m = min_jerk(u)
                dist = np.linalg.norm(end - start)
                ankles[t, s, :2] = start + (end - start) * m
                ankles[t, s, 2] = ankle_h + min(clearance, 0.02 + 0.25 * dist) * np.sin(np.pi * u)
                yaw[t, s] = y0 + angle_diff(y1, y0) * m
                pitch[t, s] = 0.0
                stance[t, s] = u <= 0.0
            else:
                ankles[t, s, :2] = planted[s]
                ankles[t, s, 2] = ankle_h
                yaw[t, s] = planted_yaw[s]
        t += 1
    # Mocap-like residual drift of the planted feet (a few millimetres, smooth).
    drift = gaussian_filter1d(rng.normal(size=(T, 2, 3)), sigma=8, axis=0)
    drift /= max(np.abs(drift).max(), 1e-9)
    ankles += drift * np.array([0.004, 0.004, 0.003])
    return FeetTrack(ankles=ankles, yaw=yaw, pitch=pitch, stance=stance, num_steps=steps)


def _fill_kick(k: Kick, planted, planted_yaw, ankle_h, ankles, yaw, pitch, stance, T) -> None:
    """Ankle path of a kick: wind back, strike through ``impact_ankle``, return near the start."""
    s = k.side
    start = np.array([*planted[s], ankle_h])
    d = k.direction
    back = start - 0.22 * d + np.array([0, 0, 0.12])
    ret = start + 0.12 * d
    t_back = k.t_start + int(0.45 * (k.t_impact - k.t_start))
    knots_t = np.array([k.t_start, t_back, k.t_impact, k.t_end], float)
    knots_x = np.stack([start, back, k.impact_ankle, ret])
    speed = 1.2 * (k.impact_ankle - back) / max(k.t_impact - t_back, 1)
    vel = np.stack([np.zeros(3), 0.5 * speed, speed, np.zeros(3)])
    spline = CubicHermiteSpline(knots_t, knots_x, vel)
    for t in range(k.t_start, min(k.t_end, T - 1) + 1):
        ankles[t, s] = spline(t)
        u = (t - k.t_start) / max(k.t_end - k.t_start, 1)
        ankles[t, s, 2] = max(ankles[t, s, 2], ankle_h + 0.1 * np.sin(np.pi * u) ** 0.5)
        yaw[t, s] = planted_yaw[s]
        pitch[t, s] = 0.2 * np.sin(np.pi * u)
        stance[t, s] = False
