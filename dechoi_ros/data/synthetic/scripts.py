"""Per-family scripts: the sequence of timeline segments for each action family.

A script sees the scene (object mesh and pose, the subject) and appends
segments to a :class:`~dechoi_ros.data.synthetic.timeline.Timeline`: walk to the
object, reach, grasp, manipulate, move it to a goal, release, step back.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from dechoi_ros.data.layout import FPS
from dechoi_ros.data.synthetic.ik import MODEL_TO_WORLD, heading_vectors, rot_x, rot_z
from dechoi_ros.data.synthetic.subjects import SubjectBody
from dechoi_ros.data.synthetic.timeline import Grasp, Timeline, orbit, tilt_rotation

#: How far a hand joint (middle-finger base) sits off the surface it holds.
HAND_CLEARANCE = 0.018


@dataclass
class Scene:
    body: SubjectBody
    mesh: trimesh.Trimesh
    obj_name: str
    grasp_range: tuple[float, float]  # scaled to this mesh
    rng: np.random.Generator

    @property
    def height(self) -> float:
        return float(self.mesh.bounds[1, 2])


def frames(seconds: float) -> int:
    return max(2, int(round(seconds * FPS)))


def extent_along(mesh: trimesh.Trimesh, obj_rot: np.ndarray, direction: np.ndarray) -> tuple[float, float]:
    """(min, max) of the object's vertices projected on a world floor direction, relative to its origin."""
    proj = (np.asarray(mesh.vertices) @ obj_rot.T) @ direction
    return float(proj.min()), float(proj.max())


def compute_grasp(scene: Scene, tl: Timeline, mode: str, grasp_z: float) -> Grasp:
    """Hand targets on the object surface (object frame) for the current body stance."""
    from dechoi_ros.objects.surface import closest_surface_points

    rng = scene.rng
    fw, left = heading_vectors(tl.heading)
    c = np.array([tl.obj_pos[0], tl.obj_pos[1], 0.0])
    lo_l, hi_l = extent_along(scene.mesh, tl.obj_rot, left)
    width = hi_l - lo_l
    spread = min(0.22, 0.32 * width) * rng.uniform(0.85, 1.0)
    up = np.array([0.0, 0.0, 1.0])
    lo_f, _ = extent_along(scene.mesh, tl.obj_rot, fw)
    if mode == "sides":
        # hold the sides a little towards the near half (people do not reach across the object)
        shift = fw * (0.4 * lo_f + rng.uniform(-0.03, 0.03))
        q = np.stack([c + left * 1.5 + shift + up * grasp_z, c - left * 1.5 + shift + up * grasp_z])
    elif mode == "near":
        q = np.stack([c - fw * 1.5 + left * spread + up * grasp_z, c - fw * 1.5 - left * spread + up * grasp_z])
    elif mode == "top_edge":
        top = scene.height
        base = c + fw * (lo_f - 0.2) + up * (top + 0.2)
        q = np.stack([base + left * spread, base - left * spread])
    else:
        raise ValueError(f"unknown grasp mode {mode}")
    local = (q - tl.obj_pos) @ tl.obj_rot  # world -> object frame (R^T (q - p))
    points, normals, _ = closest_surface_points(scene.mesh, local)
    if np.linalg.norm(points[0] - points[1]) < 0.15:
        # A thin pole: hold it with one hand higher than the other.
        local[0, 2] += 0.12
        local[1, 2] -= 0.12
        points, normals, _ = closest_surface_points(scene.mesh, local)
    return Grasp(points=points, normals=normals, mode=mode)


def grasp_mode(scene: Scene, tl: Timeline, preferred: str) -> str:
    _, left = heading_vectors(tl.heading)
    lo, hi = extent_along(scene.mesh, tl.obj_rot, left)
    if preferred == "sides" and hi - lo > 0.72:
        return "near"
    return preferred


