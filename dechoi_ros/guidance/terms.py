"""Differentiable pieces of the guidance loss, batched over (B, T) and all in metres.

The body is placed by forward kinematics of the predicted *global* 6D rotations:
joint ``i`` sits at its parent plus the parent's global rotation applied to the
rest offset ``i``. That is the same chain :func:`dechoi_ros.body.kinematics.forward_kinematics`
runs on local rotations (the product of the locals is the global rotation), so it
gives the body-model joints the evaluation judges, without the local conversion.
"""
from __future__ import annotations

import math

import roma
import torch
import torch.nn.functional as F

from dechoi_ros.body.skeleton import (HAND_JOINTS, LEFT_ANKLE, LEFT_TOE, NUM_JOINTS, NUM_ROT_JOINTS, PARENTS,
                                      RIGHT_ANKLE, RIGHT_TOE)
from dechoi_ros.data.layout import JOINT_POS, JOINT_ROT6D, OBJ_POS, OBJ_ROT, ROOT_POS
from dechoi_ros.errors import DechoiError

TOES = (LEFT_TOE, RIGHT_TOE)
ANKLES = (LEFT_ANKLE, RIGHT_ANKLE)
_TOES_ANKLES = torch.tensor(TOES + ANKLES)
#: the foot joints that can strike an object (ankles and toes)
EFFECTOR_FEET = (LEFT_ANKLE, RIGHT_ANKLE, LEFT_TOE, RIGHT_TOE)
#: the onset term's end effectors: hands first, then feet
EFFECTORS = torch.tensor(list(HAND_JOINTS) + list(EFFECTOR_FEET))
#: metres; the metrics' sliding heights (foot.py) differ by this much between ankles and toes
ANKLE_ABOVE_TOE = 0.04


def bps_points(bps: torch.Tensor) -> torch.Tensor:
    """First-frame object surface points centred at the centroid (B, 1024, 3): basis + BPS deltas."""
    from dechoi_ros.objects.bps import load_basis

    bps = torch.as_tensor(bps, dtype=torch.float32)
    basis = torch.tensor(load_basis(), dtype=bps.dtype, device=bps.device)
    if bps.ndim != 3 or bps.shape[1:] != basis.shape:
        raise DechoiError(f"guidance bps must be (B, {basis.shape[0]}, 3), got {tuple(bps.shape)}")
    return basis + bps


def global_rotations(metric: torch.Tensor) -> torch.Tensor:
    """(..., 22, 3, 3) global joint rotations from the 6D channels of metric features (..., 216).

    Gram-Schmidt on the two columns, as :func:`~dechoi_ros.body.rotations.rot6d_to_matrix` (the same
    sums, written out here without its numpy wrapper and batch flattening: the guidance runs it, and
    its backward pass, at every refinement iteration).
    """
    d6 = metric[..., JOINT_ROT6D].reshape(*metric.shape[:-1], NUM_ROT_JOINTS, 6)
    x, y = d6[..., 0:3], d6[..., 3:6]
    x = x / torch.clamp_min(torch.linalg.vector_norm(x, dim=-1, keepdim=True), 1e-8)
    y = y - (x * y).sum(dim=-1, keepdim=True) * x
    y = y / torch.clamp_min(torch.linalg.vector_norm(y, dim=-1, keepdim=True), 1e-8)
    return torch.stack((x, y, torch.linalg.cross(x, y, dim=-1)), dim=-1)


def rest_offsets_from_frame(frame_metric: torch.Tensor) -> torch.Tensor:
    """Rest offsets (B, 24, 3) implied by one clean frame (B, 216): ``R_parent^T (p_i - p_parent)``.

    Exact for a frame whose joint positions are the FK of its rotations (every dataset
    window and every start state built from body-model parameters), so the guidance
    needs no body shape: the conditioned start frame carries it. Row 0 is zero (unused).
    """
    pos = frame_metric[..., JOINT_POS].reshape(*frame_metric.shape[:-1], NUM_JOINTS, 3)
    rot = global_rotations(frame_metric)
    parents = list(PARENTS[1:])
    bone = pos[..., 1:, :] - pos[..., parents, :]
    local = torch.einsum("...jba,...jb->...ja", rot[..., parents, :, :], bone)  # R^T @ bone
    return torch.cat([torch.zeros_like(local[..., :1, :]), local], dim=-2)


