"""The trainer's view of a real (synthetic) dataset folder; skipped when the tiny set is absent."""

import pytest
import torch

from dechoi_ros.settings import REPO_DIR

TINY = REPO_DIR / "data_cache" / "synth_tiny"
pytestmark = pytest.mark.skipif(not (TINY / "normalization_stats.json").is_file(),
                                reason=f"tiny synthetic set not built at {TINY} (dechoi data synth --out {TINY})")


def test_training_data_matches_the_dataset_normalisation_and_fk():
    import gen_fixtures  # noqa: F401  (one torch thread)
    from dechoi_ros.data.dataset import WindowDataset
    from dechoi_ros.models.generators import make_generator
    from dechoi_ros.training.data import load_training_data

    data = load_training_data(TINY)
    ds = WindowDataset(TINY, "train", "stride")
    assert len(data.train) == len(ds) and data.meta["train_windows"] == len(ds)
    assert torch.allclose(data.train.features, ds.features)
    gen = make_generator("ag", width=16, layers=1, heads=2)
    gen.set_normalization(data.feat_lo, data.feat_hi)
    metric = torch.as_tensor(ds.cache["features"][:4])
    assert torch.allclose(gen.denormalize(ds.features[:4]), metric, atol=1e-4)
    batch = data.train.batch(torch.arange(min(4, len(data.train))))
    x0 = gen.to_x(batch["features"])
    # the FK loss is ~0 on ground truth: features' rotations, root and rest offsets agree
    assert float(gen.loss(x0, x0, batch)["fk"]) < 1e-4