def approach(scene: Scene, tl: Timeline, standoff: float, speed: float | None = None) -> None:
    """Walk to a stance facing the object, ``standoff`` metres from its near side."""
    rng = scene.rng
    to_obj = tl.obj_pos[:2] - tl.pelvis_xy
    ang = float(np.arctan2(to_obj[1], to_obj[0])) + rng.normal(0.0, 0.35)
    a = np.array([np.cos(ang), np.sin(ang), 0.0])
    lo, _ = extent_along(scene.mesh, tl.obj_rot, a)
    stance = tl.obj_pos[:2] - a[:2] * (-lo + standoff)
    dist = float(np.linalg.norm(stance - tl.pelvis_xy))
    speed = speed or rng.uniform(0.65, 0.95)
    mode = "forward" if dist > 0.35 else "side"
    tl.walk(stance, ang, frames(max(dist / speed, 0.7)), mode=mode, phase="approach")
    tl.stand(frames(rng.uniform(0.1, 0.35)))


def standoff_for(scene: Scene, grasp_z: float, base: float) -> float:
    """Further away for low grasps, so the knees of a squat stay clear of the object."""
    return base + 0.04 + 0.12 * float(np.clip(1.0 - grasp_z / 0.7, 0.0, 1.0))


def pick_grasp_z(scene: Scene, lo_frac: float = 0.0, hi_frac: float = 1.0) -> float:
    lo, hi = scene.grasp_range
    a, b = lo + (hi - lo) * lo_frac, lo + (hi - lo) * hi_frac
    return float(scene.rng.uniform(a, b))


def reach_and_grasp(scene: Scene, tl: Timeline, mode: str, grasp_z: float) -> None:
    tl.grasp = compute_grasp(scene, tl, grasp_mode(scene, tl, mode), grasp_z)
    tl.engage(frames(scene.rng.uniform(0.55, 0.85)), 1.0, "reach")
    tl.attach()


def release_and_back(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    tl.detach()
    tl.engage(frames(rng.uniform(0.45, 0.7)), 0.0, "release")
    tl.grasp = None
    fw, _ = heading_vectors(tl.heading)
    back = tl.pelvis_xy - fw[:2] * rng.uniform(0.25, 0.55)
    tl.walk(back, tl.heading + rng.normal(0, 0.15), frames(rng.uniform(0.8, 1.2)), mode="side", phase="step_back")
    tl.stand(frames(rng.uniform(0.2, 0.5)))


def carry_offsets(scene: Scene, tl: Timeline, hands_z: float) -> np.ndarray:
    """Body-frame translation that lifts the held object so the hands reach ``hands_z``,
    pulling it in towards the body while its near side stays clear of the torso."""
    grasp_world_z = float(np.mean(tl.grasp.points[:, 2]))
    dz = max(hands_z - grasp_world_z, 0.04)
    R_rel, p_rel = tl.rel
    verts = np.asarray(scene.mesh.vertices) @ R_rel.T + p_rel
    near = float(verts[:, 0].min())
    pull = float(np.clip(near - 0.24, 0.0, 0.15))
    return np.array([-pull, 0.0, dz])


def carry_goal(scene: Scene, tl: Timeline, lo: float, hi: float, max_turn: float = 1.6) -> tuple[np.ndarray, float]:
    rng = scene.rng
    ang = tl.heading + rng.uniform(-max_turn, max_turn)
    dist = rng.uniform(lo, hi)
    goal = tl.pelvis_xy + dist * np.array([np.cos(ang), np.sin(ang)])
    return goal, ang + rng.normal(0, 0.3)


# ------------------------------------------------------------------ families


def lift_move_put(scene: Scene, tl: Timeline, overhead: bool = False, with_approach: bool = True) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene)
    if with_approach:
        approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.16, 0.26)))
    reach_and_grasp(scene, tl, "sides", grasp_z)
    if overhead:
        head_z = scene.body.height_above_sole(15)
        off = carry_offsets(scene, tl, head_z + rng.uniform(0.35, 0.45))
        off[0] = -max(tl.rel[1][0] - 0.12, 0.0)
    else:
        off = carry_offsets(scene, tl, rng.uniform(0.85, 1.05))
    tl.move_relative(frames(rng.uniform(0.6, 0.9) + (0.8 if overhead else 0.0)), d_pos=off, phase="lift")
    goal, final = carry_goal(scene, tl, 0.8, 2.0 if not overhead else 1.3)
    speed = rng.uniform(0.6, 0.85)
    tl.walk(goal, final, frames(np.linalg.norm(goal - tl.pelvis_xy) / speed + 0.4), mode="forward", phase="carry")
    tl.stand(frames(rng.uniform(0.1, 0.3)))
    tl.move_relative(frames(rng.uniform(0.6, 0.9) + (0.9 if overhead else 0.0)), d_pos=-off, phase="put_down")
    release_and_back(scene, tl)


