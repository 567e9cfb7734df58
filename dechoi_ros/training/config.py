"""Training configuration: YAML file -> :class:`TrainConfig` (unknown keys are an error)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from dechoi_ros.errors import DechoiError


@dataclass
class TrainConfig:
    """Everything a training run needs; JSON-able (stored in checkpoints and model cards)."""

    kind: str = "tg"
    data_dir: str = ""
    out_dir: str = "runs/tg"
    # denoiser
    width: int = 128
    layers: int = 4
    heads: int = 4
    ff_mult: int = 2
    dropout: float = 0.1
    text_mode: str = "cross"
    text_encoder: str = "minilm"
    # optimisation
    lr: float = 1e-4
    warmup_steps: int = 0
    batch_size: int = 32
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    loss_weights: dict[str, float] = field(default_factory=dict)
    # run length and bookkeeping
    max_steps: int = 200000
    max_minutes: float = 0.0
    ckpt_every_minutes: float = 5.0
    ckpt_every_steps: int = 0
    val_every: int = 250
    val_batches: int = 4
    log_every: int = 10
    seed: int = 0
    num_threads: int = 1

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<config>") -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise DechoiError(f"{source}: unknown training option(s) {', '.join(unknown)}")
        cfg = cls(**data)
        if cfg.kind not in ("tg", "ag", "chois"):
            raise DechoiError(f"{source}: kind must be tg, ag or chois, got {cfg.kind!r}")
        if cfg.text_mode not in ("cross", "token"):
            raise DechoiError(f"{source}: text_mode must be cross or token, got {cfg.text_mode!r}")
        return cfg

    @classmethod
    def from_yaml(cls, path: str | Path, **overrides: Any) -> "TrainConfig":
        import yaml

        path = Path(path)
        if not path.is_file():
            raise DechoiError(f"training config {path} does not exist")
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as err:
            raise DechoiError(f"training config {path} is not valid YAML: {err}") from err
        if not isinstance(data, dict):
            raise DechoiError(f"training config {path} must be a mapping of options")
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_dict(data, str(path))
