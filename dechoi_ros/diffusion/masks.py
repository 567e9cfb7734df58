"""Which feature entries are given (clean) to each generator.

Masks are boolean ``(T, 216)`` over the feature layout of
:mod:`dechoi_ros.data.layout`; True marks a conditioned entry whose clean value
enters the denoiser as a condition channel and replaces the model's x0
estimate at every sampling step (inpainting-style), so samples honour it exactly.

* TG: the whole start frame (human and object pose) plus the object centroid
  of the last frame (the goal).
* AG: the same, plus the object centroid and human root of every frame
  (ground-truth paths while training, the TG's paths at inference).

The TG's diffusion variable holds only the six trajectory channels
(:data:`TRAJ_CHANNELS`); the AG's holds all 216.
"""
from __future__ import annotations

import torch

from dechoi_ros.data.layout import FEATURE_DIM, OBJ_POS, ROOT_POS

#: Feature channels of the two paths: object centroid (3) then human root (3).
TRAJ_CHANNELS: tuple[int, ...] = tuple(range(OBJ_POS.start, OBJ_POS.stop)) + tuple(
    range(ROOT_POS.start, ROOT_POS.stop))


def start_goal_mask(num_frames: int) -> torch.Tensor:
    """``(T, 216)``: the full first frame and the last frame's object centroid."""
    mask = torch.zeros(num_frames, FEATURE_DIM, dtype=torch.bool)
    mask[0] = True
    mask[-1, OBJ_POS] = True
    return mask


def trajectory_mask(num_frames: int) -> torch.Tensor:
    """``(T, 216)``: object centroid and human root at every frame."""
    mask = torch.zeros(num_frames, FEATURE_DIM, dtype=torch.bool)
    mask[:, list(TRAJ_CHANNELS)] = True
    return mask


def tg_condition_mask(num_frames: int) -> torch.Tensor:
    """Conditioned entries of the trajectory generator."""
    return start_goal_mask(num_frames)


def ag_condition_mask(num_frames: int) -> torch.Tensor:
    """Conditioned entries of the action generator."""
    return start_goal_mask(num_frames) | trajectory_mask(num_frames)


def condition_inputs(features: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Condition channels for the denoiser: clean values where given (zero elsewhere) and the mask as 0/1.

    ``features`` (B, T, 216); ``mask`` (T, 216) or (B, T, 216).
    """
    mask = mask.to(features.device).expand_as(features)
    values = torch.where(mask, features, torch.zeros_like(features))
    return values, mask.to(features.dtype)


def replace_conditioned(x: torch.Tensor, cond: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``x`` with the masked entries set to ``cond`` (all three broadcast to ``x``)."""
    return torch.where(mask.to(x.device).expand_as(x), cond.expand_as(x), x)
