"""Physical sanity checks of a sequence (run on every generated one; failures are regenerated).

Each check measures something a person doing the task would satisfy:

- ``fk``: FK of the stored SMPL-X parameters reproduces the generated joints.
- ``foot_skate``: feet at floor level barely slide (mean horizontal speed of an
  ankle/toe joint while it is within 2.5 cm of its standing height).
- ``foot_floor``: in every frame the lower foot touches the floor (joint heights
  match the standing foot geometry within a few cm), no foot goes below it, and
  no joint at all is under the floor.
- ``hands``: in contact frames both hand joints are within 5 cm of the surface.
- ``object_support``: the object never goes below the floor and, when not held,
  rests on it.
- ``penetration``: no skeleton point (joints and points along the bones) is
  deeper than 4 cm inside the object (exact signed distance, libigl).
- ``smooth``: bounded joint acceleration and rotation speed (no popping).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dechoi_ros.body.skeleton import PARENTS
from dechoi_ros.data.layout import FPS

THRESHOLDS = {
    "fk_error": 2e-3,          # m
    "foot_skate": 0.06,        # m/s, mean over floor-level frames
    "foot_hover": 0.035,       # m, the lower foot above its standing height
    "foot_below": 0.03,        # m
    "body_below": 0.0,         # m, any joint below the floor
    "hand_distance": 0.05,     # m
    "object_below": 0.01,      # m
    "object_float": 0.015,     # m, lowest point of an unheld object above the floor
    "penetration": 0.04,       # m
    "acceleration": 70.0,      # m/s^2
    "rotation_speed": 15.0,    # rad/s
}
FOOT_JOINTS = ((7, 10), (8, 11))  # (ankle, toe) left, right


@dataclass
class CheckResult:
    metrics: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures

    def fail(self, name: str, value: float, limit: float, more: str = "") -> None:
        self.failures.append(f"{name}={value:.4f} (limit {limit:g}){more}")


def record_joints(record: dict) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (T, 24, 3) and global rotations by FK of a record's SMPL-X parameters."""
    from dechoi_ros.body.kinematics import forward_kinematics, smplx_params_to_local

    local = smplx_params_to_local(np.asarray(record["root_orient"], np.float64),
                                  np.asarray(record["pose_body"], np.float64))
    root = np.asarray(record["trans"], np.float64) - np.asarray(record["trans2joint"], np.float64).reshape(3)
    return forward_kinematics(local, root, np.asarray(record["rest_offsets"], np.float64))


def bone_points(joints: np.ndarray, per_bone: int = 3) -> np.ndarray:
    """Joints plus ``per_bone`` evenly spaced points on every bone: (T, 24 + 23 * per_bone, 3)."""
    parents = np.array(PARENTS[1:])
    child = joints[:, 1:]
    par = joints[:, parents]
    fr = (np.arange(1, per_bone + 1) / (per_bone + 1))[None, None, :, None]
    pts = par[:, :, None] + (child - par)[:, :, None] * fr
    return np.concatenate([joints, pts.reshape(len(joints), -1, 3)], axis=1)


