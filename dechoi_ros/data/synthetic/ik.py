"""Analytic inverse kinematics on the 24-joint skeleton, vectorised over frames.

Every limb segment gets its global rotation from two directions: where the bone
must point (``d``, world) and a reference direction perpendicular-ish to it that
fixes the twist (``p``, world; the knee/elbow pole). The rest bone offset ``u``
and a rest reference ``r`` (both in the SMPL-X model frame) give the matching
rest frame, so ``G = F(d, p) @ E(u, r)^T`` maps the rest bone exactly onto the
wanted direction: forward kinematics of these rotations lands on the targets.
"""
from __future__ import annotations

import numpy as np

EPS = 1e-9


def normalize(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), EPS)


def orthonormal_frame(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Columns ``[e1, e2, e3]``: e1 along d, e2 the part of p perpendicular to d, e3 = e1 x e2."""
    d = np.broadcast_to(d, np.broadcast_shapes(d.shape, p.shape))
    p = np.broadcast_to(p, d.shape)
    e1 = normalize(d)
    p_perp = p - np.sum(p * e1, axis=-1, keepdims=True) * e1
    # Fall back to any perpendicular when p is (nearly) parallel to d.
    bad = np.linalg.norm(p_perp, axis=-1) < 1e-6
    if np.any(bad):
        alt = np.where(np.abs(e1[..., 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        alt_perp = alt - np.sum(alt * e1, axis=-1, keepdims=True) * e1
        p_perp = np.where(bad[..., None], alt_perp, p_perp)
    e2 = normalize(p_perp)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)


def aim_rotation(u_model: np.ndarray, r_model: np.ndarray, d_world: np.ndarray, p_world: np.ndarray) -> np.ndarray:
    """Global rotation taking the rest bone ``u`` (model frame) onto ``d`` with ``r`` turned towards ``p``."""
    rest = orthonormal_frame(np.asarray(u_model, float), np.asarray(r_model, float))
    want = orthonormal_frame(d_world, p_world)
    return want @ np.swapaxes(rest, -1, -2)


def two_bone_positions(root: np.ndarray, target: np.ndarray, l1: float, l2: float, pole: np.ndarray,
                       max_stretch: float = 0.9995) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Middle-joint and end positions of a two-bone chain reaching for ``target``, and the bend-plane normal.

    The chain bends towards ``pole``; out-of-reach targets are clamped onto the
    reachable shell along the root->target line (the end then misses by the
    excess, which the physical checks catch). Use :func:`bend_reference` with the
    normal to twist the bones continuously (a pole-based twist flips when a bone
    lines up with the pole).
    """
    to_t = target - root
    dist = np.linalg.norm(to_t, axis=-1, keepdims=True)
    d = to_t / np.maximum(dist, EPS)
    lo, total = abs(l1 - l2) + 1e-4, l1 + l2
    # Soft reach limit: near full extension the elbow/knee position is infinitely sensitive to the
    # target distance (d sin/d cos -> inf), so distances beyond 92 % approach the limit smoothly.
    knee = 0.92 * total
    span = (max_stretch - 0.92) * total
    soft = knee + span * (1.0 - np.exp(-(dist - knee) / span))
    dist_c = np.clip(np.where(dist > knee, soft, dist), lo, total * max_stretch)
    cos_a = np.clip((l1 ** 2 + dist_c ** 2 - l2 ** 2) / (2 * l1 * dist_c), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a ** 2)
    frame = orthonormal_frame(d, pole)
    bend = frame[..., :, 1]
    mid = root + l1 * (cos_a * d + sin_a * bend)
    end = root + dist_c * d
    return mid, end, frame[..., :, 2]


def bend_reference(normal: np.ndarray, bone_dir: np.ndarray) -> np.ndarray:
    """The in-plane direction perpendicular to a bone (well defined for any bend angle)."""
    return np.cross(normal, normalize(bone_dir))


def rot_x(angle) -> np.ndarray:
    """Rotation about the model x axis (the body's left axis): positive pitches the top forward (+z)."""
    a = np.asarray(angle, float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(angle) -> np.ndarray:
    """Rotation about the model y axis (the body's up axis): positive turns the front towards +x (left)."""
    a = np.asarray(angle, float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(angle) -> np.ndarray:
    """Rotation about the z axis (world up; the model's forward axis)."""
    a = np.asarray(angle, float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


#: Model frame (y up, facing +z) -> world frame (z up) for a body facing world +x.
MODEL_TO_WORLD = rot_z(np.pi / 2) @ rot_x(np.pi / 2)


def body_rotation(heading) -> np.ndarray:
    """Global rotation of an upright body facing ``(cos h, sin h, 0)`` in the z-up world."""
    return rot_z(heading) @ MODEL_TO_WORLD


def heading_vectors(heading) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) unit vectors in the floor plane for headings ``[...]``."""
    h = np.asarray(heading, float)
    fw = np.stack([np.cos(h), np.sin(h), np.zeros_like(h)], -1)
    left = np.stack([-np.sin(h), np.cos(h), np.zeros_like(h)], -1)
    return fw, left