def _ancestors() -> torch.Tensor:
    """(24, 23) 0/1: entry (i, j - 1) is 1 when joint j is joint i or one of its ancestors (j >= 1)."""
    out = torch.zeros(NUM_JOINTS, NUM_JOINTS - 1)
    for i in range(1, NUM_JOINTS):
        j = i
        while j > 0:
            out[i, j - 1] = 1.0
            j = PARENTS[j]
    return out


#: joint i = root + the bones on the chain from the root to i (one matmul instead of a 23-step walk)
_ANCESTORS = _ancestors()
_BONE_PARENTS = torch.tensor(PARENTS[1:])


def fk_positions(metric: torch.Tensor, rest_offsets: torch.Tensor) -> torch.Tensor:
    """(B, T, 24, 3) joint positions by FK of the rotations from the root channels of (B, T, 216).

    Every bone (the parent's global rotation applied to the rest offset) is found at once and each
    joint sums the bones of its chain, one matmul with the ancestor matrix: the joint-by-joint walk's
    sums in another order (equal to float rounding), at a fraction of its autograd cost.
    """
    rot = global_rotations(metric)  # (B, T, 22, 3, 3)
    bones = torch.einsum("ntjac,njc->ntja", rot.index_select(2, _BONE_PARENTS.to(metric.device)),
                         rest_offsets[:, 1:].to(metric.dtype))
    return metric[..., None, ROOT_POS] + torch.einsum("ij,btjc->btic", _ANCESTORS.to(metric), bones)


