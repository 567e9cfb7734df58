"""The text-condition record every encoder returns (token features, mask, pooled vector)."""
from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class TextFeatures:
    """Per-token and pooled text features of a batch of instructions.

    ``tokens`` (B, L, dim) are padded with zeros past each text's length;
    ``mask`` (B, L) is True on valid tokens (so ``~mask`` is the
    ``key_padding_mask`` of :class:`torch.nn.MultiheadAttention`);
    ``pooled`` (B, dim) is the encoder's sentence vector.
    """

    tokens: torch.Tensor
    mask: torch.Tensor
    pooled: torch.Tensor

    def __post_init__(self) -> None:
        b, length, dim = self.tokens.shape
        if self.mask.shape != (b, length) or self.pooled.shape != (b, dim):
            raise ValueError(
                f"inconsistent TextFeatures shapes: tokens {tuple(self.tokens.shape)}, "
                f"mask {tuple(self.mask.shape)}, pooled {tuple(self.pooled.shape)}"
            )

    def __len__(self) -> int:
        return self.tokens.shape[0]

    @property
    def lengths(self) -> torch.Tensor:
        """Number of valid tokens of each text, (B,)."""
        return self.mask.sum(dim=1)

    def to(self, device: torch.device | str) -> "TextFeatures":
        return TextFeatures(self.tokens.to(device), self.mask.to(device), self.pooled.to(device))

    def repeat(self, n: int) -> "TextFeatures":
        """Each text repeated ``n`` times in a row (for several samples per instruction)."""
        return TextFeatures(
            self.tokens.repeat_interleave(n, 0),
            self.mask.repeat_interleave(n, 0),
            self.pooled.repeat_interleave(n, 0),
        )

    @staticmethod
    def stack(items: list[tuple[torch.Tensor, torch.Tensor]]) -> "TextFeatures":
        """Pad a list of per-text ``(tokens (L_i, dim), pooled (dim,))`` into one batch."""
        if not items:
            raise ValueError("TextFeatures.stack needs at least one text")
        dim = items[0][0].shape[-1]
        length = max(tokens.shape[0] for tokens, _ in items)
        out = items[0][0].new_zeros((len(items), length, dim))
        mask = torch.zeros((len(items), length), dtype=torch.bool)
        for i, (tokens, _) in enumerate(items):
            out[i, : tokens.shape[0]] = tokens
            mask[i, : tokens.shape[0]] = True
        pooled = torch.stack([p for _, p in items])
        return TextFeatures(out, mask.to(out.device), pooled)
