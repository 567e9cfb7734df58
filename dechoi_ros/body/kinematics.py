"""Batched, differentiable forward kinematics on the 24-joint skeleton.

The rest skeleton follows FullBodyManipulation: ``rest_offsets[i]`` is the rest
position of joint ``i`` minus that of its parent (``rest_offsets[0]`` is the
rest pelvis position and is unused here, because ``root_pos`` places the
pelvis). This is exactly how SMPL/SMPL-X linear blend skinning moves joints
(``J_posed[i] = J_posed[parent] + G_parent @ offset_i``), so the FK of the
body-model parameters reproduces the body model's own joints.

All functions accept torch tensors or numpy arrays (returning the same type),
vectorise over the leading batch dimensions and only loop over the joints.
"""
from __future__ import annotations

import numpy as np
import torch

from dechoi_ros.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, to_torch
from dechoi_ros.body.skeleton import NUM_JOINTS, NUM_ROT_JOINTS, PARENTS


def _pad_local(local_rot: torch.Tensor) -> torch.Tensor:
    """Local rotations ``[..., 22 or 24, 3, 3]`` -> ``[..., 24, 3, 3]`` (identity for the finger bases)."""
    num = local_rot.shape[-3]
    if num == NUM_JOINTS:
        return local_rot
    if num != NUM_ROT_JOINTS:
        raise ValueError(f"local_rot has {num} joints; expected {NUM_ROT_JOINTS} or {NUM_JOINTS}")
    eye = torch.eye(3, dtype=local_rot.dtype, device=local_rot.device)
    pad = eye.expand(*local_rot.shape[:-3], NUM_JOINTS - NUM_ROT_JOINTS, 3, 3)
    return torch.cat([local_rot, pad], dim=-3)


def _fk_torch(local_rot: torch.Tensor, root_pos: torch.Tensor, rest_offsets: torch.Tensor):
    local_rot = _pad_local(local_rot)
    batch = torch.broadcast_shapes(local_rot.shape[:-3], root_pos.shape[:-1], rest_offsets.shape[:-2])
    local_rot = local_rot.expand(*batch, NUM_JOINTS, 3, 3)
    root_pos = root_pos.expand(*batch, 3)
    offsets = rest_offsets.to(local_rot.dtype).expand(*batch, NUM_JOINTS, 3)
    rots: list[torch.Tensor] = [local_rot[..., 0, :, :]]
    poss: list[torch.Tensor] = [root_pos]
    for i in range(1, NUM_JOINTS):
        p = PARENTS[i]
        rots.append(rots[p] @ local_rot[..., i, :, :])
        poss.append(poss[p] + (rots[p] @ offsets[..., i, :, None])[..., 0])
    return torch.stack(poss, dim=-2), torch.stack(rots, dim=-3)


def forward_kinematics(local_rot, root_pos, rest_offsets):
    """Global joint positions and rotations from local rotations.

    Args:
        local_rot: ``[..., J, 3, 3]`` with ``J`` in {22, 24}; rotation of each joint
            relative to its parent (joint 0: the root's global rotation). With
            ``J = 22`` the two finger-base leaves get the identity.
        root_pos: ``[..., 3]`` world position of the pelvis.
        rest_offsets: ``[24, 3]`` or ``[..., 24, 3]`` parent-relative rest offsets.

    Returns:
        ``(global_pos [..., 24, 3], global_rot [..., 24, 3, 3])``, torch or numpy like ``local_rot``.
    """
    is_numpy = isinstance(local_rot, np.ndarray)
    lr = to_torch(local_rot)
    if not lr.is_floating_point():
        lr = lr.to(torch.float32)
    rp = to_torch(root_pos).to(lr.dtype)
    ro = to_torch(rest_offsets).to(lr.dtype)
    pos, rot = _fk_torch(lr, rp, ro)
    if is_numpy:
        return pos.detach().cpu().numpy(), rot.detach().cpu().numpy()
    return pos, rot


def global_to_local_rotations(global_rot):
    """Inverse of the rotation part of FK: ``local[i] = global[parent]^T @ global[i]``.

    Accepts ``[..., J, 3, 3]`` with ``J`` in {22, 24} and returns the same shape and type.
    """
    is_numpy = isinstance(global_rot, np.ndarray)
    g = to_torch(global_rot)
    num = g.shape[-3]
    if num not in (NUM_ROT_JOINTS, NUM_JOINTS):
        raise ValueError(f"global_rot has {num} joints; expected {NUM_ROT_JOINTS} or {NUM_JOINTS}")
    parents = list(PARENTS[1:num])
    parent_rot = g[..., parents, :, :]
    rel = parent_rot.transpose(-1, -2) @ g[..., 1:, :, :]
    out = torch.cat([g[..., :1, :, :], rel], dim=-3)
    return out.detach().cpu().numpy() if is_numpy else out


def smplx_params_to_local(root_orient, pose_body):
    """SMPL-X axis-angle parameters -> local rotations ``[..., 22, 3, 3]``.

    ``root_orient [..., 3]`` is the pelvis's global orientation and
    ``pose_body [..., 63]`` the axis-angle of joints 1-21 relative to their parents.
    """
    is_numpy = isinstance(root_orient, np.ndarray)
    ro = to_torch(root_orient)
    if not ro.is_floating_point():
        ro = ro.to(torch.float32)
    pb = to_torch(pose_body).to(ro.dtype)
    aa = torch.cat([ro[..., None, :], pb.reshape(*pb.shape[:-1], NUM_ROT_JOINTS - 1, 3)], dim=-2)
    out = axis_angle_to_matrix(aa)
    return out.detach().cpu().numpy() if is_numpy else out


def local_to_smplx_params(local_rot):
    """Inverse of :func:`smplx_params_to_local`.

    ``[..., >=22, 3, 3]`` -> ``(root_orient [..., 3], pose_body [..., 63])``.
    """
    is_numpy = isinstance(local_rot, np.ndarray)
    lr = to_torch(local_rot)[..., :NUM_ROT_JOINTS, :, :]
    aa = matrix_to_axis_angle(lr)
    root, body = aa[..., 0, :], aa[..., 1:, :].reshape(*aa.shape[:-2], (NUM_ROT_JOINTS - 1) * 3)
    if is_numpy:
        return root.detach().cpu().numpy(), body.detach().cpu().numpy()
    return root, body
