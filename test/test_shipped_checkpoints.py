"""The checkpoints in dechoi_ros/assets/checkpoints are what `dechoi demo` runs: they must load safely and sample."""
from pathlib import Path

import pytest
import torch

from dechoi_ros.data.layout import FEATURE_DIM, OBJ_POS, WINDOW
from dechoi_ros.models.pipeline import CHECKPOINT_DIR, DecHOIPipeline

SHIPPED = [Path(CHECKPOINT_DIR) / name for name in ("tg.pt", "ag.pt")]
CHOIS = Path(CHECKPOINT_DIR) / "chois.pt"
pytestmark = pytest.mark.skipif(not all(p.is_file() for p in SHIPPED), reason="no checkpoints shipped yet")


@pytest.mark.parametrize("path", SHIPPED + [CHOIS], ids=lambda p: p.name)
def test_shipped_weights_load_with_weights_only_and_have_a_model_card(path):
    data = torch.load(path, map_location="cpu", weights_only=True)
    assert data["state_dict"] and data["config"]
    card = path.with_suffix(".md")
    assert card.is_file() and "seed" in card.read_text() and "wall time" in card.read_text()


def test_shipped_pipeline_samples_a_window_that_keeps_its_conditions():
    pipe = DecHOIPipeline.from_pretrained()
    start = pipe.normalize(torch.zeros(1, FEATURE_DIM))
    start[:, 3:12] = torch.eye(3).reshape(1, 9)  # identity object rotation
    goal_m = torch.tensor([[1.2, 0.4, 0.3]])
    bps = torch.randn(1, 1024, 3, generator=torch.Generator().manual_seed(0)) * 0.2
    out = pipe.generate(start, goal_m, bps, ["Lift the box, move the box, and put down the box."],
                        sampler="dpm", steps=10, seed=0, goal_in_metres=True)
    feats = out["features_metric"]
    assert feats.shape == (1, WINDOW, FEATURE_DIM) and torch.isfinite(feats).all()
    torch.testing.assert_close(feats[0, -1, OBJ_POS], goal_m[0], atol=1e-4, rtol=0)
    torch.testing.assert_close(out["features"][0, 0], start[0], atol=1e-4, rtol=0)


def test_shipped_chois_baseline_generates_its_own_paths_between_start_and_goal():
    from dechoi_ros.diffusion.schedule import make_sampler
    from dechoi_ros.models.pipeline import load_generator
    from dechoi_ros.text import get_text_encoder

    gen, meta = load_generator(CHOIS)
    assert gen.kind == "chois" and meta["train_config"]["text_mode"] == "token"
    start = gen.normalize(torch.zeros(1, FEATURE_DIM))
    start[:, 3:12] = torch.eye(3).reshape(1, 9)
    cond = start[:, None].repeat(1, WINDOW, 1)
    cond[:, -1, OBJ_POS] = gen.normalize(torch.tensor([[1.2, 0.4, 0.3] + [0.0] * (FEATURE_DIM - 3)]))[0, OBJ_POS]
    bps = torch.randn(1, 1024, 3, generator=torch.Generator().manual_seed(0)) * 0.2
    text = get_text_encoder(meta["train_config"]["text_encoder"]).encode(["Push the box."])
    x = gen.sample(cond, bps, text, make_sampler("dpm", 10), torch.Generator().manual_seed(0))
    assert torch.equal(x[:, 0], cond[:, 0]) and torch.equal(x[:, -1, OBJ_POS], cond[:, -1, OBJ_POS])
    # nothing but start and goal is given: the middle of the object path is the model's own
    assert not torch.allclose(x[:, 1:-1, OBJ_POS], cond[:, 1:-1, OBJ_POS])
