"""Contrastive training of the motion-text evaluator on the synthetic training subjects.

Windows: every stride-30 window of the training split; the subjects in
``val_subjects`` are held out to pick the best step by validation R-precision
(the test subjects are never seen). The MiniLM features of the few hundred
distinct instructions are computed once (:class:`TextBank`). Batches are drawn
at random; :func:`contrastive_loss` treats pairs of the same instruction group as
positives. A run stops at ``max_steps`` or ``max_minutes`` and writes the best
weights to ``out`` (atomically, at every improvement), a JSON-lines log and,
at the end, the model card with the sanity figures on the test split.
"""
from __future__ import annotations

import json
import math
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.evaluation.options import load_options
from dechoi_ros.evaluation.texts import text_groups
from dechoi_ros.evaluation.windows import EvaluatorWindows
from dechoi_ros.models.evaluator import (
    EVALUATOR_PATH,
    EvaluatorConfig,
    MotionTextEvaluator,
    contrastive_loss,
    save_evaluator,
)


@dataclass
class EvaluatorTrainConfig:
    """Options of ``dechoi eval train-evaluator`` (YAML: config/eval_evaluator.yaml)."""

    data_dir: str | list[str] = ""   # one folder, a comma-separated list or a list (training splits are pooled)
    out: str = str(EVALUATOR_PATH)
    model: dict[str, Any] = field(default_factory=dict)
    lr: float = 1e-3
    weight_decay: float = 1e-4
    batch_size: int = 128
    max_steps: int = 4000
    max_minutes: float = 25.0
    val_every: int = 200
    val_subjects: list[int] = field(default_factory=lambda: [15])
    noise_std: float = 0.005  # metres of Gaussian jitter on joints (augmentation)
    seed: int = 0
    num_threads: int = 1
    init_from: str = ""  # warm start from an evaluator weights file (its config and input statistics are kept)

    @classmethod
    def from_yaml(cls, path: str | Path | None, **overrides: Any) -> "EvaluatorTrainConfig":
        data = load_options(cls, path, overrides, "evaluator training")
        if not data.get("out"):
            data["out"] = str(EVALUATOR_PATH)
        return cls(**data)


def data_dirs(cfg: "EvaluatorTrainConfig") -> list[str]:
    """The dataset folders of a config: ``data_dir`` is one path, a comma-separated list or a list."""
    raw = cfg.data_dir if isinstance(cfg.data_dir, (list, tuple)) else str(cfg.data_dir).split(",")
    return [str(d).strip() for d in raw if str(d).strip()]


def _lr_at(step: int, cfg: EvaluatorTrainConfig) -> float:
    """Linear warm-up over 100 steps, then cosine decay to 5 % at ``max_steps``."""
    warm = min(1.0, (step + 1) / 100)
    progress = min(1.0, step / max(1, cfg.max_steps))
    return cfg.lr * warm * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * progress)))


def _val_r_precision(model: MotionTextEvaluator, joints: torch.Tensor, text_emb_fn) -> float:
    from dechoi_ros.evaluation.sanity import mean_r_precision

    model.eval()
    with torch.no_grad():
        motion = torch.cat([model.encode_motion(joints[i:i + 512]) for i in range(0, len(joints), 512)])
        text = text_emb_fn()
    model.train()
    return mean_r_precision(text.double().numpy(), motion.double().numpy(), repeats=5)


