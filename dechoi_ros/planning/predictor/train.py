"""Leave-one-out training and evaluation of Social-STGCNN on ETH/UCY.

For a split: train on its ``train/`` folder, keep the epoch with the lowest
best-of-20 ADE on ``val/``, evaluate that epoch on ``test/``.  A batch is a
disjoint union of windows (one block-diagonal graph): it stands for the
reference's gradient accumulation over 128 graphs, far faster on a CPU; it
differs in that BatchNorm sees the whole batch and the loss is averaged over
agents rather than over graphs.  A checkpoint is written every epoch and
training resumes from it.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from dechoi_ros.planning.predictor.eth_ucy import OBS_LEN, WindowSet, load_windows, split_folder
from dechoi_ros.planning.predictor.metrics import best_of_k
from dechoi_ros.planning.predictor.social_stgcnn import (GraphBatch, SocialSTGCNN, bivariate_nll,
                                                          sample_displacements)


@dataclass
class TrainConfig:
    """Everything that determines a training run (saved in the checkpoint and model card)."""

    split: str = "eth"
    epochs: int = 60
    optimizer: str = "adam"  # "adam" or "sgd" (the reference: SGD lr 0.01)
    lr: float = 0.003
    lr_step: int = 40  # epochs between lr decays
    lr_gamma: float = 0.2
    batch_windows: int = 128
    augment_rotation: bool = True
    grad_clip: float = 10.0
    num_samples: int = 20
    seed: int = 0
    min_peds_train: int = 1
    extra: dict = field(default_factory=dict)  # free-form notes recorded with the run


@dataclass
class Batch:
    """Tensors of a disjoint union of windows."""

    obs_rel: torch.Tensor  # (P, 8, 2)
    pred_rel: torch.Tensor  # (P, 12, 2)
    last_obs: torch.Tensor  # (P, 2)
    pred_abs: torch.Tensor  # (P, 12, 2)
    graph: GraphBatch


def _rotate(xy: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """Rotate ``(P, T, 2)`` points of agent ``p`` by ``ang[p]`` radians about the origin."""
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], -1).astype(np.float32)


def make_batch(ws: WindowSet, idx: np.ndarray, rotations: np.ndarray | None = None) -> Batch:
    """Stack windows ``idx``; ``rotations`` (angles, one per window) rotate each window's motion.

    The velocity graph only depends on distances between velocities, so a
    rotation leaves it unchanged.
    """
    rows = np.concatenate([np.arange(ws.starts[w], ws.starts[w + 1]) for w in idx])
    rel = ws.rel[rows]
    absn = ws.abs[rows]
    if rotations is not None:
        ang = np.repeat(rotations, ws.sizes()[idx])
        rel, absn = _rotate(rel, ang), _rotate(absn, ang)
    graphs = [ws.window(w)[2] for w in idx]
    return Batch(torch.from_numpy(np.ascontiguousarray(rel[:, :OBS_LEN])),
                 torch.from_numpy(np.ascontiguousarray(rel[:, OBS_LEN:])),
                 torch.from_numpy(np.ascontiguousarray(absn[:, OBS_LEN - 1])),
                 torch.from_numpy(np.ascontiguousarray(absn[:, OBS_LEN:])),
                 GraphBatch.from_dense(graphs))


def batches(n: int, size: int, rng: np.random.Generator | None) -> list[np.ndarray]:
    """Window index groups, shuffled when ``rng`` is given."""
    order = rng.permutation(n) if rng is not None else np.arange(n)
    return [order[i:i + size] for i in range(0, n, size)]


@torch.no_grad()
def evaluate(model: SocialSTGCNN, ws: WindowSet, num_samples: int = 20, seed: int = 0,
             batch_windows: int = 256) -> dict[str, float]:
    """Best-of-``num_samples`` ADE/FDE per agent (metres) and mean NLL over ``ws``."""
    model.eval()
    gen = torch.Generator().manual_seed(seed)
    ades, fdes, nll, count = [], [], 0.0, 0
    for idx in batches(len(ws), batch_windows, None):
        b = make_batch(ws, idx)
        params = model(b.obs_rel, b.graph)
        nll += float(bivariate_nll(params, b.pred_rel).sum())
        count += params.shape[0] * params.shape[1]
        disp = sample_displacements(params, num_samples, gen)
        paths = b.last_obs[None, :, None] + torch.cumsum(disp, dim=2)
        a, f = best_of_k(paths.numpy(), b.pred_abs.numpy())
        ades.append(a)
        fdes.append(f)
    a, f = np.concatenate(ades), np.concatenate(fdes)
    return {"ade": float(a.mean()), "fde": float(f.mean()), "nll": nll / max(count, 1),
            "agents": int(len(a)), "windows": int(len(ws))}


def _make_optimizer(cfg: TrainConfig, model: SocialSTGCNN):
    if cfg.optimizer == "sgd":
        opt = torch.optim.SGD(model.parameters(), lr=cfg.lr)
    elif cfg.optimizer == "adam":
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    else:
        raise ValueError(f"unknown optimizer {cfg.optimizer!r}")
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=cfg.lr_step, gamma=cfg.lr_gamma)
    return opt, sched


def train_epoch(model: SocialSTGCNN, opt: torch.optim.Optimizer, ws: WindowSet, cfg: TrainConfig,
                rng: np.random.Generator) -> float:
    """One pass over the training windows; returns the mean NLL."""
    model.train()
    total, count = 0.0, 0
    for idx in batches(len(ws), cfg.batch_windows, rng):
        rot = rng.uniform(0, 2 * np.pi, len(idx)) if cfg.augment_rotation else None
        b = make_batch(ws, idx, rot)
        loss = bivariate_nll(model(b.obs_rel, b.graph), b.pred_rel).mean()
        opt.zero_grad()
        loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
    return total / max(count, 1)


def train_split(cfg: TrainConfig, out_dir: Path, root: Path | None = None,
                progress: bool = True) -> dict:
    """Train one leave-one-out split, resuming from ``out_dir/<split>_ckpt.pt``.

    A checkpoint of the same configuration (the epoch budget aside) is resumed;
    with ``cfg.epochs`` equal to the epochs already done it only re-evaluates.

    Writes ``<split>.pt`` (best-val state_dict), ``<split>_ckpt.pt`` and
    ``<split>.json`` (config, history, val/test metrics, wall time).
    """
    from tqdm import tqdm

    from dechoi_ros.io_safety import atomic_torch_save, atomic_write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    train_ws = load_windows(split_folder(cfg.split, "train", root), min_peds=cfg.min_peds_train)
    val_ws = load_windows(split_folder(cfg.split, "val", root))
    model = SocialSTGCNN()
    opt, sched = _make_optimizer(cfg, model)
    rng = np.random.default_rng(cfg.seed)
    ckpt_path = out_dir / f"{cfg.split}_ckpt.pt"
    state = {"epoch": 0, "best_ade": float("inf"), "best_epoch": -1, "history": [], "wall_s": 0.0}
    if ckpt_path.exists():
        from dechoi_ros.errors import DataFileError

        try:  # tensors, dicts, numbers and strings only: a foreign or tampered file cannot run code
            ck = torch.load(ckpt_path, map_location="cpu", weights_only=True)
            ck["config"], ck["state"]["epoch"]
        except Exception as err:
            raise DataFileError(f"{ckpt_path}: unreadable predictor checkpoint ({type(err).__name__}); "
                                f"delete it to start this split over") from None
        # Same run if everything but the epoch budget matches: a run can be extended, or
        # stopped early and finalised with ``epochs`` = the epochs done.
        same = {k: v for k, v in ck["config"].items() if k != "epochs"} == \
            {k: v for k, v in asdict(cfg).items() if k != "epochs"}
        if same and ck["state"]["epoch"] <= cfg.epochs:
            model.load_state_dict(ck["model"])
            opt.load_state_dict(ck["opt"])
            sched.load_state_dict(ck["sched"])
            rng.bit_generator.state = ck["rng"]
            torch.set_rng_state(ck["torch_rng"])
            state = ck["state"]
    bar = tqdm(range(state["epoch"], cfg.epochs), desc=f"train {cfg.split}", disable=not progress,
               initial=state["epoch"], total=cfg.epochs)
    for epoch in bar:
        t0 = time.time()
        loss = train_epoch(model, opt, train_ws, cfg, rng)
        sched.step()
        val = evaluate(model, val_ws, cfg.num_samples, seed=cfg.seed)
        state["history"].append({"epoch": epoch + 1, "train_nll": loss, "val_ade": val["ade"],
                                 "val_fde": val["fde"], "val_nll": val["nll"]})
        if val["ade"] < state["best_ade"]:
            state["best_ade"], state["best_epoch"] = val["ade"], epoch + 1
            atomic_torch_save(model.state_dict(), out_dir / f"{cfg.split}.pt")
        state["epoch"] = epoch + 1
        state["wall_s"] += time.time() - t0
        # write then rename: a kill never leaves half a checkpoint
        atomic_torch_save({"config": asdict(cfg), "model": model.state_dict(), "opt": opt.state_dict(),
                           "sched": sched.state_dict(), "rng": rng.bit_generator.state,
                           "torch_rng": torch.get_rng_state(), "state": state}, ckpt_path)
        bar.set_postfix(nll=f"{loss:.3f}", val_ade=f"{val['ade']:.3f}", best=state["best_epoch"])
    model.load_state_dict(torch.load(out_dir / f"{cfg.split}.pt", weights_only=True))
    result = {"config": asdict(cfg), "torch": torch.__version__,
              "best_epoch": state["best_epoch"], "wall_s": state["wall_s"],
              "history": state["history"], "val": evaluate(model, val_ws, cfg.num_samples, cfg.seed),
              "test": evaluate_split(model, cfg.split, root, cfg.num_samples, cfg.seed)}
    atomic_write_json(out_dir / f"{cfg.split}.json", result, indent=1)
    return result


def evaluate_split(model: SocialSTGCNN, split: str, root: Path | None = None, num_samples: int = 20,
                   seed: int = 0) -> dict[str, dict]:
    """Test metrics with all windows (``min_peds=1``) and the reference protocol (``min_peds=2``)."""
    out = {}
    for min_peds in (1, 2):
        ws = load_windows(split_folder(split, "test", root), min_peds=min_peds, progress=False)
        out[f"min_peds_{min_peds}"] = evaluate(model, ws, num_samples, seed)
    return out
