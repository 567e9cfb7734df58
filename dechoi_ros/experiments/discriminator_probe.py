"""Probe: can the contact-aware discriminator D tell real windows from the action generator's at all?

Adversarial fine-tuning (Tables 5 and 7) left D at chance: hinge loss 1.995 of 2.0 after 150 D updates. This
study trains D *alone* against fixed generator samples, so the question "can D learn?" is separated from the
generator moving under it:

* real: windows of the dataset (training split: the first window of each training sequence; held-out: the
  first window of each test sequence, other subjects and other sequences);
* fake: the shipped AG's samples along the same windows' ground-truth object and root paths (the ``oracle``
  row of the tables, :func:`dechoi_ros.evaluation.methods.generate`), unguided, no foot planting, dpm 10
  steps: what the generator itself produces. Optionally (``x0`` source) the trainer's own fakes: the AG's
  one-step x0 estimate of the window noised at a uniform random step (:func:`dechoi_ros.training.trainer.
  diffusion_loss`), conditions put back (:func:`~dechoi_ros.models.discriminator.replace_conditions`);
* D's inputs come from the trainer's code path: :meth:`Adversary.points` (``object_points`` of the BPS) and
  :func:`~dechoi_ros.models.discriminator.discriminator_inputs` (FK hands/toes and the rotated object
  points, relative to the object centroid), computed once since the samples are fixed;
* D is :class:`~dechoi_ros.models.discriminator.ContactDiscriminator` at the trainer's sizes, optimised by
  :class:`~dechoi_ros.training.adversarial.Adversary`'s Adam (betas 0.5/0.999) on
  :func:`~dechoi_ros.training.adversarial.d_hinge_loss`, one real and one fake batch of the same windows per
  step (as the trainer pairs them); one run per learning rate.

Reported per run: the learning curve (train hinge loss; held-out hinge loss, window accuracy at D's own
threshold 0 on the mean frame score, per-frame accuracy, ROC AUC and margin mean D(real) - mean D(fake)).
Two baselines say whether real and fake are separable at all, independent of D: a logistic regression on
window summaries of D's frame features (means and standard deviations over time, end-effector speed and
acceleration) and one on the single frames; plus the per-feature standardised mean differences.

``dechoi eval disc-probe --data data_cache/synth_v1`` (or ``python -m dechoi_ros.experiments.discriminator_probe``)
writes ``docs/results/disc_probe.json`` / ``.csv`` / ``.png`` and ``disc_probe.md``; the generated windows are
cached under ``runs/disc_probe/``.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from dechoi_ros.models.discriminator import ContactDiscriminator, DiscriminatorConfig

#: Names of the 28 per-frame features the baselines read (D's frame features without the raw object points).
END_NAMES = ("hand_l", "hand_r", "toe_l", "toe_r")


@dataclass
class ProbeConfig:
    """What one probe run trains and measures; JSON-able."""

    data_dir: str = "data_cache/synth_v1"
    train_windows: int = 1024            # real (and as many fake) windows of the training split
    heldout_windows: int = 333           # of the held-out split (0 = all)
    train_split: str = "train"
    heldout_split: str = "test"
    mode: str = "first"                  # first window of every sequence: distinct sequences
    sampler: str = "dpm"
    sampler_steps: int = 10
    sources: tuple[str, ...] = ("samples",)   # fakes: "samples" (dpm sampling) and/or "x0" (trainer's estimate)
    lrs: tuple[float, ...] = (2e-5, 2e-4, 1e-3)
    x0_lrs: tuple[float, ...] = ()       # learning rates of the "x0" source runs (default: lrs)
    disc_steps: int = 600
    batch_size: int = 32
    eval_every: int = 25
    num_points: int = 64
    width: int = 128
    motion: bool = False                 # DiscriminatorConfig.motion: end-effector velocity/acceleration inputs
    seed: int = 0
    gen_batch_size: int = 32
    cache_dir: str = "runs/disc_probe"
    checkpoints: str = ""                # folder with tg.pt / ag.pt (default: shipped)
    trained_disc: str = ""               # an adversarial run's disc.pt, scored on the held-out windows too

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["sources"], d["lrs"], d["x0_lrs"] = list(self.sources), list(self.lrs), list(self.x0_lrs)
        return d


# ----------------------------------------------------------------------------------------------- D's inputs
@dataclass
class DiscInputs:
    """D's three input tensors for N windows: hands (N, T, 2, 3), toes (N, T, 2, 3), points (N, T, M, 3)."""

    hands: torch.Tensor
    toes: torch.Tensor
    points: torch.Tensor

    def __len__(self) -> int:
        return int(self.hands.shape[0])

    def take(self, idx) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.hands[idx], self.toes[idx], self.points[idx]

    @classmethod
    def cat(cls, parts: Sequence["DiscInputs"]) -> "DiscInputs":
        return cls(*(torch.cat([getattr(p, k) for p in parts]) for k in ("hands", "toes", "points")))


