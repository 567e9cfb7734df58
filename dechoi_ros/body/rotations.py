"""Rotation conversions between axis-angle, matrices, unit quaternions and 6D.

Every function is batched over any number of leading dimensions ("...") and
accepts a torch tensor or a numpy array, returning the same type (numpy input
goes through torch and comes back with its dtype). The maths is delegated to
``roma`` where it has the operation; torch inputs stay differentiable.

Conventions
-----------
- Matrices act on column vectors: ``x_world = R @ x_local``.
- Quaternions are ``(w, x, y, z)`` (scalar first), canonicalised to ``w >= 0``.
- 6D (Zhou et al., CVPR 2019): the first two *columns* of ``R`` concatenated,
  ``[R[:, 0], R[:, 1]]``; decoding applies Gram-Schmidt.
- Forward axis: an SMPL-X body faces ``+z`` of its model frame (y up). In the
  project's world frame (z up) the body's forward direction is ``R @ [0, 0, 1]``
  for the root's global rotation ``R``; :func:`heading_angle` is the angle of
  that direction projected on the floor, measured from world ``+x`` towards
  world ``+y``. ``yaw_rotation(-heading_angle(R)) @ R`` therefore faces ``+x``.
  An SMPL-X body standing upright in the world (model y -> world z) has the root
  rotation :func:`upright_rotation` ``(heading)``; at heading 0 it faces world +x.
"""
from __future__ import annotations

from typing import Callable, TypeVar

import numpy as np
import roma
import torch

Array = TypeVar("Array", torch.Tensor, np.ndarray)

#: The body's forward axis in the SMPL-X model frame.
MODEL_FORWARD_AXIS = (0.0, 0.0, 1.0)
#: The world's up axis (the project's world frame is z up).
WORLD_UP_AXIS = (0.0, 0.0, 1.0)


def to_torch(x: torch.Tensor | np.ndarray | float, like: torch.Tensor | None = None) -> torch.Tensor:
    """A tensor view of ``x`` (numpy arrays keep their dtype; python scalars take ``like``'s)."""
    if isinstance(x, torch.Tensor):
        return x
    if isinstance(x, (np.ndarray, np.generic)):
        arr = np.asarray(x)
        return torch.from_numpy(arr if arr.flags.c_contiguous else np.ascontiguousarray(arr))
    if like is not None:
        return torch.as_tensor(x, dtype=like.dtype, device=like.device)
    return torch.as_tensor(x, dtype=torch.float32)


def _same_type(fn: Callable[..., torch.Tensor]) -> Callable[..., Array]:
    """Run ``fn`` on tensors; return numpy if the first argument was numpy."""

    def wrapper(x, *args, **kwargs):
        is_numpy = isinstance(x, (np.ndarray, np.generic))
        out = fn(to_torch(x), *args, **kwargs)
        if is_numpy:
            return out.detach().cpu().numpy()
        return out

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    wrapper.__wrapped__ = fn
    return wrapper


def _float(x: torch.Tensor) -> torch.Tensor:
    return x if x.is_floating_point() else x.to(torch.float32)


@_same_type
def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Axis-angle (rotation vector, ``[..., 3]``) to rotation matrix ``[..., 3, 3]``."""
    return roma.rotvec_to_rotmat(_float(aa))


@_same_type
def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``[..., 3, 3]`` to axis-angle ``[..., 3]`` (angle in ``[0, pi]``)."""
    return roma.rotmat_to_rotvec(_float(R))


@_same_type
def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to 6D: the first two columns, ``[R[:, 0], R[:, 1]]`` -> ``[..., 6]``."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


@_same_type
def rot6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """6D to rotation matrix by Gram-Schmidt (Zhou et al.); robust to unnormalised network outputs."""
    d6 = _float(d6)
    cols = torch.stack([d6[..., 0:3], d6[..., 3:6]], dim=-1)
    return roma.special_gramschmidt(cols, epsilon=1e-8)


@_same_type
def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(w, x, y, z)`` (normalised here) to rotation matrix."""
    q = _float(q)
    q = q / torch.clamp_min(torch.linalg.norm(q, dim=-1, keepdim=True), 1e-12)
    return roma.unitquat_to_rotmat(roma.quat_wxyz_to_xyzw(q))


@_same_type
def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to unit quaternion ``(w, x, y, z)`` with ``w >= 0``."""
    q = roma.quat_xyzw_to_wxyz(roma.rotmat_to_unitquat(_float(R)))
    sign = torch.where(q[..., :1] < 0, -torch.ones_like(q[..., :1]), torch.ones_like(q[..., :1]))
    return q * sign


@_same_type
def slerp_matrices(Ra: torch.Tensor, Rb, t) -> torch.Tensor:
    """Geodesic interpolation ``Ra -> Rb`` at ``t`` (0 gives Ra, 1 gives Rb).

    ``t`` is a scalar or an array broadcastable to the batch shape ``[...]``;
    the result is ``Ra @ exp(t * log(Ra^T Rb))`` (shortest arc).
    """
    Ra = _float(Ra)
    Rb = to_torch(Rb).to(Ra.dtype)
    t = to_torch(t, like=Ra).to(Ra.dtype)
    rel = roma.rotmat_to_rotvec(Ra.transpose(-1, -2) @ Rb)
    return Ra @ roma.rotvec_to_rotmat(rel * t[..., None])


@_same_type
def yaw_rotation(angle: torch.Tensor) -> torch.Tensor:
    """Rotation by ``angle`` (radians, ``[...]``) about world ``+z`` -> ``[..., 3, 3]``."""
    angle = _float(angle)
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    rows = [
        torch.stack([c, -s, zero], dim=-1),
        torch.stack([s, c, zero], dim=-1),
        torch.stack([zero, zero, one], dim=-1),
    ]
    return torch.stack(rows, dim=-2)


@_same_type
def heading_angle(R: torch.Tensor) -> torch.Tensor:
    """Yaw of the body's forward axis (model ``+z``) in the world floor plane, from world ``+x``.

    ``R`` is the root's global rotation (model frame -> world, world z up);
    returns ``atan2(f_y, f_x)`` of ``f = R @ [0, 0, 1]``, shape ``[...]``.
    """
    forward = _float(R)[..., :, 2]
    return torch.atan2(forward[..., 1], forward[..., 0])


@_same_type
def upright_rotation(heading: torch.Tensor) -> torch.Tensor:
    """Root rotation that stands an SMPL-X body (y up, facing +z) upright in the z-up world facing ``heading``.

    ``heading_angle(upright_rotation(h)) == h``; model +y maps to world +z.
    """
    heading = _float(heading)
    zero = torch.zeros_like(heading)
    stand = torch.stack([zero + torch.pi / 2, zero, zero], dim=-1)  # model y -> world z, forward -> world -y
    return yaw_rotation(heading + torch.pi / 2) @ roma.rotvec_to_rotmat(stand)
