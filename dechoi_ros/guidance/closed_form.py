"""The guidance loss and its gradient written out by hand, for the terms the shipped guidance uses.

Why: one refinement iteration of :class:`~dechoi_ros.guidance.hook.GuidanceHook` under autograd is about fifty small
operations forward and as many backward on a (B, 120, 216) window; at batch 1 the per-operation cost of autograd
(recording the graph, one backward node per op, einsum's permutes), not arithmetic, is most of the guided
request's extra time (issue 21). The loss is a short chain (Gram-Schmidt -> bones -> ancestor sum -> distances),
so its gradient is a short chain too: the same numbers (to float rounding; ``test/test_guidance_equivalence.py``
checks every term against autograd) in a third of the operations.

Covered: the contact, onset, consistency and floor terms (:mod:`dechoi_ros.guidance.terms`). A config that weights
the moving-contact or sliding term takes the autograd path (:func:`supports`).
"""
from __future__ import annotations

import torch

from dechoi_ros.body.skeleton import HAND_JOINTS, NUM_JOINTS, NUM_ROT_JOINTS
from dechoi_ros.data.layout import JOINT_POS, JOINT_ROT6D, ROOT_POS
from dechoi_ros.guidance.config import GuidanceConfig
from dechoi_ros.guidance.terms import (_ANCESTORS, _BONE_PARENTS, _TOES_ANKLES, ANKLES, EFFECTORS, TOES,
                                       nearest_points)

_HANDS = list(HAND_JOINTS)


def _joint_matmul(matrix: torch.Tensor, per_joint: torch.Tensor) -> torch.Tensor:
    """``matrix @ per_joint`` over the joint axis of (B, T, J, 3) as one 2D product (a broadcast matmul runs B*T
    small ones)."""
    b, t, j, c = per_joint.shape
    out = matrix @ per_joint.movedim(-2, 0).reshape(j, b * t * c)
    return out.reshape(matrix.shape[0], b, t, c).movedim(0, -2)


def supports(config: GuidanceConfig) -> bool:
    """Whether :func:`loss_and_grad` computes every term ``config`` weights (else use autograd)."""
    return config.moving_contact == 0 and config.sliding == 0


def _unit(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    n = torch.clamp_min(torch.linalg.vector_norm(v, dim=-1, keepdim=True), 1e-8)
    return v / n, n


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a * b).sum(-1, keepdim=True)


class _Rotations:
    """Gram-Schmidt of the 6D channels as its three columns x, y, z (never stacked into matrices: a bone is
    ``x o_0 + y o_1 + z o_2``), keeping what its backward pass needs."""

    def __init__(self, metric: torch.Tensor) -> None:
        d6 = metric[..., JOINT_ROT6D].reshape(*metric.shape[:-1], NUM_ROT_JOINTS, 6)
        self.b = d6[..., 3:6]
        self.x, self.na = _unit(d6[..., 0:3])
        self.y_raw = self.b - _dot(self.x, self.b) * self.x
        self.y, self.ny = _unit(self.y_raw)
        self.z = torch.linalg.cross(self.x, self.y, dim=-1)

    def backward(self, gx: torch.Tensor, gy: torch.Tensor, gz: torch.Tensor) -> torch.Tensor:
        """dL/d(6D channels) (..., 22, 6) from dL/d of the columns x, y, z (each (..., 22, 3))."""
        x, y = self.x, self.y
        gx = gx + torch.linalg.cross(y, gz, dim=-1)          # z = x cross y
        gy = gy + torch.linalg.cross(gz, x, dim=-1)
        g_yraw = (gy - y * _dot(y, gy)) / self.ny            # y = y_raw / |y_raw|
        g_b = g_yraw - x * _dot(x, g_yraw)                   # y_raw = b - (x.b) x
        gx = gx - _dot(x, self.b) * g_yraw - _dot(x, g_yraw) * self.b
        g_a = (gx - x * _dot(x, gx)) / self.na               # x = a / |a|
        return torch.cat((g_a, g_b), dim=-1)


def _offset_coords(offsets: torch.Tensor, frames: int, dtype: torch.dtype) -> list[torch.Tensor]:
    """Each bone's rest offset one coordinate at a time, broadcast to (B, T, 23, 3): the bone is then
    ``x_p o_0 + y_p o_1 + z_p o_2`` in same-shape products (a broadcast over a last axis of 3 is the slow path of
    torch's elementwise kernels)."""
    off = offsets[:, None, 1:, :].to(dtype)                                             # (B, 1, 23, 3)
    shape = (off.shape[0], frames, off.shape[2], 3)
    return [off[..., k:k + 1].expand(shape).contiguous() for k in range(3)]