def pull_set_down(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene, 0.3, 1.0)
    approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.18, 0.28)))
    reach_and_grasp(scene, tl, "sides" if rng.uniform() < 0.6 else "top_edge", grasp_z)
    off = np.array([0.0, 0.0, rng.uniform(0.02, 0.06)])
    tl.move_relative(frames(0.4), d_pos=off, phase="lift")
    fw, left = heading_vectors(tl.heading)
    back = tl.pelvis_xy - fw[:2] * rng.uniform(0.6, 1.4) + left[:2] * rng.normal(0, 0.2)
    tl.walk(back, tl.heading + rng.normal(0, 0.25), frames(rng.uniform(1.5, 2.3)), mode="backward", phase="pull")
    tl.move_relative(frames(0.45), d_pos=-off, phase="set_down")
    release_and_back(scene, tl)


def lift_rotate_set_down(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene)
    approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.16, 0.26)))
    reach_and_grasp(scene, tl, "sides", grasp_z)
    off = carry_offsets(scene, tl, rng.uniform(0.85, 1.0))
    tl.move_relative(frames(rng.uniform(0.6, 0.85)), d_pos=off, phase="lift")
    angle = rng.choice([-1, 1]) * rng.uniform(0.8, 2.2)
    orbit(tl, tl.obj_pos[:2], angle, frames(abs(angle) / rng.uniform(0.9, 1.3) + 0.4), phase="rotate")
    tl.stand(frames(rng.uniform(0.1, 0.3)))
    tl.move_relative(frames(rng.uniform(0.6, 0.85)), d_pos=-off, phase="set_down")
    release_and_back(scene, tl)


def hold_turn(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene, 0.3, 1.0)
    approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.16, 0.26)))
    reach_and_grasp(scene, tl, "sides", grasp_z)
    angle = rng.choice([-1, 1]) * rng.uniform(0.6, 1.6)
    orbit(tl, tl.obj_pos[:2], angle, frames(abs(angle) / rng.uniform(0.7, 1.0) + 0.5), phase="turn")
    release_and_back(scene, tl)


def kick_object(scene: Scene, tl: Timeline, walk_back: bool = True) -> None:
    """Stand in front of the object and kick it; it slides away and stops."""
    from dechoi_ros.objects.surface import closest_surface_points

    rng = scene.rng
    body = scene.body
    approach(scene, tl, rng.uniform(0.36, 0.46))
    tl.stand(frames(rng.uniform(0.25, 0.45)))
    side = int(rng.integers(2))
    fw, left = heading_vectors(tl.heading)
    lateral = (1 if side == 0 else -1) * 0.09
    kick_z = rng.uniform(0.08, 0.16)
    q = np.array([*tl.pelvis_xy, 0.0]) + left * lateral + fw * 0.2 + np.array([0, 0, kick_z])
    local = (q[None] - tl.obj_pos) @ tl.obj_rot
    point, _, _ = closest_surface_points(scene.mesh, local)
    toe_world = tl.obj_rot @ point[0] + tl.obj_pos - fw * 0.025
    toe_world[2] = max(toe_world[2], body.toe_height + 0.02)
    G_foot = rot_z(tl.heading) @ MODEL_TO_WORLD @ rot_x(0.2 * np.sin(np.pi * 0.58))
    toe_off = body.rest_offsets[10 + side]
    ankle_at_impact = toe_world - G_foot @ toe_off
    direction = fw.copy()
    n = frames(rng.uniform(0.8, 1.05))
    tl.kick(side, n, 0.58, ankle_at_impact, direction, rng.uniform(0.25, 0.6), rng.normal(0.0, 0.3))
    tl.finish_slide()
    tl.stand(frames(rng.uniform(0.2, 0.4)))
    if walk_back:
        back = tl.pelvis_xy - fw[:2] * rng.uniform(0.2, 0.4)
        tl.walk(back, tl.heading, frames(rng.uniform(0.8, 1.1)), mode="side", phase="step_back")
        tl.stand(frames(rng.uniform(0.2, 0.5)))


