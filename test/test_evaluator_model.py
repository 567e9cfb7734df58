"""The motion-text evaluator: shapes, unit embeddings, the contrastive loss, weights files, text groups."""
import numpy as np
import pytest
import torch

from dechoi_ros.errors import DataFileError, DechoiError
from dechoi_ros.evaluation.texts import instruction_key, text_groups
from dechoi_ros.models.evaluator import (MOTION_INPUT_DIM, EvaluatorConfig, MotionTextEvaluator, contrastive_loss,
                                         load_evaluator, motion_inputs, save_evaluator)
from dechoi_ros.text.features import TextFeatures


def _text(batch: int, length: int = 7, dim: int = 384, seed: int = 0) -> TextFeatures:
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(batch, length, dtype=torch.bool)
    mask[0, 4:] = False
    return TextFeatures(torch.randn(batch, length, dim, generator=g), mask, torch.randn(batch, dim, generator=g))


def test_forward_shapes_and_unit_embeddings():
    model = MotionTextEvaluator(EvaluatorConfig(embed_dim=32, hidden=48)).eval()
    joints = torch.randn(5, 120, 24, 3)
    m, t = model(joints, _text(5))
    assert m.shape == (5, 32) and t.shape == (5, 32)
    assert torch.allclose(m.norm(dim=-1), torch.ones(5), atol=1e-5)
    assert torch.allclose(t.norm(dim=-1), torch.ones(5), atol=1e-5)
    assert motion_inputs(joints).shape == (5, 120, MOTION_INPUT_DIM)


def test_padding_tokens_do_not_change_the_text_embedding():
    model = MotionTextEvaluator(EvaluatorConfig(embed_dim=16, hidden=32)).eval()
    text = _text(2)
    padded = TextFeatures(text.tokens.clone(), text.mask, text.pooled)
    padded.tokens[0, 4:] = 1e3  # garbage where the mask is False
    assert torch.allclose(model.encode_text(text), model.encode_text(padded), atol=1e-6)


def test_bad_shapes_raise_dechoi_errors():
    model = MotionTextEvaluator(EvaluatorConfig(embed_dim=16, hidden=32))
    with pytest.raises(DechoiError, match="joints"):
        model.encode_motion(torch.zeros(2, 120, 22, 3))
    with pytest.raises(DechoiError, match="MiniLM"):
        model.encode_text(_text(2, dim=512))


def test_contrastive_loss_is_lower_on_matched_than_on_shuffled_pairs():
    g = torch.Generator().manual_seed(1)
    base = torch.nn.functional.normalize(torch.randn(16, 8, generator=g), dim=-1)
    motion = torch.nn.functional.normalize(base + 0.05 * torch.randn(16, 8, generator=g), dim=-1)
    groups = torch.arange(16)
    matched = contrastive_loss(motion, base, groups, torch.tensor(np.log(1 / 0.07)))
    shuffled = contrastive_loss(motion, base[torch.randperm(16, generator=g)], groups, torch.tensor(np.log(1 / 0.07)))
    assert matched < 0.5 * shuffled


def test_pairs_of_one_group_are_not_negatives():
    # two pairs share an instruction and their motions are identical: with groups, the loss does not
    # try to separate them, so it equals the loss of the de-duplicated batch
    emb = torch.nn.functional.normalize(torch.randn(3, 8, generator=torch.Generator().manual_seed(2)), dim=-1)
    dup = torch.cat([emb, emb[:1]])
    with_groups = contrastive_loss(dup, dup, torch.tensor([0, 1, 2, 0]), 3.0)
    without = contrastive_loss(dup, dup, torch.tensor([0, 1, 2, 3]), 3.0)
    assert with_groups < without


def test_weights_round_trip_with_weights_only(tmp_path):
    model = MotionTextEvaluator(EvaluatorConfig(embed_dim=16, hidden=32))
    model.set_input_statistics(torch.randn(4, 120, 24, 3))
    path = save_evaluator(model, tmp_path / "ev.pt", {"note": "test", "step": 3})
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "dechoi-evaluator-1" and raw["meta"]["step"] == 3
    loaded, meta = load_evaluator(path)
    joints = torch.randn(2, 120, 24, 3)
    model.eval()
    assert torch.allclose(loaded.encode_motion(joints), model.encode_motion(joints))
    assert not any(p.requires_grad for p in loaded.parameters())
    with pytest.raises(DataFileError, match="not found"):
        load_evaluator(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(DataFileError, match="unreadable"):
        load_evaluator(tmp_path / "junk.pt")


def test_paraphrases_of_one_action_share_a_group_and_other_objects_do_not():
    texts = ["Kick the small box.", "Give the small box a kick.", "Kick the large box.", "kick the SMALL box",
             "Wave at a friend."]
    groups = text_groups(texts)
    assert groups[0] == groups[1] == groups[3]
    assert len({groups[0], groups[2], groups[4]}) == 3
    assert instruction_key("Give the small box a kick.") == "kick:smallbox"
    assert instruction_key("Wave at a friend!") == "wave at a friend"