def object_pose(metric: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-frame object rotation relative to the first frame (B, T, 3, 3, projected to SO(3)) and centroid (B, T, 3)."""
    rel = roma.special_procrustes(metric[..., OBJ_ROT].reshape(*metric.shape[:-1], 3, 3))
    return rel, metric[..., OBJ_POS]


def to_object_frame(query: torch.Tensor, rel: torch.Tensor, centroid: torch.Tensor) -> torch.Tensor:
    """World points (B, T, Q, 3) in the object's first-frame centred coordinates: ``R_t^T (p - c_t)``.

    Distances are unchanged, and the object's points stay one fixed (B, N, 3) set instead of
    being moved to every frame.
    """
    return torch.einsum("btji,btqj->btqi", rel, query - centroid[..., None, :])


def nearest_points(query: torch.Tensor, points: torch.Tensor, points_sq: torch.Tensor | None = None) -> torch.Tensor:
    """(B, T, Q, 3): for each query point (B, T, Q, 3), the nearest of the object points (B, N, 3).

    Found without autograd (one batched matmul); the distance to the returned point is then
    differentiable in ``query`` with the same gradient as the minimum distance. ``points_sq``: the
    points' squared norms (B, N), for a caller that searches the same points many times.
    """
    b, t, q, _ = query.shape
    with torch.no_grad():
        flat = query.reshape(b, t * q, 3)
        if points_sq is None:
            points_sq = points.square().sum(-1)
        sq = points_sq[:, None, :] - 2.0 * flat @ points.transpose(1, 2)  # + |q|^2, same argmin
        idx = sq.argmin(dim=-1)  # (B, TQ)
        near = torch.gather(points, 1, idx[..., None].expand(-1, -1, 3))
    return near.reshape(b, t, q, 3)


def contact_loss(hands: torch.Tensor, nearest: torch.Tensor, gate: float, softness: float,
                 target: float) -> torch.Tensor:
    """Sum over frames and hands of ``g(d) * relu(d - target)^2`` with ``g = sigmoid((gate - d) / softness)``.

    ``hands`` and their ``nearest`` object points are (B, T, Q, 3) in one frame. A hand already
    near the object is pulled onto its surface; one far away (an approach, a kick, a free hand)
    keeps a zero weight and is left alone. The gate uses the detached distance, so it only
    selects hands and never pushes them away.
    """
    d = (hands - nearest).norm(dim=-1)
    g = torch.sigmoid((gate - d.detach()) / softness)
    return (g * torch.relu(d - target).square()).sum()


def moving_contact_loss(hands: torch.Tensor, nearest: torch.Tensor, centroid: torch.Tensor, min_speed: float,
                        target: float) -> torch.Tensor:
    """Sum over frames where the object moves of ``relu(d - target)^2`` for the closer of each hand pair.

    ``hands``/``nearest`` are (B, T, 2K, 3) as K consecutive (left, right) pairs (e.g. FK and
    channel hands); ``centroid`` (B, T, 3) the object path. An object that moves has to be held
    (or pushed), so one hand must touch it however far the prediction left it.
    """
    with torch.no_grad():
        step = (centroid[:, 1:] - centroid[:, :-1]).norm(dim=-1)
        speed = torch.cat([step, step[:, -1:]], dim=1)  # (B, T), last frame repeats
        moving = (speed > min_speed).to(hands.dtype)
    d = (hands - nearest).norm(dim=-1)
    closer = d.reshape(*d.shape[:2], -1, 2).amin(dim=-1)  # (B, T, K)
    return (moving[..., None] * torch.relu(closer - target).square()).sum()


def consistency_loss(fk: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
    """Sum of squared distances between the FK joints and the predicted joint-position channels."""
    return (fk - joints).square().sum()


def floor_loss(joints: torch.Tensor, toe_min: float, ankle_min: float) -> torch.Tensor:
    """Squared penetration of toes and ankles (B, T, 24, 3) below their lowest heights (floor z = 0)."""
    heights = joints[..., 2].index_select(-1, _TOES_ANKLES.to(joints.device))  # (..., 4): toes, then ankles
    lowest = heights.new_tensor([toe_min] * len(TOES) + [ankle_min] * len(ANKLES))
    return torch.relu(lowest - heights).square().sum()


def sliding_loss(joints: torch.Tensor, static_speed: float, static_height: float) -> torch.Tensor:
    """Squared horizontal motion of planted feet: slow (detached speed) and low toes and ankles."""
    feet = joints[..., list(TOES + ANKLES), :]  # (B, T, 4, 3)
    vel = feet[:, 1:] - feet[:, :-1]
    # ankles sit about ANKLE_ABOVE_TOE higher than toes on a planted foot
    limit = feet.new_tensor([static_height] * 2 + [static_height + ANKLE_ABOVE_TOE] * 2)
    with torch.no_grad():
        planted = (vel.norm(dim=-1) < static_speed) & (feet[:, :-1, :, 2] < limit)
    return (vel[..., :2].square().sum(-1) * planted).sum()


def onset_frames(centroid: torch.Tensor, min_speed: float, frames: int = 3, rest_frames: int = 0) -> torch.Tensor:
    """(B, T) bool: the frames within ``frames`` of a rest-to-motion change of the object path (B, T, 3).

    A change is the speed into frame t crossing ``min_speed`` (m/frame); with ``rest_frames`` > 0 it
    counts only after that many frames at rest (frames before the window count as rest). See
    :func:`onset_contact_loss`.
    """
    with torch.no_grad():
        step = (centroid[:, 1:] - centroid[:, :-1]).norm(dim=-1)
        speed = torch.cat([step[:, :1], step], dim=1)  # (B, T): speed into frame t
        moving = speed > min_speed
        start = moving & ~torch.cat([moving[:, :1], moving[:, :-1]], dim=1)  # rest -> moving at t
        if rest_frames > 0:  # ...after rest_frames frames at rest (frames before the window count as rest)
            earlier = torch.nn.functional.pad(moving[:, None].float(), (rest_frames + 1, 0))[..., :-1]
            recent = torch.nn.functional.max_pool1d(earlier, rest_frames, stride=1)[:, 0, -moving.shape[1]:] > 0
            start = start & ~recent
        k = 2 * frames + 1
        return torch.nn.functional.max_pool1d(start[:, None].float(), k, stride=1, padding=frames)[:, 0] > 0


def frame_selection(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(index, valid)`` (B, K): the frames of a (B, T) bool mask, in order, padded to the longest window's K.

    ``x.gather`` along T with ``index`` keeps those frames only; ``valid`` says which entries are real
    (padding repeats a frame of the window and must be weighted 0). K is 0 when the mask is empty.
    """
    k = int(mask.sum(dim=1).max()) if mask.numel() else 0
    order = torch.argsort((~mask).to(torch.uint8), dim=1, stable=True)[:, :k]  # the mask's frames first
    return order, torch.gather(mask, 1, order)


def onset_loss_at(effectors: torch.Tensor, nearest: torch.Tensor, valid: torch.Tensor, target: float,
                  reach: float, hands: int = 2, hand_preference: float = 0.0) -> torch.Tensor:
    """:func:`onset_contact_loss` on the onset frames alone: ``effectors``/``nearest`` (B, K, E, 3) of those
    frames, ``valid`` (B, K) which of them count (a padded :func:`frame_selection`)."""
    d = (effectors - nearest).norm(dim=-1)  # (B, K, E)
    with torch.no_grad():
        rank = d.detach().clone()
        rank[..., :hands] -= hand_preference
        pick = rank.argmin(dim=-1, keepdim=True)
    closest = torch.gather(d, -1, pick)[..., 0]
    gate = (valid & (closest.detach() < reach)).to(d.dtype)
    return (gate * torch.relu(closest - target).square()).sum()


def onset_contact_loss(effectors: torch.Tensor, nearest: torch.Tensor, centroid: torch.Tensor, min_speed: float,
                       target: float, reach: float, frames: int = 3, hands: int = 2,
                       hand_preference: float = 0.0, rest_frames: int = 0) -> torch.Tensor:
    """At the frames where the object starts to move, the closest end effector is pulled onto it.

    ``effectors``/``nearest`` (B, T, E, 3) in the object frame (hands and feet); ``centroid``
    (B, T, 3) the object path. An object at rest moves only when something touches it: a hand
    picking it up or pushing, a foot kicking. The ``frames`` frames before and after each
    rest-to-moving change (speed crossing ``min_speed`` m/frame) pull the effector nearest the
    object, if it is within ``reach`` (m), to ``target`` of the surface. The first ``hands``
    effectors are hands; they are chosen over a foot unless the foot is ``hand_preference`` (m)
    nearer (a box on the floor is near the toes too when it is picked up). With ``rest_frames``
    > 0 a change counts only after that many frames at rest (the first frame at rest or the
    window start), so a carried object that slows down and speeds up again is no new impact.

    The guidance hook finds the frames once per sampler step (:func:`onset_frames`, the object
    path is fixed there) and evaluates :func:`onset_loss_at` on them only; this is the same sum.
    """
    near = onset_frames(centroid, min_speed, frames, rest_frames)
    return onset_loss_at(effectors, nearest, near, target, reach, hands, hand_preference)


#: The joints whose channels a smoothed guidance step spreads along time: spine, neck, head, collars, arms, hands.
UPPER_BODY_JOINTS = (3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23)


def upper_body_channels() -> torch.Tensor:
    """Feature channels (of the 216) of :data:`UPPER_BODY_JOINTS`: their positions and 6D rotations."""
    pos = [JOINT_POS.start + 3 * j + i for j in UPPER_BODY_JOINTS for i in range(3)]
    rot = [JOINT_ROT6D.start + 6 * j + i for j in UPPER_BODY_JOINTS if j < NUM_ROT_JOINTS for i in range(6)]
    return torch.tensor(pos + rot)


def smooth_along_time(x: torch.Tensor, sigma: float, channels: torch.Tensor) -> torch.Tensor:
    """``x`` (B, T, C) with ``channels`` convolved along T by a unit-sum Gaussian of ``sigma`` frames.

    Why: the guidance's contact and impact terms pull a hand onto the object in the frames where it is near (a
    20 cm gate) or where the object starts to move, and leave the next frame alone, so a plain gradient step makes a
    one-frame jump (peak joint speed p99.9 24.5 m/s on Table 1 against 6.0 for GT). A smoothed step is a
    preconditioned one: the same descent direction spread over neighbouring frames. The ends are padded by
    repetition, so a constant correction stays constant.
    """
    if sigma <= 0:
        return x
    r = max(1, int(math.ceil(3.0 * sigma)))
    offsets = torch.arange(-r, r + 1, dtype=x.dtype, device=x.device)
    kernel = torch.exp(-0.5 * (offsets / sigma) ** 2)
    kernel = (kernel / kernel.sum()).view(1, 1, -1)
    idx = channels.to(x.device)
    b, t, _ = x.shape
    sel = x.index_select(-1, idx).permute(0, 2, 1).reshape(-1, 1, t)  # (B * C', 1, T)
    smoothed = F.conv1d(F.pad(sel, (r, r), mode="replicate"), kernel)
    out = x.clone()
    out[..., idx] = smoothed.reshape(b, len(idx), t).permute(0, 2, 1)
    return out
