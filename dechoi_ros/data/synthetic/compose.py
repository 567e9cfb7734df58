"""One synthetic sequence end to end: spec -> timeline -> feet, lean, hands -> pose -> record.

The body follows the timeline: feet from the footstep planner, the pelvis
height bounded by what the legs can reach, the torso lean and squat chosen so
that the shoulders can reach the hand targets, arms by IK onto the grasp
points (or swinging at the sides while walking). The pose is stored as SMPL-X
parameters whose forward kinematics reproduce the generated joints.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from dechoi_ros.data.synthetic.families import FAMILY_BY_NAME
from dechoi_ros.data.synthetic.ik import heading_vectors, normalize, rot_z
from dechoi_ros.data.synthetic.locomotion import FeetTrack, plan_feet
from dechoi_ros.data.synthetic.posing import Controls, hand_rotation, pose_body
from dechoi_ros.data.synthetic.scripts import HAND_CLEARANCE, SCRIPTS, Scene
from dechoi_ros.data.synthetic.subjects import SubjectBody, subject_body
from dechoi_ros.data.synthetic.timeline import Timeline

MIN_FRAMES = 120
MAX_FRAMES = 330
LEAN_GRID = np.linspace(-0.1, 1.1, 25)
SQUAT_GRID = np.linspace(0.0, 0.45, 19)


@dataclass(frozen=True)
class SequenceSpec:
    """What a sequence is about; the motion details come from ``motion_seed``."""

    index: int
    seq_name: str
    subject: int
    family: str
    obj_name: str
    style: str
    variation_seed: int | None
    text: str
    motion_seed: tuple

    @property
    def mesh_stem(self) -> str:
        tag = "" if self.style == "train" else f"_{self.style}"
        var = "" if self.variation_seed is None else f"_v{self.variation_seed:02d}"
        return f"{self.obj_name}{tag}{var}"


@dataclass
class Generated:
    record: dict
    joints: np.ndarray        # (T, 24, 3) generated joint positions
    global_rot: np.ndarray    # (T, 24, 3, 3)
    feet: FeetTrack
    phases: list


def object_mesh(spec: SequenceSpec):
    from dechoi_ros.objects.catalog import make_object

    return make_object(spec.obj_name, spec.style, spec.variation_seed)


def build_timeline(spec: SequenceSpec, body: SubjectBody, mesh, rng: np.random.Generator) -> Timeline:
    from dechoi_ros.objects.catalog import object_spec

    ospec = object_spec(spec.obj_name)
    h_scale = float(mesh.bounds[1, 2]) / ospec.nominal_extents[2]
    lo, hi = ospec.grasp_height_range
    grasp_range = (lo * h_scale, min(hi * h_scale, float(mesh.bounds[1, 2]) - 0.01))
    obj_xy = rng.uniform(-1.0, 1.0, size=2)
    obj_rot = rot_z(rng.uniform(-np.pi, np.pi))
    start_ang = rng.uniform(-np.pi, np.pi)
    start_dist = rng.uniform(0.9, 2.2)
    start_xy = obj_xy + start_dist * np.array([np.cos(start_ang), np.sin(start_ang)])
    heading = start_ang + np.pi + rng.normal(0.0, 0.6)
    tl = Timeline(pelvis_xy=start_xy, heading=heading, obj_pos=np.array([*obj_xy, 0.0]), obj_rot=obj_rot)
    tl.stand(int(rng.integers(4, 16)), "start")
    scene = Scene(body=body, mesh=mesh, obj_name=spec.obj_name, grasp_range=grasp_range, rng=rng)
    SCRIPTS[spec.family](scene, tl)
    if tl.length < MIN_FRAMES:
        tl.stand(MIN_FRAMES - tl.length, "end")
    if tl.length > MAX_FRAMES:
        raise ValueError(f"timeline of {tl.length} frames exceeds {MAX_FRAMES}")
    return tl


@lru_cache(maxsize=32)
def shoulder_table(subject: int) -> np.ndarray:
    """Shoulder positions relative to the pelvis (body frame: forward, left, up) per lean angle: (L, 2, 3)."""
    body = subject_body(subject)
    n = len(LEAN_GRID)
    c = _neutral_controls(body, n)
    c.spine_pitch = LEAN_GRID.copy()
    P, _ = pose_body(body, c)
    return P[:, [16, 17]] - P[:, None, 0]


def _neutral_controls(body: SubjectBody, n: int) -> Controls:
    z = np.zeros(n)
    ankles = np.zeros((n, 2, 3))
    ankles[:, 0] = [0.0, 0.1, -0.8]
    ankles[:, 1] = [0.0, -0.1, -0.8]
    hands = np.zeros((n, 2, 3))
    hands[:, 0] = [0.0, 0.3, -0.4]
    hands[:, 1] = [0.0, -0.3, -0.4]
    eye = np.broadcast_to(np.eye(3), (n, 2, 3, 3)).copy()
    pole = np.broadcast_to(np.array([-1.0, 0.0, 0.0]), (n, 2, 3)).copy()
    return Controls(pelvis=np.zeros((n, 3)), heading=z.copy(), spine_pitch=z.copy(), spine_yaw=z.copy(),
                    head_pitch=z.copy(), ankles=ankles, foot_yaw=np.zeros((n, 2)), foot_pitch=np.zeros((n, 2)),
                    hands=hands, wrist_rot=eye, elbow_pole=pole)


def choose_lean_and_squat(body: SubjectBody, targets_body: np.ndarray, weight: np.ndarray,
                          stand_z: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame torso lean and squat (pelvis drop) that bring the shoulders within reach of the hands.

    ``targets_body`` (T, 2, 3): hand targets relative to the pelvis floor point in the body frame.
    A grid search per frame (cheap, vectorised), then temporal smoothing.
    """
    T = len(weight)
    lean, squat = np.zeros(T), np.zeros(T)
    active = weight > 1e-3
    if active.any():
        lean[active], squat[active] = _grid_search(body, targets_body[active], weight[active], stand_z)
    return gaussian_filter1d(lean, 2.5), gaussian_filter1d(squat, 2.5)


