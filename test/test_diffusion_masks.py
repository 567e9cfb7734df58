"""Which entries each generator is given."""
import torch

from dechoi_ros.data.layout import FEATURE_DIM, OBJ_POS, OBJ_ROT, ROOT_POS
from dechoi_ros.diffusion.masks import (TRAJ_CHANNELS, ag_condition_mask, condition_inputs, tg_condition_mask)


def test_tg_mask_is_start_frame_and_goal():
    m = tg_condition_mask(120)
    assert m.shape == (120, FEATURE_DIM)
    assert m[0].all()
    assert m[-1, OBJ_POS].all() and m[-1].sum() == 3
    assert m[1:-1].sum() == 0


def test_ag_mask_adds_both_paths_everywhere():
    m = ag_condition_mask(120)
    assert m[:, OBJ_POS].all() and m[:, ROOT_POS].all()
    assert m[0].all()
    assert not m[1:, OBJ_ROT].any()
    assert m[1:].sum() == 119 * 6
    assert TRAJ_CHANNELS == (0, 1, 2, 12, 13, 14)


def test_condition_inputs_hide_unconditioned_values():
    feats = torch.randn(2, 10, FEATURE_DIM)
    values, mask = condition_inputs(feats, tg_condition_mask(10))
    assert torch.equal(values[:, 0], feats[:, 0])
    assert values[:, 1:-1].abs().sum() == 0
    assert mask.dtype == feats.dtype and mask.sum() == 2 * (FEATURE_DIM + 3)
