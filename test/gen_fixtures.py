"""Small, valid window batches for the generator tests (no dataset needed).

Features are built the way the data pipeline builds them: random local joint
rotations and a wandering root go through the real forward kinematics, the
global rotations become 6D, positions are min-max normalised to [-1, 1].
"""
from __future__ import annotations

import torch

from dechoi_ros.body.kinematics import forward_kinematics
from dechoi_ros.body.rotations import axis_angle_to_matrix, matrix_to_rot6d
from dechoi_ros.data.layout import FEATURE_DIM, JOINT_POS, JOINT_ROT6D, OBJ_POS, OBJ_ROT, POSITION_CHANNELS
from dechoi_ros.text.features import TextFeatures
from dechoi_ros.training.batches import WindowTensors
from dechoi_ros.training.text_bank import TextBank

# The test machine has two cores shared by many processes; intra-op threads only add contention here.
torch.set_num_threads(1)

TEXTS = ["lift the box", "push the table", "kick the ball", "carry the chair over there"]


def metric_windows(n: int, frames: int = 120, seed: int = 0):
    """``(features in metres (n, T, 216), rest_offsets (n, 24, 3))``."""
    g = torch.Generator().manual_seed(seed)
    offsets = torch.randn(n, 24, 3, generator=g) * 0.1
    offsets[:, 0] = torch.tensor([0.0, 0.0, 0.9])
    tt = torch.linspace(0, 1, frames)[None, :, None]
    aa = torch.randn(n, 1, 22, 3, generator=g) * 0.3 + torch.randn(n, 1, 22, 3, generator=g) * 0.2 * tt[..., None]
    local = axis_angle_to_matrix(aa.expand(n, frames, 22, 3))
    root = torch.randn(n, 1, 3, generator=g) * 0.2 + torch.randn(n, 1, 3, generator=g) * tt
    pos, rot = forward_kinematics(local, root, offsets[:, None])
    feats = torch.zeros(n, frames, FEATURE_DIM)
    feats[..., OBJ_POS] = pos[..., 22, :] + 0.2
    feats[..., OBJ_ROT] = torch.eye(3).reshape(9)
    feats[..., JOINT_POS] = pos.reshape(n, frames, 72)
    feats[..., JOINT_ROT6D] = matrix_to_rot6d(rot[..., :22, :, :]).reshape(n, frames, 132)
    return feats, offsets


def normalization(feats: torch.Tensor):
    """``(feat_lo, feat_hi)``: -1/+1 maps of min-max normalisation of the position channels."""
    lo, hi = -torch.ones(FEATURE_DIM), torch.ones(FEATURE_DIM)
    flat = feats.reshape(-1, FEATURE_DIM)
    ch = list(POSITION_CHANNELS)
    lo[ch], hi[ch] = flat[:, ch].min(0).values - 0.05, flat[:, ch].max(0).values + 0.05
    return lo, hi


def normalize(feats, lo, hi):
    return (feats - lo) / (hi - lo) * 2 - 1


def window_tensors(n: int = 8, frames: int = 120, seed: int = 0):
    """``(WindowTensors, feat_lo, feat_hi)`` with normalised features, two BPS shapes and the TEXTS."""
    feats, offsets = metric_windows(n, frames, seed)
    lo, hi = normalization(feats)
    g = torch.Generator().manual_seed(seed + 1)
    bps_table = torch.randn(2, 1024, 3, generator=g) * 0.1
    data = WindowTensors(normalize(feats, lo, hi), bps_table, torch.arange(n) % 2, offsets,
                         [TEXTS[i % len(TEXTS)] for i in range(n)])
    return data, lo, hi


def random_text_bank(dim: int = 16, seed: int = 0) -> TextBank:
    """A bank with distinct random token features and varying lengths (stands in for encoder output)."""
    g = torch.Generator().manual_seed(seed)
    parts = [(torch.randn(3 + i, dim, generator=g), torch.randn(dim, generator=g)) for i in range(len(TEXTS))]
    feats = TextFeatures.stack(parts)
    return TextBank(TEXTS, feats.tokens, feats.mask, feats.pooled)


#: A tiny denoiser: one layer, fast enough to sample a full 120-frame window in tests.
TINY_PIPELINE = dict(width=32, layers=1, heads=2, text_dim=16, dropout=0.0, obj_dim=16)


def tiny_pipeline(n: int, frames: int = 120):
    """An untrained DecHOIPipeline (seeded), a batch of ``n`` windows and their text features."""
    from dechoi_ros.models.generators import make_generator
    from dechoi_ros.models.pipeline import DecHOIPipeline

    torch.manual_seed(0)
    data, lo, hi = window_tensors(n, frames=frames)
    tg, ag = make_generator("tg", **TINY_PIPELINE), make_generator("ag", **TINY_PIPELINE)
    for g in (tg, ag):
        g.set_normalization(lo, hi)
    batch = data.batch(torch.arange(n))
    return DecHOIPipeline(tg, ag), batch, random_text_bank().lookup(batch["text"])