def _grid_search(body: SubjectBody, targets_body: np.ndarray, weight: np.ndarray,
                 stand_z: float) -> tuple[np.ndarray, np.ndarray]:
    table = shoulder_table(body.subject)                          # (L, 2, 3)
    reach = body.arm_reach
    pel_z = stand_z - SQUAT_GRID                                  # (S,)
    sh = table[None, :, None] + np.array([0, 0, 1.0])[None, None, None, None] * pel_z[None, None, :, None, None]
    # sh: (1, L, S, 2, 3); targets (T, 1, 1, 2, 3)
    dist = np.linalg.norm(targets_body[:, None, None] - sh, axis=-1)  # (T, L, S, 2)
    far = np.maximum(dist - 0.9 * reach, 0.0)
    near = np.maximum(0.3 * reach - dist, 0.0)
    reach_cost = (400.0 * far ** 2 + 20.0 * near ** 2).sum(-1)     # (T, L, S)
    reg = 0.6 * LEAN_GRID[:, None] ** 2 + 4.0 * SQUAT_GRID[None, :] ** 2
    cost = weight[:, None, None] * reach_cost + reg[None]
    flat = cost.reshape(len(cost), -1).argmin(-1)
    li, si = np.unravel_index(flat, cost.shape[1:])
    return LEAN_GRID[li], SQUAT_GRID[si]


def pelvis_heights(body: SubjectBody, desired: np.ndarray, pelvis_xy: np.ndarray, heading: np.ndarray,
                   pelvis_pitch: np.ndarray, ankles: np.ndarray) -> np.ndarray:
    """The desired pelvis height, lowered wherever the legs could not otherwise reach the ankle targets."""
    from dechoi_ros.data.synthetic.ik import body_rotation, rot_x

    G0 = body_rotation(heading) @ rot_x(pelvis_pitch)
    bound = np.full(len(desired), np.inf)
    for side, (hip, knee, ankle) in enumerate(((1, 4, 7), (2, 5, 8))):
        hip_off = np.einsum("tij,j->ti", G0, body.rest_offsets[hip])
        hip_xy = pelvis_xy + hip_off[:, :2]
        horiz = np.linalg.norm(ankles[:, side, :2] - hip_xy, axis=-1)
        length = 0.985 * (body.bone(knee) + body.bone(ankle))
        vert = np.sqrt(np.maximum(length ** 2 - horiz ** 2, 0.0))
        bound = np.minimum(bound, ankles[:, side, 2] + vert - hip_off[:, 2])
    z = np.minimum(desired, bound)
    z = gaussian_filter1d(minimum_filter1d(z, 9), 2.0)
    return np.minimum(z, bound)


