"""The transformer denoiser shared by the trajectory and the action generator.

Per frame, the input is the noisy diffusion variable concatenated with the
condition channels (clean start/goal/paths and their 0/1 mask) and the object
geometry embedding ``F_obj`` (an MLP on the flattened BPS, broadcast over the
frames). A sinusoidal frame encoding and the noise-step embedding (sinusoidal +
MLP) are added, then ``layers`` pre-norm transformer blocks run over the frames.

Text enters in one of two ways (``text_mode``):

* ``"cross"`` (DecHOI, default): every block cross-attends to the text
  encoder's token features, padding masked out with ``key_padding_mask``.
* ``"token"`` (the prior-work alternative, for the ablation): the pooled
  sentence embedding becomes one extra token along the frame sequence and the
  blocks are plain self-attention.

The network predicts x0 (the clean diffusion variable).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

TEXT_MODES = ("cross", "token")


@dataclass
class DenoiserConfig:
    """Sizes of the denoiser; JSON-able so checkpoints carry it."""

    x_dim: int
    cond_dim: int = 216
    width: int = 256
    layers: int = 4
    heads: int = 4
    ff_mult: int = 2
    dropout: float = 0.1
    text_dim: int = 384
    text_mode: str = "cross"
    bps_points: int = 1024
    obj_dim: int = 256
    max_frames: int = 512

    def to_dict(self) -> dict:
        return asdict(self)


def sinusoidal_embedding(positions: torch.Tensor, dim: int) -> torch.Tensor:
    """Transformer sinusoidal features of (fractional) ``positions`` ``(...,)`` -> ``(..., dim)``."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=positions.device, dtype=torch.float32) / half)
    args = positions.float()[..., None] * freqs
    emb = torch.cat([torch.sin(args), torch.cos(args)], dim=-1)
    if dim % 2:
        emb = torch.nn.functional.pad(emb, (0, 1))
    return emb


class Denoiser(nn.Module):
    """x0-predicting transformer over frames; see the module docstring."""

    def __init__(self, config: DenoiserConfig) -> None:
        super().__init__()
        if config.text_mode not in TEXT_MODES:
            raise ValueError(f"text_mode {config.text_mode!r} not in {TEXT_MODES}")
        self.config = config
        w = config.width
        self.obj_mlp = nn.Sequential(
            nn.Linear(config.bps_points * 3, 512), nn.SiLU(), nn.Linear(512, config.obj_dim))
        self.input_proj = nn.Linear(config.x_dim + 2 * config.cond_dim + config.obj_dim, w)
        self.time_mlp = nn.Sequential(nn.Linear(w, w * 2), nn.SiLU(), nn.Linear(w * 2, w))
        self.text_proj = nn.Linear(config.text_dim, w)
        self.register_buffer("frame_pe", sinusoidal_embedding(torch.arange(config.max_frames), w), persistent=False)
        ff = w * config.ff_mult
        if config.text_mode == "cross":
            layer = nn.TransformerDecoderLayer(w, config.heads, ff, config.dropout, activation="gelu",
                                               batch_first=True, norm_first=True)
            self.blocks = nn.TransformerDecoder(layer, config.layers)
        else:
            layer = nn.TransformerEncoderLayer(w, config.heads, ff, config.dropout, activation="gelu",
                                               batch_first=True, norm_first=True)
            self.blocks = nn.TransformerEncoder(layer, config.layers, enable_nested_tensor=False)
        self.out_norm = nn.LayerNorm(w)
        self.out_proj = nn.Linear(w, config.x_dim)

    def object_embedding(self, bps: torch.Tensor) -> torch.Tensor:
        """``F_obj`` (B, obj_dim) from the BPS deltas (B, 1024, 3)."""
        return self.obj_mlp(bps.reshape(bps.shape[0], -1))

    def forward(self, x_t: torch.Tensor, timesteps: torch.Tensor, cond: torch.Tensor, cond_mask: torch.Tensor,
                bps: torch.Tensor, text_tokens: torch.Tensor, text_mask: torch.Tensor,
                text_pooled: torch.Tensor) -> torch.Tensor:
        """Predict x0.

        Args:
            x_t: (B, T, x_dim) noisy variable. timesteps: (B,) or scalar noise step.
            cond, cond_mask: (B, T, cond_dim) clean condition values and their 0/1 mask.
            bps: (B, 1024, 3). text_tokens: (B, L, text_dim); text_mask: (B, L) True = valid;
            text_pooled: (B, text_dim) (used only by ``text_mode="token"``).
        Returns:
            (B, T, x_dim) estimate of the clean variable.
        """
        b, t, _ = x_t.shape
        f_obj = self.object_embedding(bps)[:, None, :].expand(b, t, -1)
        h = self.input_proj(torch.cat([x_t, cond, cond_mask.to(x_t.dtype), f_obj], dim=-1))
        h = h + self.frame_pe[:t][None]
        steps = torch.as_tensor(timesteps, device=x_t.device).reshape(-1).expand(b)
        h = h + self.time_mlp(sinusoidal_embedding(steps, self.config.width))[:, None, :]
        if self.config.text_mode == "cross":
            memory = self.text_proj(text_tokens)
            h = self.blocks(h, memory, memory_key_padding_mask=~text_mask.bool())
        else:
            h = torch.cat([self.text_proj(text_pooled)[:, None, :], h], dim=1)
            h = self.blocks(h)[:, 1:]
        return self.out_proj(self.out_norm(h))