@torch.no_grad()
def disc_inputs(gen, x: torch.Tensor, rest_offsets: torch.Tensor, bps: torch.Tensor, num_points: int,
                batch_size: int = 64) -> DiscInputs:
    """D's inputs of the generator variable ``x`` (N, T, 216, the generator's normalisation), exactly as the
    adversarial trainer builds them: the object points of :meth:`Adversary.points` (farthest-point sample of the
    BPS surface points) and :func:`~dechoi_ros.models.discriminator.discriminator_inputs`."""
    from dechoi_ros.models.discriminator import discriminator_inputs, object_points

    parts = []
    for s in range(0, x.shape[0], batch_size):
        sl = slice(s, s + batch_size)
        pts = object_points(bps[sl].float(), num_points)
        parts.append(DiscInputs(*discriminator_inputs(gen, x[sl].float(), rest_offsets[sl].float(), pts)))
    return DiscInputs.cat(parts)


# ----------------------------------------------------------------------------------------------- fakes
def generate_samples(pipe, windows, sampler: str, steps: int, seed: int, batch_size: int = 32,
                     progress: bool = False) -> np.ndarray:
    """(N, T, 216) metres: the AG's unguided samples along the windows' ground-truth paths (the tables'
    ``oracle`` row, no guidance, no foot planting)."""
    from dechoi_ros.evaluation.methods import Generators, generate

    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        if progress:
            print(f"  generated {done[0]}/{len(windows)}", flush=True)

    return generate("oracle", Generators(pipe=pipe), windows.features, windows.bps, windows.text, sampler, steps,
                    seed, batch_size=batch_size, progress=tick, guidance=None, foot_lock=None)


@torch.no_grad()
def trainer_x0_fakes(gen, encoder, x_real: torch.Tensor, bps: torch.Tensor, texts: Sequence[str],
                     rest_offsets: torch.Tensor, seed: int, batch_size: int = 32) -> torch.Tensor:
    """(N, T, 216) normalised: the adversarial trainer's fakes, the generator's one-step x0 estimate of each
    window noised at a uniform random step (:func:`~dechoi_ros.training.trainer.diffusion_loss`), with the
    conditioned entries put back (:func:`~dechoi_ros.models.discriminator.replace_conditions`)."""
    from dechoi_ros.diffusion.schedule import training_scheduler
    from dechoi_ros.models.discriminator import replace_conditions
    from dechoi_ros.training.trainer import diffusion_loss

    sched = training_scheduler()
    g = torch.Generator().manual_seed(int(seed))
    was = gen.training
    gen.eval()
    out = []
    try:
        for s in range(0, x_real.shape[0], batch_size):
            sl = slice(s, s + batch_size)
            batch = {"features": _features_of(gen, x_real[sl]), "bps": bps[sl], "rest_offsets": rest_offsets[sl],
                     "text": list(texts[sl])}
            _, pred, x0 = diffusion_loss(gen, gen.denoiser, sched, batch, encoder.encode(list(texts[sl])),
                                         generator=g, return_pred=True)
            out.append(replace_conditions(gen, pred, x0))
    finally:
        gen.train(was)
    return torch.cat(out)


def _features_of(gen, x: torch.Tensor) -> torch.Tensor:
    """The batch ``features`` whose ``gen.to_x`` is ``x`` (the AG's variable is all 216 channels)."""
    if x.shape[-1] != gen.channel_index.numel():
        raise ValueError("trainer_x0_fakes needs a generator over all its channels")
    feats = torch.zeros(*x.shape[:-1], x.shape[-1], dtype=x.dtype)
    feats[..., gen.channel_index] = x
    return feats


