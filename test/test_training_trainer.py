"""Trainer pieces: EMA warm-up, config files, data order, validation loss determinism."""
import pytest
import torch

from dechoi_ros.cli import main
from dechoi_ros.errors import DechoiError
from dechoi_ros.training.config import TrainConfig
from dechoi_ros.training.trainer import Trainer, ema_with_warmup
from gen_fixtures import random_text_bank, window_tensors


def test_ema_warms_up_then_uses_the_configured_decay():
    update = ema_with_warmup(0.999)
    avg, cur = [torch.zeros(3)], [torch.ones(3)]
    update(avg, cur, 0)  # decay 0.1: the first average mostly takes the current weights
    assert torch.allclose(avg[0], torch.full((3,), 0.9))
    avg = [torch.zeros(3)]
    update(avg, cur, 10 ** 6)  # late in training: decay 0.999
    assert torch.allclose(avg[0], torch.full((3,), 0.001))


def test_config_files_in_the_repo_are_valid():
    for kind in ("tg", "ag"):
        cfg = TrainConfig.from_yaml(f"config/train_{kind}.yaml")
        assert cfg.kind == kind and cfg.layers == 4 and cfg.heads == 4 and cfg.batch_size == 32
        assert 0 < cfg.lr <= 1e-3 and cfg.warmup_steps >= 0
    ag = TrainConfig.from_yaml("config/train_ag.yaml")
    assert ag.loss_weights == {"l1": 1.0, "fk": 1.0}
    assert TrainConfig.from_yaml("config/train_tg.yaml").loss_weights == {"l1": 0.1}


def test_bad_configs_fail_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: tg\nlearning_rate: 3\n")
    with pytest.raises(DechoiError, match="learning_rate"):
        TrainConfig.from_yaml(bad)
    with pytest.raises(DechoiError, match="does not exist"):
        TrainConfig.from_yaml(tmp_path / "none.yaml")


def test_cli_reports_config_errors_without_traceback(tmp_path, capsys):
    assert main(["train", "ag", "--config", "config/train_tg.yaml", "--data", str(tmp_path)]) == 2
    assert "configures a tg" in capsys.readouterr().err
    assert main(["train", "tg", "--config", "config/train_tg.yaml", "--data", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_epochs_visit_every_window_once_and_validation_is_repeatable(tmp_path):
    data, lo, hi = window_tensors(8, frames=16)
    cfg = TrainConfig(kind="ag", out_dir=str(tmp_path), width=16, layers=1, heads=2, batch_size=4,
                      val_batches=1, dropout=0.0)
    tr = Trainer(cfg, data, data, random_text_bank(), lo, hi)
    seen = torch.cat([tr._next_batch()["features"] for _ in range(2)])
    assert {tuple(r.flatten()[:5].tolist()) for r in seen} == {tuple(r.flatten()[:5].tolist()) for r in data.features}
    a, b = tr.validate(), tr.validate()
    assert a == b and set(a) == {"loss", "l1", "fk"}


def test_a_resumed_run_is_bit_exact(tmp_path):
    """Four steps in one go and two + a resume to four end with the same weights, EMA, optimizer and RNG."""
    data, lo, hi = window_tensors(8, frames=16)
    base = dict(kind="ag", width=16, layers=1, heads=2, batch_size=4, val_batches=1, val_every=2, log_every=2,
                ckpt_every_minutes=0, dropout=0.1)
    Trainer(TrainConfig(**base, out_dir=str(tmp_path / "a"), max_steps=4), data, data, random_text_bank(),
            lo, hi).train(progress=False)
    Trainer(TrainConfig(**base, out_dir=str(tmp_path / "b"), max_steps=2), data, data, random_text_bank(),
            lo, hi).train(progress=False)
    Trainer(TrainConfig(**base, out_dir=str(tmp_path / "b"), max_steps=4), data, data, random_text_bank(),
            lo, hi).train(resume=True, progress=False)
    a, b = (torch.load(tmp_path / name / "last.pt", weights_only=True) for name in ("a", "b"))
    for key in ("model", "ema"):
        assert a[key].keys() == b[key].keys() and all(torch.equal(a[key][k], b[key][k]) for k in a[key]), key
    for sa, sb in zip(a["optimizer"]["state"].values(), b["optimizer"]["state"].values()):
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert torch.equal(a["rng"], b["rng"]) and a["step"] == b["step"] == 4
