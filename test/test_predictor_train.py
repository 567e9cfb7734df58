"""Leave-one-out training loop: checkpoints every epoch, resumes, keeps the best-val weights."""
import json

import numpy as np
import pytest
import torch

from dechoi_ros.planning.predictor.train import TrainConfig, train_split


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _lines(folder, n, rng):
    folder.mkdir(parents=True)
    rows = []
    for p in range(n):  # pairs of walkers sharing 24 frames
        v, x0 = rng.uniform(-0.5, 0.5, 2), rng.uniform(-5, 5, 2)
        for k in range(24):
            x = x0 + k * v
            rows.append(f"{(p // 2 * 30 + k) * 10} {p} {x[0]:.3f} {x[1]:.3f}")
    (folder / "walk.txt").write_text("\n".join(rows) + "\n")


@pytest.fixture()
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("DECHOI_CACHE", str(tmp_path / "cache"))
    rng = np.random.default_rng(0)
    for part, n in (("train", 8), ("val", 4), ("test", 4)):
        _lines(tmp_path / "data" / "zara1" / part, n, rng)
    return tmp_path / "data"


def test_train_resume_and_outputs(root, tmp_path):
    out = tmp_path / "run"
    cfg = TrainConfig(split="zara1", epochs=2, batch_windows=4)
    first = train_split(cfg, out, root, progress=False)
    assert [h["epoch"] for h in first["history"]] == [1, 2]
    best = torch.load(out / "zara1.pt", weights_only=True)
    assert set(best) and all(isinstance(v, torch.Tensor) for v in best.values())
    # extending the budget resumes after epoch 2 instead of starting over
    second = train_split(TrainConfig(split="zara1", epochs=3, batch_windows=4), out, root, progress=False)
    assert [h["epoch"] for h in second["history"]] == [1, 2, 3]
    assert second["history"][:2] == first["history"]
    saved = json.loads((out / "zara1.json").read_text())
    assert saved["best_epoch"] == 1 + int(np.argmin([h["val_ade"] for h in saved["history"]]))
    assert saved["test"]["min_peds_2"]["windows"] > 0
    # a different configuration does not silently reuse the checkpoint
    other = train_split(TrainConfig(split="zara1", epochs=1, batch_windows=4, lr=0.01), out, root,
                        progress=False)
    assert len(other["history"]) == 1
