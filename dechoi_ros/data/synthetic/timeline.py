"""The timeline of one sequence: pelvis path, object pose and hand engagement, frame by frame.

Segments are appended one after another (stand, walk, reach, lift, ...). While
the object is *attached*, its pose is the body's floor frame composed with a
relative pose that segments may change smoothly (lift, rotate, tilt), so the
object moves exactly with the person; detached, it rests or slides on its own.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dechoi_ros.data.synthetic.ik import rot_z
from dechoi_ros.data.synthetic.locomotion import Kick, angle_diff, min_jerk


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / max(np.linalg.norm(axis), 1e-12)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _slerp(Ra: np.ndarray, Rb: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Geodesic interpolation of two rotations at the fractions ``s`` (N,) -> (N, 3, 3)."""
    from scipy.spatial.transform import Rotation, Slerp

    if np.allclose(Ra, Rb):
        return np.broadcast_to(Ra, (len(s), 3, 3)).copy()
    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([Ra, Rb])))(np.clip(s, 0, 1)).as_matrix()


def cruise_profile(n: int, ramp: float = 0.3) -> np.ndarray:
    """Progress 0 -> 1 over n frames with smooth speed-up, a cruise and a smooth stop (peak ~1.4x mean)."""
    u = (np.arange(n + 1) + 0.5) / (n + 1)
    v = min_jerk(np.clip(u / ramp, 0, 1)) * min_jerk(np.clip((1 - u) / ramp, 0, 1))
    pos = np.cumsum(v)
    pos = (pos - pos[0]) / max(pos[-1] - pos[0], 1e-12)
    return pos[1:]


@dataclass
class Grasp:
    """Hand targets in the object frame (left, right): surface points and outward normals."""

    points: np.ndarray   # (2, 3)
    normals: np.ndarray  # (2, 3)
    mode: str