def push(scene: Scene, tl: Timeline, then_pull: bool = False) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene, 0.4, 1.0)
    approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.26, 0.36)))
    reach_and_grasp(scene, tl, "near", grasp_z)
    fw, left = heading_vectors(tl.heading)
    ahead = tl.pelvis_xy + fw[:2] * rng.uniform(0.6, 1.4) + left[:2] * rng.normal(0, 0.15)
    speed = rng.uniform(0.45, 0.7)
    tl.walk(ahead, tl.heading + rng.normal(0, 0.15), frames(np.linalg.norm(ahead - tl.pelvis_xy) / speed + 0.3),
            mode="forward", phase="push")
    if then_pull:
        tl.stand(frames(rng.uniform(0.2, 0.4)))
        fw, left = heading_vectors(tl.heading)
        back = tl.pelvis_xy - fw[:2] * rng.uniform(0.5, 1.1)
        tl.walk(back, tl.heading + rng.normal(0, 0.1), frames(rng.uniform(1.3, 2.0)), mode="backward", phase="pull")
    release_and_back(scene, tl)


def kick_lift_carry(scene: Scene, tl: Timeline) -> None:
    kick_object(scene, tl, walk_back=False)
    lift_move_put(scene, tl)


def tilt(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    grasp_z = pick_grasp_z(scene, 0.5, 1.0)
    approach(scene, tl, standoff_for(scene, grasp_z, rng.uniform(0.2, 0.3)))
    reach_and_grasp(scene, tl, "sides" if scene.height > 0.7 else "top_edge", grasp_z)
    R_rel, p_rel = tl.rel
    verts = np.asarray(scene.mesh.vertices) @ R_rel.T + p_rel
    pivot = np.array([verts[:, 0].min(), p_rel[1], 0.0])  # near bottom edge (body frame)
    angle = rng.uniform(0.2, 0.4)
    rot = tilt_rotation(np.array([0.0, 1.0, 0.0]), -angle)
    tl.move_relative(frames(rng.uniform(0.7, 1.0)), rot=rot, pivot=pivot, phase="tilt")
    tl.stand(frames(rng.uniform(0.2, 0.5)))
    tl.move_relative(frames(rng.uniform(0.7, 1.0)), rot=rot.T, pivot=pivot, phase="untilt")
    release_and_back(scene, tl)


def drag_edge(scene: Scene, tl: Timeline) -> None:
    rng = scene.rng
    grasp_z = scene.height
    approach(scene, tl, standoff_for(scene, min(grasp_z, 0.7), rng.uniform(0.2, 0.3)))
    reach_and_grasp(scene, tl, "top_edge", grasp_z)
    R_rel, p_rel = tl.rel
    verts = np.asarray(scene.mesh.vertices) @ R_rel.T + p_rel
    pivot = np.array([verts[:, 0].max(), p_rel[1], 0.0])  # far bottom edge (body frame)
    angle = rng.uniform(0.2, 0.35)
    rot = tilt_rotation(np.array([0.0, 1.0, 0.0]), angle)
    tl.move_relative(frames(rng.uniform(0.6, 0.9)), rot=rot, pivot=pivot, phase="raise_edge")
    fw, _ = heading_vectors(tl.heading)
    back = tl.pelvis_xy - fw[:2] * rng.uniform(0.5, 1.1)
    tl.walk(back, tl.heading + rng.normal(0, 0.1), frames(rng.uniform(1.4, 2.0)), mode="backward", phase="drag")
    tl.move_relative(frames(rng.uniform(0.6, 0.9)), rot=rot.T, pivot=pivot, phase="lower_edge")
    release_and_back(scene, tl)


SCRIPTS = {
    "lift_move_put": lift_move_put,
    "pull_set_down": pull_set_down,
    "lift_rotate_set_down": lift_rotate_set_down,
    "kick": kick_object,
    "push": push,
    "push_pull": lambda s, t: push(s, t, then_pull=True),
    "kick_lift_carry": kick_lift_carry,
    "hold_turn": hold_turn,
    "lift_overhead_carry": lambda s, t: lift_move_put(s, t, overhead=True),
    "tilt": tilt,
    "drag_edge": drag_edge,
}