def animate(spec: SequenceSpec, body: SubjectBody, mesh, tl: Timeline, rng: np.random.Generator):
    a = tl.arrays()
    T = len(a["pelvis_xy"])
    pelvis_xy = a["pelvis_xy"]
    heading = gaussian_filter1d(np.unwrap(a["heading"]), 1.5)
    weight = a["weight"]
    feet = plan_feet(body, pelvis_xy, heading, rng, tl.kicks)
    fw, left = heading_vectors(heading)
    up = np.array([0.0, 0.0, 1.0])
    # Grasp targets in the world for every frame that has a grasp.
    grasp_pts = np.zeros((T, 2, 3))
    grasp_nrm = np.zeros((T, 2, 3))
    has = np.array([g is not None for g in a["grasp"]])
    for t in np.flatnonzero(has):
        g = a["grasp"][t]
        R, p = a["obj_rot"][t], a["obj_pos"][t]
        grasp_pts[t] = (g.points + HAND_CLEARANCE * g.normals) @ R.T + p
        grasp_nrm[t] = g.normals @ R.T
    weight = np.where(has, weight, 0.0)
    stand_z = body.pelvis_height - rng.uniform(0.01, 0.025)
    rel = grasp_pts - np.concatenate([pelvis_xy, np.zeros((T, 1))], 1)[:, None]
    Rb_T = np.swapaxes(rot_z(heading), -1, -2)
    targets_body = np.einsum("tij,tsj->tsi", Rb_T, rel)
    lean, squat = choose_lean_and_squat(body, targets_body, weight, stand_z)
    lean = lean + 0.04 + 0.02 * gaussian_filter1d(rng.normal(size=T), 12) * 10
    pelvis_pitch = 0.3 * lean
    z = pelvis_heights(body, stand_z - squat, pelvis_xy, heading, pelvis_pitch, feet.ankles)
    pelvis = np.concatenate([pelvis_xy, z[:, None]], axis=1)
    # Shoulders for the idle arm targets (the torso does not depend on the arms).
    table = shoulder_table(body.subject)
    sh_body = np.stack([np.stack([np.interp(lean, LEAN_GRID, table[:, s, k]) for k in range(3)], -1)
                        for s in (0, 1)], 1)  # (T, 2, 3)
    sh_world = np.einsum("tij,tsj->tsi", rot_z(heading), sh_body) + pelvis[:, None]
    reach = body.arm_reach
    hands = np.zeros((T, 2, 3))
    wrist = np.zeros((T, 2, 3, 3))
    poles = np.zeros((T, 2, 3))
    from dechoi_ros.body.rotations import slerp_matrices

    for s in (0, 1):
        sign = 1.0 if s == 0 else -1.0
        out = left * sign
        step = np.einsum("ti,ti->t", feet.ankles[:, 1 - s] - feet.ankles[:, s], fw)
        swing = np.clip(0.3 * step, -0.16, 0.16)
        idle = sh_world[:, s] - up * 0.9 * reach + fw * (0.05 + swing[:, None]) + out * 0.07
        idle_rot = hand_rotation(body, s, normalize(-up + 0.25 * fw), -out)
        if has.any():
            n = grasp_nrm[:, s]
            palm = np.where(has[:, None], -n, -out)
            # Fingers continue the arm (shoulder -> hand) bent a little forward-down, so the
            # wrist sits between shoulder and hand and the arm does not over-reach.
            along = normalize(grasp_pts[:, s] - sh_world[:, s])

            def perp(v):
                return v - np.sum(v * palm, -1, keepdims=True) * palm

            # Mostly along the arm, a little forward-down (close to the idle hand, so the idle->grasp
            # interpolation stays far from a half turn); the forward-down nudge keeps it defined when
            # the arm points straight into the surface (pushing).
            fingers = perp(0.7 * along + 0.3 * (fw - 0.4 * up)) + 0.15 * perp(fw - up)
            grasp_rot = hand_rotation(body, s, normalize(fingers), palm)
            wrist[:, s] = slerp_matrices(idle_rot, grasp_rot, weight)
        else:
            wrist[:, s] = idle_rot
        w = weight[:, None]
        # Reach along an arc (forward bulge mid-way) so the hand never passes through the shoulder.
        bulge = (np.sin(np.pi * weight) * 0.15)[:, None] * fw
        hands[:, s] = (1 - w) * idle + w * np.where(has[:, None], grasp_pts[:, s], idle) + bulge
        idle_pole = normalize(-fw + 0.3 * out - 0.2 * up)
        grasp_pole = normalize(-0.35 * fw - 0.85 * up + 0.4 * out)
        poles[:, s] = normalize((1 - w) * idle_pole + w * grasp_pole)
    # Head looks at the object (or ahead while walking far from it).
    head_z = z + 0.65
    obj_c = a["obj_pos"] + np.array([0, 0, 0.5 * float(mesh.bounds[1, 2])])
    horiz = np.maximum(np.linalg.norm(obj_c[:, :2] - pelvis_xy, axis=-1), 0.3)
    head_pitch = gaussian_filter1d(np.clip(np.arctan2(head_z - obj_c[:, 2], horiz), -0.2, 0.9) * 0.7, 3)
    controls = Controls(pelvis=pelvis, heading=heading, spine_pitch=lean, spine_yaw=np.zeros(T),
                        head_pitch=head_pitch, ankles=feet.ankles, foot_yaw=feet.yaw, foot_pitch=feet.pitch,
                        hands=hands, wrist_rot=wrist, elbow_pole=poles, pelvis_pitch=pelvis_pitch)
    P, G = pose_body(body, controls)
    return P, G, feet, weight