def train_evaluator(cfg: EvaluatorTrainConfig, command: str = "", progress: bool = True) -> dict[str, Any]:
    """Train, save the best weights to ``cfg.out`` and return the run summary (also in the model card)."""
    from tqdm import tqdm

    from dechoi_ros.text import get_text_encoder
    from dechoi_ros.training.text_bank import TextBank

    if not cfg.data_dir:
        raise DechoiError("train-evaluator: no data folder (pass --data DIR)")
    torch.set_num_threads(max(1, cfg.num_threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    started = time.time()
    windows = EvaluatorWindows.concat([EvaluatorWindows.from_data_dir(d, "train", "stride") for d in data_dirs(cfg)])
    is_val = np.isin(windows.subjects, cfg.val_subjects)
    train, val = windows.subset(~is_val), windows.subset(is_val)
    if len(train) < cfg.batch_size:
        raise DechoiError(f"{cfg.data_dir}: only {len(train)} training windows for batches of {cfg.batch_size}")
    bank = TextBank.build(get_text_encoder("minilm"), windows.texts)
    groups = torch.as_tensor(text_groups(windows.texts))
    train_rows, val_rows = np.nonzero(~is_val)[0], np.nonzero(is_val)[0]
    joints = torch.from_numpy(windows.joints)

    if cfg.init_from:
        from dechoi_ros.models.evaluator import load_evaluator

        model = load_evaluator(cfg.init_from)[0].requires_grad_(True)
    else:
        model = MotionTextEvaluator(EvaluatorConfig.from_dict(cfg.model))
        model.set_input_statistics(joints[torch.as_tensor(train_rows)])
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    out_path = Path(cfg.out)
    log_path = out_path.with_name("train_log.jsonl")
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log = log_path.open("w")

    def val_text():
        feats = bank.lookup([windows.texts[i] for i in val_rows])
        return model.encode_text(feats)

    best = {"val_r_precision": -1.0, "step": -1}
    history: list[dict[str, Any]] = []
    ema_loss = None
    meta_base = {"train_config": asdict(cfg), "command": command, "data_dir": ", ".join(data_dirs(cfg)),
                 "train_windows": int(len(train_rows)), "val_windows": int(len(val_rows)),
                 "distinct_texts": len(bank.texts), "groups": int(groups.max()) + 1,
                 "torch": str(torch.__version__), "python": platform.python_version()}
    bar = tqdm(total=cfg.max_steps, desc="train evaluator", unit="step", disable=not progress)
    step = 0
    for step in range(cfg.max_steps):
        if cfg.max_minutes and time.time() - started > 60 * cfg.max_minutes:
            break
        for g in opt.param_groups:
            g["lr"] = _lr_at(step, cfg)
        rows = torch.as_tensor(rng.choice(train_rows, cfg.batch_size, replace=False))
        x = joints[rows]
        if cfg.noise_std > 0:
            x = x + cfg.noise_std * torch.randn_like(x)
        text = bank.lookup([windows.texts[i] for i in rows.tolist()])
        m, t = model(x, text)
        loss = contrastive_loss(m, t, groups[rows], model.logit_scale)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        with torch.no_grad():
            model.logit_scale.clamp_(max=math.log(100.0))
        ema_loss = loss.item() if ema_loss is None else 0.98 * ema_loss + 0.02 * loss.item()
        bar.update()
        bar.set_postfix(loss=f"{ema_loss:.3f}", best=f"{best['val_r_precision']:.3f}")
        if (step + 1) % cfg.val_every == 0 or step + 1 == cfg.max_steps:
            val = _val_r_precision(model, joints[torch.as_tensor(val_rows)], val_text) \
                if len(val_rows) >= 2 else float("nan")
            rec = {"step": step + 1, "loss": round(ema_loss, 5), "val_r_precision": round(val, 4),
                   "temperature": round(float(1.0 / model.logit_scale.detach().exp()), 5),
                   "minutes": round((time.time() - started) / 60, 2)}
            history.append(rec)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            if not math.isnan(val) and val > best["val_r_precision"]:
                best = {"val_r_precision": val, "step": step + 1, "loss": ema_loss}
                save_evaluator(model, out_path, dict(meta_base, best=best, history=history))
    bar.close()
    log.close()
    if best["step"] < 0:  # no validation ran (tiny run): ship the last weights
        best = {"val_r_precision": float("nan"), "step": step + 1, "loss": ema_loss}
        save_evaluator(model, out_path, dict(meta_base, best=best, history=history))
    summary = dict(meta_base, best=best, history=history, steps_run=step + 1,
                   wall_minutes=round((time.time() - started) / 60, 2), argv=" ".join(sys.argv))
    return summary