def check_sequence(record: dict, mesh, joints: np.ndarray | None = None,
                   foot_heights: tuple[float, float] | None = None, thresholds: dict | None = None,
                   frame_step: int = 3, fast_fail: bool = False) -> CheckResult:
    """Run every check on a record (its object mesh in the object frame).

    ``joints`` are the generated joints (checked against FK of the stored
    parameters); ``foot_heights`` the standing (ankle, toe) heights above the
    floor of this subject (default: from the body model via the record's betas).
    """
    from dechoi_ros.objects.sdf import signed_distance

    th = {**THRESHOLDS, **(thresholds or {})}
    res = CheckResult()
    fk_joints, fk_rot = record_joints(record)
    if joints is not None:
        err = float(np.abs(fk_joints - joints).max())
        res.metrics["fk_error"] = err
        if err > th["fk_error"]:
            res.fail("fk_error", err, th["fk_error"])
    J = fk_joints
    T = len(J)
    if foot_heights is None:
        foot_heights = standing_foot_heights(np.asarray(record["betas"]).reshape(-1))
    ankle_h, toe_h = foot_heights
    # Feet.
    skates = []
    excess = np.zeros((T, 2))
    for s, (ankle, toe) in enumerate(FOOT_JOINTS):
        ex_a = J[:, ankle, 2] - ankle_h
        ex_t = J[:, toe, 2] - toe_h
        excess[:, s] = np.minimum(ex_a, ex_t)
        for joint, ex in ((ankle, ex_a), (toe, ex_t)):
            low = (ex[:-1] < 0.025) & (ex[1:] < 0.025)
            speed = np.linalg.norm(np.diff(J[:, joint, :2], axis=0), axis=-1) * FPS
            if low.any():
                skates.append(float(speed[low].mean()))
    skate = max(skates) if skates else 0.0
    res.metrics["foot_skate"] = skate
    if skate > th["foot_skate"]:
        res.fail("foot_skate", skate, th["foot_skate"])
    lower = excess.min(axis=1)
    hover = float(lower.max())
    below = float(-excess.min())
    res.metrics["foot_hover"] = hover
    res.metrics["foot_below"] = below
    if hover > th["foot_hover"]:
        res.fail("foot_hover", hover, th["foot_hover"], f" at frame {int(lower.argmax())}")
    if below > th["foot_below"]:
        res.fail("foot_below", below, th["foot_below"])
    # No part of the skeleton under the floor (knees of a too-deep squat, a sitting pelvis).
    body_below = float(max(0.0, -J[..., 2].min()))
    res.metrics["body_below"] = body_below
    if body_below > th["body_below"]:
        res.fail("body_below", body_below, th["body_below"], f" joint {int(J[..., 2].min(0).argmin())}")
    # Object pose and support.
    R = np.asarray(record["obj_rot"], np.float64)
    p = np.asarray(record["obj_trans"], np.float64).reshape(-1, 3)
    scale = np.asarray(record["obj_scale"], np.float64).reshape(-1)
    verts = np.asarray(mesh.vertices, np.float64)
    world = scale[:, None, None] * np.einsum("tij,vj->tvi", R, verts) + p[:, None]
    lowest = world[:, :, 2].min(axis=1)
    contact = np.asarray(record.get("contact", np.zeros(T, bool)), bool)
    res.metrics["object_below"] = float(-lowest.min())
    if -lowest.min() > th["object_below"]:
        res.fail("object_below", float(-lowest.min()), th["object_below"], f" at frame {int(lowest.argmin())}")
    free = ~contact
    floating = float(lowest[free].max()) if free.any() else 0.0
    res.metrics["object_float"] = floating
    if floating > th["object_float"]:
        frame = int(np.flatnonzero(free)[lowest[free].argmax()])
        res.fail("object_float", floating, th["object_float"], f" at frame {frame}")

    def to_object(points: np.ndarray, frames: np.ndarray) -> np.ndarray:
        rel = points - p[frames, None]
        return np.einsum("tji,tvj->tvi", R[frames], rel) / scale[frames, None, None]

    # Hands on the object while in contact.
    if contact.any():
        frames = np.flatnonzero(contact)
        hands = to_object(J[frames][:, [22, 23]], frames)
        dist = np.abs(signed_distance(mesh, hands.reshape(-1, 3))).reshape(-1, 2) * scale[frames, None]
        worst = float(dist.max())
        res.metrics["hand_distance"] = worst
        res.metrics["hand_distance_mean"] = float(dist.mean())
        if worst > th["hand_distance"]:
            res.fail("hand_distance", worst, th["hand_distance"], f" at frame {int(frames[dist.max(1).argmax()])}")
    else:
        res.metrics["hand_distance"] = 0.0
    # Smoothness.
    acc = np.linalg.norm(np.diff(J, n=2, axis=0), axis=-1) * FPS ** 2 if T > 2 else np.zeros((1, 24))
    res.metrics["acceleration"] = float(acc.max())
    if acc.max() > th["acceleration"]:
        j = int(np.unravel_index(acc.argmax(), acc.shape)[1])
        res.fail("acceleration", float(acc.max()), th["acceleration"], f" joint {j}")
    rel = np.einsum("tjki,tjkl->tjil", fk_rot[:-1, :22], fk_rot[1:, :22])
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    rot_speed = float(np.arccos(cos).max()) * FPS if T > 1 else 0.0
    res.metrics["rotation_speed"] = rot_speed
    if rot_speed > th["rotation_speed"]:
        res.fail("rotation_speed", rot_speed, th["rotation_speed"])
    # Penetration of the skeleton into the object (the costly check: skipped once something failed).
    if res.failures and fast_fail:
        return res
    frames = np.arange(0, T, frame_step)
    pts = to_object(bone_points(J[frames], per_bone=2), frames)
    sd = signed_distance(mesh, pts.reshape(-1, 3)).reshape(len(frames), -1) * scale[frames, None]
    depth = float(max(0.0, -sd.min()))
    res.metrics["penetration"] = depth
    if depth > th["penetration"]:
        res.fail("penetration", depth, th["penetration"], f" at frame {int(frames[sd.min(1).argmin()])}")
    return res


_FOOT_CACHE: dict = {}


def standing_foot_heights(betas: np.ndarray) -> tuple[float, float]:
    """(ankle, toe) joint heights above the floor for a body standing in the rest pose."""
    key = tuple(np.round(np.asarray(betas, float), 6))
    if key not in _FOOT_CACHE:
        from dechoi_ros.data.synthetic.subjects import body_from_betas

        body = body_from_betas(np.asarray(betas, float))
        _FOOT_CACHE[key] = (body.ankle_height, body.toe_height)
    return _FOOT_CACHE[key]