def loss_and_grad(hook, metric: torch.Tensor, offsets: torch.Tensor, pose: tuple[torch.Tensor, torch.Tensor],
                  nearest: torch.Tensor | None, onset: tuple | None,
                  want_parts: bool = False) -> tuple[torch.Tensor, dict[str, float] | None, torch.Tensor]:
    """``(dL/dmetric, the weighted terms as floats or None, the hands' nearest points)`` for ``hook``'s config.

    The same loss as :meth:`GuidanceHook.terms` (its arguments mean the same); no autograd graph is built.
    """
    cfg = hook.config
    parts: dict[str, torch.Tensor] = {}
    rot = _Rotations(metric)
    parents = _BONE_PARENTS.to(metric.device)
    o0, o1, o2 = _offset_coords(offsets, metric.shape[1], metric.dtype)
    bones = (rot.x.index_select(-2, parents) * o0 + rot.y.index_select(-2, parents) * o1
             + rot.z.index_select(-2, parents) * o2)                                   # (B, T, 23, 3): R_p o
    ancestors = _ANCESTORS.to(metric)
    root = metric[..., ROOT_POS]
    fk = root[..., None, :] + _joint_matmul(ancestors, bones)                          # (B, T, 24, 3)
    joints = metric[..., JOINT_POS].reshape(*metric.shape[:-1], NUM_JOINTS, 3)
    g_fk = torch.zeros_like(fk)
    g_joints = torch.zeros_like(joints)
    rel, centroid = pose

    if cfg.contact > 0:
        hands = torch.cat([fk[..., _HANDS, :], joints[..., _HANDS, :]], dim=-2)         # (B, T, 4, 3)
        local = (hands - centroid[..., None, :]) @ rel                                   # R^T (p - c), as rows
        if nearest is None:
            nearest = nearest_points(local, hook.points.to(local), hook._points_sq.to(local))
        diff = local - nearest
        d = torch.linalg.vector_norm(diff, dim=-1)
        gate = torch.sigmoid((cfg.contact_gate - d) / cfg.gate_softness)
        over = torch.relu(d - cfg.contact_target)
        if want_parts:
            parts["contact"] = cfg.contact * (gate * over.square()).sum()
        coef = (cfg.contact * 2.0) * gate * over / torch.clamp_min(d, 1e-12)
        g_hands = (coef[..., None] * diff) @ rel.transpose(-1, -2)                       # R dlocal
        g_fk[..., _HANDS, :] += g_hands[..., :2, :]
        g_joints[..., _HANDS, :] += g_hands[..., 2:, :]

    if cfg.onset_contact > 0:
        if onset is None:
            onset = hook.onset_selection(pose)
        index, valid, orel, ocentroid = onset
        if index.shape[1] == 0:
            if want_parts:
                parts["onset_contact"] = metric.new_zeros(())
        else:
            eff = EFFECTORS.to(metric.device)
            frames = index[..., None, None].expand(-1, -1, len(eff), 3)
            ends = torch.gather(fk.index_select(-2, eff), 1, frames)                    # (B, K, E, 3)
            local = (ends - ocentroid[..., None, :]) @ orel
            near = nearest_points(local, hook.points.to(local), hook._points_sq.to(local))
            diff = local - near
            d = torch.linalg.vector_norm(diff, dim=-1)                                   # (B, K, E)
            rank = d.clone()
            rank[..., :len(HAND_JOINTS)] -= cfg.onset_hand_preference
            pick = rank.argmin(dim=-1, keepdim=True)
            closest = torch.gather(d, -1, pick)[..., 0]
            gate = (valid & (closest < cfg.onset_reach)).to(d.dtype)
            over = torch.relu(closest - cfg.contact_target)
            if want_parts:
                parts["onset_contact"] = cfg.onset_contact * (gate * over.square()).sum()
            coef = torch.zeros_like(d).scatter_(-1, pick, ((cfg.onset_contact * 2.0) * gate * over
                                                           / torch.clamp_min(closest, 1e-12))[..., None])
            g_ends = (coef[..., None] * diff) @ orel.transpose(-1, -2)                 # (B, K, E, 3)
            g_sel = torch.zeros(*fk.shape[:2], len(eff), 3, dtype=fk.dtype, device=fk.device)
            g_sel.scatter_add_(1, frames, g_ends)                                       # padded frames add 0
            g_fk.index_add_(-2, eff, g_sel)

    if cfg.consistency > 0:
        residual = fk - joints
        if want_parts:
            parts["consistency"] = cfg.consistency * residual.square().sum()
        g_fk += (2.0 * cfg.consistency) * residual
        g_joints -= (2.0 * cfg.consistency) * residual

    if cfg.floor > 0:
        lowest = metric.new_tensor([cfg.toe_min_height] * len(TOES) + [cfg.ankle_min_height] * len(ANKLES))
        feet = _TOES_ANKLES.to(metric.device)
        total = metric.new_zeros(())
        for source, grad in ((fk, g_fk), (joints, g_joints)):
            below = torch.relu(lowest - source[..., 2].index_select(-1, feet))
            if want_parts:
                total = total + below.square().sum()
            grad[..., 2].index_add_(-1, feet, (-2.0 * cfg.floor) * below)
        if want_parts:
            parts["floor"] = cfg.floor * total

    # back through FK: fk = root + A bones, bones = R_parent offsets, R = Gram-Schmidt(6D)
    grad = torch.zeros_like(metric)
    g_bones = _joint_matmul(ancestors.transpose(0, 1), g_fk)                            # (B, T, 23, 3)
    g_cols = [torch.zeros_like(rot.x).index_add_(-2, parents, g_bones * o) for o in (o0, o1, o2)]
    grad[..., JOINT_ROT6D] = rot.backward(*g_cols).reshape(*metric.shape[:-1], NUM_ROT_JOINTS * 6)
    grad[..., JOINT_POS] = g_joints.reshape(*metric.shape[:-1], NUM_JOINTS * 3)
    grad[..., ROOT_POS] += g_fk.sum(-2)
    floats = {n: float(v) for n, v in parts.items()} if want_parts else None
    return grad, floats, nearest