def to_record(spec: SequenceSpec, body: SubjectBody, P: np.ndarray, G: np.ndarray, tl: Timeline,
              weight: np.ndarray) -> dict:
    from dechoi_ros.body.kinematics import global_to_local_rotations, local_to_smplx_params

    local = global_to_local_rotations(G[:, :22])
    root_orient, pose_body_aa = local_to_smplx_params(local)
    a = tl.arrays()
    T = len(P)
    return {
        "seq_name": spec.seq_name,
        "betas": body.betas[None].astype(np.float32),
        "gender": body.gender,
        "trans": (P[:, 0] + body.trans2joint).astype(np.float32),
        "root_orient": root_orient.astype(np.float32),
        "pose_body": pose_body_aa.astype(np.float32),
        "rest_offsets": body.rest_offsets.astype(np.float32),
        "trans2joint": body.trans2joint.astype(np.float32),
        "obj_trans": a["obj_pos"][:, :, None].astype(np.float32),
        "obj_rot": a["obj_rot"].astype(np.float32),
        "obj_scale": np.ones(T, dtype=np.float32),
        "obj_name": spec.obj_name,
        "text": spec.text,
        "obj_mesh": spec.mesh_stem,
        "obj_style": spec.style,
        "obj_variation_seed": -1 if spec.variation_seed is None else int(spec.variation_seed),
        "family": spec.family,
        "contact": weight >= 0.99,
    }


def generate_sequence(spec: SequenceSpec, attempt: int = 0) -> Generated:
    """Generate one sequence (deterministic by spec and attempt)."""
    if spec.family not in FAMILY_BY_NAME:
        raise ValueError(f"unknown family {spec.family}")
    rng = np.random.default_rng([*spec.motion_seed, attempt])
    body = subject_body(spec.subject)
    mesh = object_mesh(spec)
    tl = build_timeline(spec, body, mesh, rng)
    P, G, feet, weight = animate(spec, body, mesh, tl, rng)
    record = to_record(spec, body, P, G, tl, weight)
    return Generated(record=record, joints=P, global_rot=G, feet=feet, phases=tl.phases)