# ----------------------------------------------------------------------------------------------- training D
def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """ROC AUC of scores (positives should score higher), by ranks (ties half)."""
    scores = np.concatenate([pos, neg])
    order = scores.argsort(kind="mergesort")
    ranks = np.empty(len(scores))
    ranks[order] = np.arange(1, len(scores) + 1)
    # average ranks of ties
    _, inv, counts = np.unique(scores, return_inverse=True, return_counts=True)
    sums = np.bincount(inv, weights=ranks)
    ranks = (sums / counts)[inv]
    n_pos, n_neg = len(pos), len(neg)
    return float((ranks[:n_pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@torch.no_grad()
def evaluate(disc: ContactDiscriminator, real: DiscInputs, fake: DiscInputs, batch_size: int = 128) -> dict[str, float]:
    """Held-out figures of D: hinge loss, window accuracy (mean frame score > 0 = real), frame accuracy,
    ROC AUC of the window scores, margin mean D(real) - mean D(fake)."""
    from dechoi_ros.training.adversarial import d_hinge_loss

    was = disc.training
    disc.eval()
    try:
        def scores(inp: DiscInputs) -> torch.Tensor:
            return torch.cat([disc(*inp.take(slice(s, s + batch_size))) for s in range(0, len(inp), batch_size)])

        sr, sf = scores(real), scores(fake)
    finally:
        disc.train(was)
    wr, wf = sr.mean(1).numpy(), sf.mean(1).numpy()
    n = len(wr) + len(wf)
    return {
        "hinge": float(d_hinge_loss(sr, sf)),
        "acc": float(((wr > 0).sum() + (wf <= 0).sum()) / n),
        "frame_acc": float(((sr > 0).float().mean() + (sf <= 0).float().mean()) / 2),
        "auc": _auc(wr, wf),
        "margin": float(sr.mean() - sf.mean()),
        "d_real": float(sr.mean()), "d_fake": float(sf.mean()),
    }


def train_discriminator(train_real: DiscInputs, train_fake: DiscInputs, held_real: DiscInputs,
                        held_fake: DiscInputs, lr: float, steps: int, batch_size: int = 32, eval_every: int = 25,
                        seed: int = 0, disc_config: DiscriminatorConfig | None = None, gen=None,
                        log=None) -> dict[str, Any]:
    """Train a fresh D alone on fixed real vs fake inputs; its curve and final held-out figures.

    Each step takes ``batch_size`` windows (a random permutation per epoch, seeded) and their real and fake
    inputs (paired, as the trainer pairs the clean batch with its x0 estimate), one Adam step of
    :class:`~dechoi_ros.training.adversarial.Adversary`'s optimiser on the hinge loss. ``curve``: one record
    per ``eval_every`` steps (and step 0) with the mean train hinge loss since the last record and
    :func:`evaluate` on the held-out inputs.
    """
    from dechoi_ros.training.adversarial import Adversary, d_hinge_loss

    if len(train_real) != len(train_fake):
        raise ValueError(f"real and fake training sets differ in size: {len(train_real)} vs {len(train_fake)}")
    cfg = disc_config or DiscriminatorConfig(num_points=int(train_real.points.shape[-2]))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed) + 104729)  # the trainer's D seed offset
        disc = ContactDiscriminator(cfg)
    adv = Adversary(gen, disc, lr)
    g = torch.Generator().manual_seed(int(seed))
    n = len(train_real)
    bs = min(int(batch_size), n)
    order, pos = torch.randperm(n, generator=g), 0
    first = evaluate(disc, held_real, held_fake)
    curve = [{"step": 0, "train_hinge": math.nan, **first}]
    running, count = 0.0, 0
    started = time.time()
    for step in range(1, int(steps) + 1):
        if pos + bs > n:
            order, pos = torch.randperm(n, generator=g), 0
        idx = order[pos:pos + bs]
        pos += bs
        loss = d_hinge_loss(disc(*train_real.take(idx)), disc(*train_fake.take(idx)))
        adv.opt.zero_grad(set_to_none=True)
        loss.backward()
        adv.opt.step()
        value = float(loss.detach())
        if not math.isfinite(value):
            raise FloatingPointError(f"discriminator loss became {value} at step {step}")
        running += value
        count += 1
        if step % int(eval_every) == 0 or step == int(steps):
            rec = {"step": step, "train_hinge": running / count, **evaluate(disc, held_real, held_fake)}
            curve.append(rec)
            running, count = 0.0, 0
            if log is not None:
                log(f"  lr {lr:g} step {step}: train hinge {rec['train_hinge']:.3f}, held-out hinge "
                    f"{rec['hinge']:.3f} acc {rec['acc']:.3f} auc {rec['auc']:.3f} margin {rec['margin']:.3f}")
    return {"lr": float(lr), "steps": int(steps), "batch_size": bs, "wall_s": time.time() - started,
            "curve": curve, "final": curve[-1], "best_acc": max(r["acc"] for r in curve), "disc": disc}


# ----------------------------------------------------------------------------------------------- baselines
def frame_table(inp: DiscInputs) -> torch.Tensor:
    """(N, T, 28) the contact part of D's frame features: end effectors (12), nearest-point offsets (12),
    nearest-point distances (4) (:meth:`ContactDiscriminator.frame_features` without the raw object points)."""
    feats = ContactDiscriminator.frame_features(inp.hands, inp.toes, inp.points)
    m3 = inp.points.shape[-2] * 3
    return torch.cat([feats[..., :12], feats[..., 12 + m3:]], dim=-1)


def frame_feature_names() -> list[str]:
    names = [f"{e}_{a}" for e in END_NAMES for a in "xyz"]
    names += [f"{e}_near_{a}" for e in END_NAMES for a in "xyz"]
    return names + [f"{e}_dist" for e in END_NAMES]


def window_summary(inp: DiscInputs, fps: float = 30.0) -> tuple[np.ndarray, list[str]]:
    """(N, F) per-window summaries: mean and std over time of :func:`frame_table`, and per end effector the mean
    and max speed (m/s) and mean acceleration magnitude (m/s^2); with their names."""
    ft = frame_table(inp)
    ends = torch.cat([inp.hands, inp.toes], dim=-2)  # (N, T, 4, 3)
    vel = (ends[:, 1:] - ends[:, :-1]).norm(dim=-1) * fps  # (N, T-1, 4)
    acc = (ends[:, 2:] - 2 * ends[:, 1:-1] + ends[:, :-2]).norm(dim=-1) * fps * fps
    cols = [ft.mean(1), ft.std(1), vel.mean(1), vel.amax(1), acc.mean(1)]
    base = frame_feature_names()
    names = [f"mean_{n}" for n in base] + [f"std_{n}" for n in base]
    names += [f"speed_mean_{e}" for e in END_NAMES] + [f"speed_max_{e}" for e in END_NAMES]
    names += [f"accel_mean_{e}" for e in END_NAMES]
    return torch.cat(cols, dim=-1).double().numpy(), names


def logistic_accuracy(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray,
                      c: float = 1.0) -> float:
    """Held-out accuracy of a standardised L2 logistic regression."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    model = make_pipeline(StandardScaler(), LogisticRegression(C=c, max_iter=2000))
    model.fit(x_train, y_train)
    return float(model.score(x_test, y_test))


def separability(train_real: DiscInputs, train_fake: DiscInputs, held_real: DiscInputs, held_fake: DiscInputs,
                 max_frames: int = 20000, seed: int = 0, top: int = 10) -> dict[str, Any]:
    """Whether real and fake are separable without D: logistic regressions on window summaries and on single
    frames (held-out accuracy), and the window summaries' largest standardised mean differences
    |mean_real - mean_fake| / pooled std (training split)."""
    sr, names = window_summary(train_real)
    sf, _ = window_summary(train_fake)
    hr, _ = window_summary(held_real)
    hf, _ = window_summary(held_fake)
    xtr, ytr = np.concatenate([sr, sf]), np.r_[np.ones(len(sr)), np.zeros(len(sf))]
    xte, yte = np.concatenate([hr, hf]), np.r_[np.ones(len(hr)), np.zeros(len(hf))]
    out: dict[str, Any] = {"window_logreg_acc": logistic_accuracy(xtr, ytr, xte, yte),
                           "window_features": len(names)}
    speed_cols = [i for i, n in enumerate(names) if n.startswith(("speed_", "accel_"))]
    out["window_logreg_acc_motion_only"] = logistic_accuracy(xtr[:, speed_cols], ytr, xte[:, speed_cols], yte)
    static_cols = [i for i, n in enumerate(names) if n.startswith("mean_")]
    out["window_logreg_acc_means_only"] = logistic_accuracy(xtr[:, static_cols], ytr, xte[:, static_cols], yte)
    rng = np.random.default_rng(seed)

    def frames(inp: DiscInputs) -> np.ndarray:
        f = frame_table(inp).reshape(-1, 28).double().numpy()
        return f[rng.choice(len(f), size=min(max_frames, len(f)), replace=False)]

    fr, ff, gr, gf = frames(train_real), frames(train_fake), frames(held_real), frames(held_fake)
    out["frame_logreg_acc"] = logistic_accuracy(np.concatenate([fr, ff]), np.r_[np.ones(len(fr)), np.zeros(len(ff))],
                                                np.concatenate([gr, gf]), np.r_[np.ones(len(gr)), np.zeros(len(gf))])
    pooled = np.sqrt(0.5 * (sr.var(0) + sf.var(0))) + 1e-12
    smd = (sr.mean(0) - sf.mean(0)) / pooled
    order = np.argsort(-np.abs(smd))[:top]
    out["top_smd"] = [{"feature": names[i], "smd": float(smd[i]), "real_mean": float(sr[:, i].mean()),
                       "fake_mean": float(sf[:, i].mean())} for i in order]
    out["input_scale"] = {k: {"real_std": float(getattr(train_real, k).std()),
                              "fake_std": float(getattr(train_fake, k).std()),
                              "mean_abs_diff_paired": float((getattr(train_real, k) - getattr(train_fake, k))
                                                            .abs().mean())}
                          for k in ("hands", "toes", "points")}
    return out


def score_trained_disc(path: str | Path, held_real: DiscInputs, held_fake: DiscInputs,
                       loaded: tuple[ContactDiscriminator, dict] | None = None) -> dict[str, Any]:
    """A trained discriminator (an adversarial run's ``disc.pt``, or ``loaded``: what
    :func:`~dechoi_ros.models.discriminator.load_discriminator` read from it) on the held-out real vs generated
    windows: the run's own "D accuracy", on sampled windows rather than the trainer's easier one-step x0 fakes."""
    from dechoi_ros.errors import DechoiError
    from dechoi_ros.models.discriminator import load_discriminator
    from dechoi_ros.settings import repo_relative

    disc, meta = loaded if loaded is not None else load_discriminator(path)
    points = int(held_real.points.shape[-2])
    if disc.config.num_points != points:
        raise DechoiError(f"{path}: the discriminator takes {disc.config.num_points} object points, the probe's "
                          f"inputs have {points}")
    with torch.no_grad():
        figures = evaluate(disc, held_real, held_fake)
    return {"path": repo_relative(Path(path)), "step": meta.get("step"), "motion": bool(disc.config.motion),
            **figures}


def heldout_windows(data_dir: str | Path, n: int, seed: int = 0):
    """The probe's held-out windows: ``n`` of the test split's first windows (a seeded subset; 0 or more than the
    split = all), as :func:`run_probe` takes them for ``--heldout-windows n``."""
    return _windows(ProbeConfig(data_dir=str(data_dir), seed=seed), "test", n)


def own_disc_accuracy(path: str | Path, pipe, windows, sampler: str = "dpm", steps: int = 10, seed: int = 0,
                      batch_size: int = 32, num_points: int = 64) -> dict[str, Any]:
    """A run's own ``disc.pt`` on ``windows`` (with ``rest_offsets``): real vs ``pipe``'s AG's sampled windows along
    their ground-truth paths (unguided, no foot planting), D's inputs in that AG's normalisation: what
    ``dechoi eval disc-probe --trained-disc`` reports (:func:`run_probe` with :func:`score_trained_disc`), without
    the probe's own D. Adds the sampling time (``sampling_s``) and the windows' count."""
    from dechoi_ros.errors import DataFileError
    from dechoi_ros.models.discriminator import load_discriminator

    if windows.rest_offsets is None:
        raise DataFileError("own D accuracy: the windows have no rest_offsets (rebuild the window cache)")
    loaded = load_discriminator(path)
    ag = pipe.ag
    offsets = torch.as_tensor(windows.rest_offsets, dtype=torch.float32)
    bps = torch.as_tensor(windows.bps)
    real = disc_inputs(ag, ag.normalize(torch.as_tensor(windows.features)), offsets, bps, num_points)
    t0 = time.time()
    metric = generate_samples(pipe, windows, sampler, steps, seed, batch_size)
    sampling_s = time.time() - t0
    fake = disc_inputs(ag, ag.normalize(torch.as_tensor(metric)), offsets, bps, num_points)
    return {**score_trained_disc(path, real, fake, loaded), "windows": len(windows),
            "sampling_s": round(sampling_s, 1)}


# ----------------------------------------------------------------------------------------------- the study
def _cache_key(cfg: ProbeConfig, split: str, n: int, source: str) -> str:
    from dechoi_ros.settings import REPO_DIR

    ckpt = Path(cfg.checkpoints) if cfg.checkpoints else REPO_DIR / "dechoi_ros" / "assets" / "checkpoints"
    h = hashlib.sha1()
    for name in ("ag.pt",):
        st = (ckpt / name).stat()
        h.update(f"{name}:{st.st_size}:{int(st.st_mtime)}".encode())
    h.update(json.dumps([str(Path(cfg.data_dir).resolve()), split, cfg.mode, n, source, cfg.sampler,
                         cfg.sampler_steps, cfg.seed]).encode())
    return h.hexdigest()[:12]


def _windows(cfg: ProbeConfig, split: str, n: int):
    from dechoi_ros.evaluation.testset import TestWindows

    w = TestWindows.from_data_dir(cfg.data_dir, split, cfg.mode)
    if w.rest_offsets is None:
        from dechoi_ros.errors import DataFileError
        raise DataFileError(f"{cfg.data_dir} ({split}): the window cache has no rest_offsets (rebuild it)")
    if n and n < len(w):  # a seeded subset spread over the split (its first windows are one subject's)
        idx = np.sort(np.random.default_rng(cfg.seed).choice(len(w), size=n, replace=False))
        w = w.subset(idx)
    return w


def _fake_x(cfg: ProbeConfig, pipe, windows, split: str, source: str, log) -> torch.Tensor:
    """The normalised fake variable of ``windows`` from ``source``, cached under ``cfg.cache_dir``."""
    path = Path(cfg.cache_dir) / f"fake_{split}_{source}_{_cache_key(cfg, split, len(windows), source)}.pt"
    if path.is_file():
        log(f"fakes ({split}, {source}): cached {path}")
        return torch.load(path, map_location="cpu", weights_only=True)["x"]
    t0 = time.time()
    ag = pipe.ag
    if source == "samples":
        metric = generate_samples(pipe, windows, cfg.sampler, cfg.sampler_steps, cfg.seed, cfg.gen_batch_size)
        x = ag.normalize(torch.as_tensor(metric))
    elif source == "x0":
        x_real = ag.normalize(torch.as_tensor(windows.features))
        x = trainer_x0_fakes(ag, pipe.text_encoder, x_real, torch.as_tensor(windows.bps), windows.text,
                             torch.as_tensor(windows.rest_offsets, dtype=torch.float32), cfg.seed,
                             cfg.gen_batch_size)
    else:
        raise ValueError(f"unknown fake source {source!r}")
    log(f"fakes ({split}, {source}): {len(windows)} windows in {time.time() - t0:.0f} s")
    from dechoi_ros.models.checkpoint import atomic_save

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save({"x": x.contiguous()}, path)
    return x


def run_probe(cfg: ProbeConfig, log=print) -> dict[str, Any]:
    """The whole study: windows, fakes, D's inputs, baselines, one D per (source, learning rate)."""
    from dechoi_ros.models.pipeline import DecHOIPipeline

    started = time.time()
    trained = None
    if cfg.trained_disc:  # read before the hours of sampling and training, so a bad path fails at once
        from dechoi_ros.models.discriminator import load_discriminator

        trained = load_discriminator(cfg.trained_disc)
    pipe = DecHOIPipeline.from_pretrained(cfg.checkpoints or None)
    ag = pipe.ag
    sets = {}
    for role, split, n in (("train", cfg.train_split, cfg.train_windows),
                           ("heldout", cfg.heldout_split, cfg.heldout_windows)):
        w = _windows(cfg, split, n)
        x_real = ag.normalize(torch.as_tensor(w.features))
        offsets = torch.as_tensor(w.rest_offsets, dtype=torch.float32)
        bps = torch.as_tensor(w.bps)
        real = disc_inputs(ag, x_real, offsets, bps, cfg.num_points)
        fakes = {src: disc_inputs(ag, _fake_x(cfg, pipe, w, split, src, log), offsets, bps, cfg.num_points)
                 for src in cfg.sources}
        sets[role] = {"windows": len(w), "sequences": len(set(w.seq_name)), "source": w.source, "real": real,
                      "fakes": fakes}
    train_ids = set(_windows(cfg, cfg.train_split, cfg.train_windows).seq_name)
    held_ids = set(_windows(cfg, cfg.heldout_split, cfg.heldout_windows).seq_name)
    result: dict[str, Any] = {
        "config": cfg.to_dict(),
        "sizes": {role: {k: s[k] for k in ("windows", "sequences", "source")} for role, s in sets.items()},
        "shared_sequences": len(train_ids & held_ids), "sources": {}}
    prep_s = time.time() - started
    for src in cfg.sources:
        tr, trf = sets["train"]["real"], sets["train"]["fakes"][src]
        hr, hf = sets["heldout"]["real"], sets["heldout"]["fakes"][src]
        t0 = time.time()
        sep = separability(tr, trf, hr, hf, seed=cfg.seed)
        sep["wall_s"] = time.time() - t0
        log(f"[{src}] baselines: window logreg {sep['window_logreg_acc']:.3f}, frame logreg "
            f"{sep['frame_logreg_acc']:.3f}")
        runs = []
        for lr in (cfg.x0_lrs or cfg.lrs) if src == "x0" else cfg.lrs:
            run = train_discriminator(tr, trf, hr, hf, lr, cfg.disc_steps, cfg.batch_size, cfg.eval_every, cfg.seed,
                                      DiscriminatorConfig(width=cfg.width, num_points=cfg.num_points,
                                                          motion=cfg.motion), ag, log)
            run.pop("disc")
            runs.append(run)
        result["sources"][src] = {"baselines": sep, "runs": runs}
        if trained is not None:
            result["sources"][src]["trained_disc"] = score_trained_disc(cfg.trained_disc, hr, hf, trained)
    result["wall_s"] = {"total": time.time() - started, "prepare": prep_s}
    return result


# ----------------------------------------------------------------------------------------------- outputs
def write_outputs(result: dict[str, Any], out_stem: str | Path, command: str = "") -> dict[str, Path]:
    """``<stem>.json``, ``<stem>.csv`` (every curve point), ``<stem>.png`` (curves) and ``<stem>.md``."""
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = {"json": stem.with_suffix(".json"), "csv": stem.with_suffix(".csv"), "png": stem.with_suffix(".png"),
             "markdown": stem.with_suffix(".md")}
    result = dict(result, command=command)
    paths["json"].write_text(json.dumps(result, indent=1, default=float), encoding="utf-8")
    keys = ("step", "train_hinge", "hinge", "acc", "frame_acc", "auc", "margin", "d_real", "d_fake")
    with open(paths["csv"], "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("source", "lr") + keys)
        for src, block in result["sources"].items():
            for run in block["runs"]:
                for rec in run["curve"]:
                    w.writerow([src, f"{run['lr']:g}"] + [f"{rec[k]:.6g}" if isinstance(rec[k], float) else rec[k]
                                                          for k in keys])
    _plot(result, paths["png"])
    paths["markdown"].write_text(format_markdown(result, command, paths), encoding="utf-8")
    return paths


def _plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for src, block in result["sources"].items():
        style = "-" if src == "samples" else "--"
        for run in block["runs"]:
            steps = [r["step"] for r in run["curve"]]
            label = f"{src}, lr {run['lr']:g}"
            axes[0].plot(steps, [r["acc"] for r in run["curve"]], style, label=label)
            axes[1].plot(steps, [r["hinge"] for r in run["curve"]], style, label=label)
        axes[0].axhline(block["baselines"]["window_logreg_acc"], color="grey", ls=":", lw=1)
    axes[0].axhline(0.5, color="k", lw=0.5)
    axes[0].set(xlabel="D steps", ylabel="held-out window accuracy", title="D alone: real vs AG windows",
                ylim=(0.4, 1.0))
    axes[1].set(xlabel="D steps", ylabel="held-out hinge loss (2 = chance at 0)", title="held-out hinge loss")
    axes[0].legend(fontsize=8)
    axes[0].text(0.01, 0.02, "dotted: logistic regression on window summaries", transform=axes[0].transAxes,
                 fontsize=7, color="grey")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_markdown(result: dict[str, Any], command: str = "", paths: dict[str, Path] | None = None) -> str:
    from dechoi_ros.settings import repo_relative

    cfg = result["config"]
    sz = result["sizes"]
    lines = ["## Discriminator probe: D trained alone on real vs generated windows", ""]
    lines += [f"Real: {sz['train']['windows']} windows of {sz['train']['source']} (training), "
              f"{sz['heldout']['windows']} of {sz['heldout']['source']} (held out: other subjects, "
              f"{result['shared_sequences']} sequences shared). Fake: the same windows generated by "
              + (f"the AG of {cfg['checkpoints']} " if cfg.get("checkpoints") else "the shipped AG ")
              + f"along their ground-truth paths, unguided, {cfg['sampler']} {cfg['sampler_steps']} steps "
              "('samples'); "
              + ("'x0': the adversarial trainer's own fakes (one-step x0 estimate at a uniform random noise step, "
                 "conditions put back). " if "x0" in result["sources"] else "")
              + f"D: ContactDiscriminator (width {cfg['width']}, {cfg['num_points']} object points"
              + (", motion inputs: end-effector velocity and acceleration" if cfg.get("motion") else "")
              + "), inputs from the "
              f"trainer's code path, Adam betas 0.5/0.999, hinge loss, batch {cfg['batch_size']} real + "
              f"{cfg['batch_size']} fake, {cfg['disc_steps']} steps, seed {cfg['seed']}. Accuracy: window mean "
              "frame score > 0 = real, on the balanced held-out set.", ""]
    lines += ["| fakes | lr | acc @150 | acc final | best acc | AUC final | held-out hinge final | margin final | "
              "wall [s] |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for src, block in result["sources"].items():
        for run in block["runs"]:
            at150 = min(run["curve"], key=lambda r: abs(r["step"] - 150))
            f = run["final"]
            lines.append(f"| {src} | {run['lr']:g} | {at150['acc']:.3f} | {f['acc']:.3f} | {run['best_acc']:.3f} | "
                         f"{f['auc']:.3f} | {f['hinge']:.3f} | {f['margin']:.3f} | {run['wall_s']:.0f} |")
    for src, block in result["sources"].items():
        t = block.get("trained_disc")
        if t:
            lines += ["", f"Trained D `{t['path']}` (step {t['step']}"
                      + (", motion inputs" if t.get("motion") else "") + f") on the held-out real vs {src} windows: "
                      f"accuracy {t['acc']:.3f}, AUC {t['auc']:.3f}, hinge {t['hinge']:.3f}, margin {t['margin']:.3f}."]
    lines += ["", "Separability without D (held-out accuracy of a standardised logistic regression):", "",
              "| fakes | window summaries | motion only (speed, accel) | per-window means only | single frames |",
              "|---|---:|---:|---:|---:|"]
    for src, block in result["sources"].items():
        b = block["baselines"]
        lines.append(f"| {src} | {b['window_logreg_acc']:.3f} | {b['window_logreg_acc_motion_only']:.3f} | "
                     f"{b['window_logreg_acc_means_only']:.3f} | {b['frame_logreg_acc']:.3f} |")
    for src, block in result["sources"].items():
        lines += ["", f"Largest standardised mean differences, real vs {src} (training windows):", "",
                  "| feature | SMD | real mean | fake mean |", "|---|---:|---:|---:|"]
        for row in block["baselines"]["top_smd"]:
            lines.append(f"| {row['feature']} | {row['smd']:+.2f} | {row['real_mean']:.4g} | {row['fake_mean']:.4g} |")
    lines += ["", f"Wall time: {result['wall_s']['total']:.0f} s in all ({result['wall_s']['prepare']:.0f} s windows, "
              "fakes and inputs; generated windows cached under " + f"{cfg['cache_dir']}); one torch thread.", ""]
    if command:
        lines.append(f"Command: `{command}`.")
    if paths:
        lines.append("Files: " + ", ".join(repo_relative(p) for k, p in paths.items() if k != "markdown") + ".")
    notes = result.get("notes")
    if notes:
        lines += [""] + list(notes)
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The module's own parser (the same options as ``dechoi eval disc-probe``)."""
    p = argparse.ArgumentParser(prog="python -m dechoi_ros.experiments.discriminator_probe",
                                description=__doc__.split("\n\n")[0])
    d = ProbeConfig()
    p.add_argument("--data", default=d.data_dir, help="dataset folder")
    p.add_argument("--train-windows", type=int, default=d.train_windows, dest="train_windows")
    p.add_argument("--heldout-windows", type=int, default=d.heldout_windows, dest="heldout_windows",
                   help="held-out windows (0 = all of the split)")
    p.add_argument("--sources", default=",".join(d.sources), help="fakes: samples and/or x0 (comma-separated)")
    p.add_argument("--lrs", default=",".join(f"{v:g}" for v in d.lrs), help="D learning rates (comma-separated)")
    p.add_argument("--x0-lrs", default="", dest="x0_lrs", help="learning rates of the x0 runs (default: --lrs)")
    p.add_argument("--disc-steps", type=int, default=d.disc_steps, dest="disc_steps")
    p.add_argument("--batch-size", type=int, default=d.batch_size, dest="batch_size")
    p.add_argument("--eval-every", type=int, default=d.eval_every, dest="eval_every")
    p.add_argument("--sampler", default=d.sampler, choices=("ddpm", "ddim", "dpm"))
    p.add_argument("--sampler-steps", type=int, default=d.sampler_steps, dest="sampler_steps")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--checkpoints", default="", help="folder with tg.pt and ag.pt (default: shipped)")
    p.add_argument("--cache-dir", default=d.cache_dir, dest="cache_dir")
    p.add_argument("--motion", action="store_true", help="D with end-effector velocity/acceleration inputs")
    p.add_argument("--trained-disc", default="", dest="trained_disc", help="an adversarial run's disc.pt to score")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default="docs/results/disc_probe", help="output stem (.json/.csv/.png/.md)")
    return p


def config_from_args(args: argparse.Namespace) -> ProbeConfig:
    from dechoi_ros.errors import DechoiError

    def floats(text: str) -> tuple[float, ...]:
        try:
            vals = tuple(float(v) for v in str(text).split(",") if v.strip())
        except ValueError:
            raise DechoiError(f"learning rates must be comma-separated numbers, got {text!r}") from None
        if any(not (math.isfinite(v) and 0 < v <= 1) for v in vals):
            raise DechoiError(f"learning rates must be in (0, 1], got {text!r}")
        return vals

    sources = tuple(s.strip() for s in str(args.sources).split(",") if s.strip())
    if not sources or any(s not in ("samples", "x0") for s in sources):
        raise DechoiError(f"--sources must name samples and/or x0, got {args.sources!r}")
    lrs = floats(args.lrs)
    if not lrs:
        raise DechoiError("--lrs: at least one learning rate")
    for name in ("train_windows", "disc_steps", "batch_size", "eval_every", "sampler_steps"):
        if getattr(args, name) < 1:
            raise DechoiError(f"--{name.replace('_', '-')} must be >= 1")
    if args.heldout_windows < 0:
        raise DechoiError("--heldout-windows must be >= 0")
    return ProbeConfig(data_dir=args.data, train_windows=args.train_windows, heldout_windows=args.heldout_windows,
                       sampler=args.sampler, sampler_steps=args.sampler_steps, sources=sources, lrs=lrs,
                       x0_lrs=floats(args.x0_lrs), disc_steps=args.disc_steps, batch_size=args.batch_size,
                       eval_every=args.eval_every, seed=args.seed, motion=bool(getattr(args, "motion", False)),
                       cache_dir=args.cache_dir, checkpoints=args.checkpoints,
                       trained_disc=str(getattr(args, "trained_disc", "") or ""))


def run_cli(args: argparse.Namespace, command: str) -> int:
    """Run the study from parsed arguments and write its outputs; prints the Markdown."""
    from dechoi_ros.errors import DataFileError
    from dechoi_ros.settings import repo_relative

    cfg = config_from_args(args)
    if not Path(cfg.data_dir).is_dir():
        raise DataFileError(f"--data {cfg.data_dir}: no such dataset folder")
    torch.set_num_threads(max(1, int(args.threads)))
    result = run_probe(cfg, log=lambda msg: print(msg, flush=True))
    paths = write_outputs(result, args.out, command)
    print(paths["markdown"].read_text())
    for kind, path in paths.items():
        print(f"wrote {kind}: {repo_relative(path)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    import shlex
    import sys

    from dechoi_ros.errors import DechoiError
    from dechoi_ros.settings import repo_relative_text

    args = build_parser().parse_args(argv)
    words = sys.argv[1:] if argv is None else list(argv)
    command = repo_relative_text("python -m dechoi_ros.experiments.discriminator_probe "
                                 + " ".join(shlex.quote(w) for w in words))
    try:
        return run_cli(args, command)
    except DechoiError as err:
        print(f"error: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