@dataclass
class Timeline:
    """Accumulates per-frame arrays; the current state is the last frame."""

    pelvis_xy: np.ndarray
    heading: float
    obj_pos: np.ndarray
    obj_rot: np.ndarray
    frames_xy: list = field(default_factory=list)
    frames_heading: list = field(default_factory=list)
    frames_obj_pos: list = field(default_factory=list)
    frames_obj_rot: list = field(default_factory=list)
    frames_weight: list = field(default_factory=list)
    frames_grasp: list = field(default_factory=list)
    kicks: list = field(default_factory=list)
    rel: tuple | None = None          # (R_rel, p_rel) object pose in the body floor frame
    grasp: Grasp | None = None
    weight: float = 0.0
    phases: list = field(default_factory=list)
    slide: tuple | None = None        # (t_impact, direction, distance, spin, frames) of a kicked object
    slide_end: int = 0

    # ------------------------------------------------------------------ state
    @property
    def length(self) -> int:
        return len(self.frames_xy)

    def body_frame(self, xy: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = rot_z(heading)
        p = np.concatenate([np.atleast_2d(xy), np.zeros((np.atleast_2d(xy).shape[0], 1))], axis=1)
        return R, p

    def attach(self) -> None:
        """Fix the object's pose relative to the body (hands hold it from now on)."""
        Rb = rot_z(self.heading)
        pb = np.array([*self.pelvis_xy, 0.0])
        self.rel = (Rb.T @ self.obj_rot, Rb.T @ (self.obj_pos - pb))

    def detach(self) -> None:
        self.rel = None

    # ------------------------------------------------------------ appenders
    def _push(self, xy, heading, obj_pos, obj_rot, weight, phase: str) -> None:
        n = len(xy)
        self.frames_xy.extend(list(xy))
        self.frames_heading.extend(list(heading))
        self.frames_obj_pos.extend(list(obj_pos))
        self.frames_obj_rot.extend(list(obj_rot))
        self.frames_weight.extend(list(weight))
        self.frames_grasp.extend([self.grasp] * n)
        self.phases.append((phase, self.length - n, self.length))
        self.pelvis_xy = np.array(xy[-1], float)
        self.heading = float(heading[-1])
        self.obj_pos = np.array(obj_pos[-1], float)
        self.obj_rot = np.array(obj_rot[-1], float)
        self.weight = float(weight[-1])

    def _object_along(self, xy, heading, rel_rot=None, rel_pos=None):
        """Object poses for body poses while attached (optionally with a changing relative pose)."""
        n = len(xy)
        R_rel = self.rel[0] if rel_rot is None else rel_rot
        p_rel = self.rel[1] if rel_pos is None else rel_pos
        R_rel = np.broadcast_to(R_rel, (n, 3, 3))
        p_rel = np.broadcast_to(p_rel, (n, 3))
        Rb = rot_z(np.asarray(heading))
        pb = np.concatenate([np.asarray(xy), np.zeros((n, 1))], axis=1)
        return pb + np.einsum("nij,nj->ni", Rb, p_rel), Rb @ R_rel

    def stand(self, n: int, phase: str = "stand") -> None:
        n = max(int(n), 1)
        xy = np.repeat(self.pelvis_xy[None], n, 0)
        hd = np.full(n, self.heading)
        self._push(xy, hd, np.repeat(self.obj_pos[None], n, 0), np.repeat(self.obj_rot[None], n, 0),
                   np.full(n, self.weight), phase)

    def walk(self, target_xy, final_heading: float, n: int, mode: str = "forward", phase: str = "walk") -> None:
        """Move the pelvis to ``target_xy`` over n frames (min-jerk), turning as a person would.

        ``forward`` faces the direction of travel in the middle of the walk,
        ``backward`` faces against it, ``side`` turns smoothly from the current
        to the final heading (short repositioning, turning in place).
        """
        n = max(int(n), 2)
        s = cruise_profile(n)
        start = self.pelvis_xy.copy()
        target = np.asarray(target_xy, float)
        xy = start + (target - start)[None] * s[:, None]
        h0, h1 = self.heading, float(final_heading)
        delta = target - start
        dist = float(np.linalg.norm(delta))
        if mode == "side" or dist < 0.25:
            heading = h0 + angle_diff(h1, h0) * s
        else:
            travel = float(np.arctan2(delta[1], delta[0])) + (np.pi if mode == "backward" else 0.0)
            u = np.arange(1, n + 1) / n
            turn_in = min_jerk(np.clip(u / 0.3, 0, 1))
            turn_out = min_jerk(np.clip((u - 0.7) / 0.3, 0, 1))
            mid = h0 + angle_diff(travel, h0) * turn_in
            heading = mid + angle_diff(h1, travel) * turn_out
        if self.rel is not None:
            obj_pos, obj_rot = self._object_along(xy, heading)
        else:
            obj_pos, obj_rot = np.repeat(self.obj_pos[None], n, 0), np.repeat(self.obj_rot[None], n, 0)
        self._push(xy, heading, obj_pos, obj_rot, np.full(n, self.weight), phase)

    def engage(self, n: int, to_weight: float, phase: str) -> None:
        """Reach (to 1) or release (to 0): blend the hands between idle and the grasp."""
        n = max(int(n), 2)
        s = min_jerk(np.arange(1, n + 1) / n)
        w = self.weight + (to_weight - self.weight) * s
        xy = np.repeat(self.pelvis_xy[None], n, 0)
        hd = np.full(n, self.heading)
        if self.rel is not None:
            obj_pos, obj_rot = self._object_along(xy, hd)
        else:
            obj_pos, obj_rot = np.repeat(self.obj_pos[None], n, 0), np.repeat(self.obj_rot[None], n, 0)
        self._push(xy, hd, obj_pos, obj_rot, w, phase)

    def move_relative(self, n: int, d_pos=(0.0, 0.0, 0.0), rot=None, pivot=None, phase: str = "lift",
                      walk_to=None, final_heading=None, mode: str = "side") -> None:
        """Change the held object's relative pose: translate by ``d_pos`` (body frame) and/or rotate
        by ``rot`` (body frame) about ``pivot`` (a point in the body frame), optionally while walking."""
        assert self.rel is not None, "move_relative needs an attached object"
        n = max(int(n), 2)
        s = min_jerk(np.arange(1, n + 1) / n)
        R0, p0 = self.rel
        rot = np.eye(3) if rot is None else np.asarray(rot, float)
        pivot = p0 if pivot is None else np.asarray(pivot, float)
        dR = _slerp(np.eye(3), rot, s)
        R_rel = dR @ R0
        p_rel = np.einsum("nij,j->ni", dR, p0 - pivot) + pivot + np.asarray(d_pos, float)[None] * s[:, None]
        if walk_to is not None:
            start = self.pelvis_xy.copy()
            xy = start + (np.asarray(walk_to, float) - start)[None] * s[:, None]
            h1 = self.heading if final_heading is None else float(final_heading)
            hd = self.heading + angle_diff(h1, self.heading) * s
        else:
            xy = np.repeat(self.pelvis_xy[None], n, 0)
            hd = np.full(n, self.heading)
        obj_pos, obj_rot = self._object_along(xy, hd, R_rel, p_rel)
        self.rel = (R_rel[-1], p_rel[-1])
        self._push(xy, hd, obj_pos, obj_rot, np.full(n, self.weight), phase)

    def kick(self, side: int, n: int, impact_frac: float, impact_ankle: np.ndarray, direction: np.ndarray,
             slide_distance: float, spin: float) -> None:
        """A kick by foot ``side``; after the impact the object slides ``slide_distance`` and stops."""
        n = max(int(n), 6)
        t0 = self.length
        t_imp = t0 + int(round(impact_frac * n))
        self.kicks.append(Kick(side, t0, t_imp, t0 + n - 1, np.asarray(impact_ankle, float),
                               np.asarray(direction, float)))
        xy = np.repeat(self.pelvis_xy[None], n, 0)
        hd = np.full(n, self.heading)
        obj_pos = np.repeat(self.obj_pos[None], n, 0)
        obj_rot = np.repeat(self.obj_rot[None], n, 0)
        self._push(xy, hd, obj_pos, obj_rot, np.full(n, self.weight), "kick")
        # The slide itself runs over the kick's remaining frames and beyond (constant deceleration).
        self.slide_from(t_imp, direction, slide_distance, spin)

    def slide_from(self, t_imp: int, direction, distance: float, spin: float) -> None:
        v0 = np.sqrt(2 * 3.0 * distance)  # friction-like deceleration of 3 m/s^2
        stop = int(np.ceil(v0 / 3.0 * 30))
        self.slide = (t_imp, np.asarray(direction, float), distance, spin, stop)
        self._apply_slide()

    def _apply_slide(self) -> None:
        t_imp, direction, distance, spin, stop = self.slide
        base_pos = self.frames_obj_pos[t_imp - 1 if t_imp > 0 else 0].copy()
        base_rot = self.frames_obj_rot[t_imp - 1 if t_imp > 0 else 0].copy()
        for t in range(t_imp, self.length):
            u = min((t - t_imp + 1) / stop, 1.0)
            frac = 1 - (1 - u) ** 2
            self.frames_obj_pos[t] = base_pos + direction * distance * frac
            self.frames_obj_rot[t] = rot_z(spin * frac) @ base_rot
        self.obj_pos = np.array(self.frames_obj_pos[-1])
        self.obj_rot = np.array(self.frames_obj_rot[-1])
        self.slide_end = t_imp + stop

    def finish_slide(self) -> None:
        """Stand until a kicked object has stopped sliding."""
        end = self.slide_end
        if end > self.length:
            self.stand(end - self.length, "watch")
            self._apply_slide()

    # --------------------------------------------------------------- output
    def arrays(self) -> dict:
        return {
            "pelvis_xy": np.asarray(self.frames_xy, float),
            "heading": np.asarray(self.frames_heading, float),
            "obj_pos": np.asarray(self.frames_obj_pos, float),
            "obj_rot": np.asarray(self.frames_obj_rot, float),
            "weight": np.asarray(self.frames_weight, float),
            "grasp": list(self.frames_grasp),
        }


def tilt_rotation(axis_body: np.ndarray, angle: float) -> np.ndarray:
    """Rotation about a horizontal axis (body frame)."""
    return _axis_angle(axis_body, angle)


def orbit(tl: Timeline, center_xy, angle: float, n: int, phase: str = "turn") -> None:
    """Walk around ``center_xy`` by ``angle`` while holding the object: it turns about its own centre."""
    assert tl.rel is not None, "orbit needs an attached object"
    n = max(int(n), 2)
    s = min_jerk(np.arange(1, n + 1) / n)
    c = np.asarray(center_xy, float)
    a = angle * s
    R2 = np.stack([np.stack([np.cos(a), -np.sin(a)], -1), np.stack([np.sin(a), np.cos(a)], -1)], -2)
    xy = c + np.einsum("nij,j->ni", R2, tl.pelvis_xy - c)
    hd = tl.heading + a
    obj_pos, obj_rot = tl._object_along(xy, hd)
    tl._push(xy, hd, obj_pos, obj_rot, np.full(n, tl.weight), phase)
