"""The DDP code path: two gloo processes on CPU train in lock-step."""
import socket

import pytest
import torch
import torch.multiprocessing as mp


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world: int, port: int, out_dir: str, adversarial: bool = False) -> None:
    torch.set_num_threads(1)
    from dechoi_ros.training import distributed
    from dechoi_ros.training.config import TrainConfig
    from dechoi_ros.training.trainer import Trainer
    from gen_fixtures import random_text_bank, window_tensors

    distributed.init_tcp(rank, world, port)
    try:
        data, lo, hi = window_tensors(8, frames=16)
        cfg = TrainConfig(kind="ag" if adversarial else "tg", out_dir=out_dir, width=16, layers=1, heads=2,
                          batch_size=2, max_steps=2, val_every=0, log_every=1, val_batches=1, ckpt_every_minutes=0,
                          dropout=0.0, adversarial=adversarial, adv_points=16, adv_disc_lr=1e-3)
        tr = Trainer(cfg, data, data, random_text_bank(), lo, hi)
        first = tr._order(0)
        tr.train(progress=False)
        flat = torch.cat([p.detach().flatten() for p in tr.model.parameters()])
        disc = torch.cat([p.detach().flatten() for p in tr.adversary.disc.parameters()]) if adversarial else None
        torch.save({"params": flat, "order": first, "step": tr.step, "disc": disc,
                    "lambda": float(tr.adversary.lam) if adversarial else None}, f"{out_dir}/rank{rank}.pt")
    finally:
        distributed.shutdown()


@pytest.mark.slow  # two fresh interpreters importing torch: ~40 s on the shared 2-core machine
@pytest.mark.timeout(180)
def test_two_gloo_processes_stay_in_sync(tmp_path):
    mp.spawn(_worker, args=(2, _free_port(), str(tmp_path)), nprocs=2, join=True)
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in (0, 1))
    assert r0["step"] == r1["step"] == 2
    assert torch.equal(r0["params"], r1["params"])  # gradients were averaged across ranks
    assert not set(r0["order"].tolist()) & set(r1["order"].tolist())  # each rank sees its own windows
    assert (tmp_path / "last.pt").is_file() and (tmp_path / "ema.pt").is_file()


@pytest.mark.slow  # as above
@pytest.mark.timeout(180)
def test_adversarial_ranks_keep_one_discriminator_and_one_lambda(tmp_path):
    mp.spawn(_worker, args=(2, _free_port(), str(tmp_path), True), nprocs=2, join=True)
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in (0, 1))
    assert torch.equal(r0["params"], r1["params"]) and torch.equal(r0["disc"], r1["disc"])
    assert r0["lambda"] == r1["lambda"] and (tmp_path / "disc.pt").is_file()
