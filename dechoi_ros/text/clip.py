"""CLIP text tower through open_clip, from a local checkpoint file (the paper's choice: ViT-B/32).

Token features are the per-token outputs of the text transformer after
``ln_final`` with ``text_projection`` applied to every token, kept up to and
including the end-of-text token; the pooled vector is ``model.encode_text``
(the projected EOT token). The checkpoint path comes from the argument or
``$DECHOI_CLIP_CHECKPOINT``; nothing is downloaded.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.text.base import TextEncoder
from dechoi_ros.text.cache import Entry

CLIP_CHECKPOINT_ENV = "DECHOI_CLIP_CHECKPOINT"


def resolve_clip_checkpoint(checkpoint: str | Path | None) -> Path:
    """The checkpoint file from the argument or the environment; one clear line when it is missing."""
    value = checkpoint if checkpoint is not None else os.environ.get(CLIP_CHECKPOINT_ENV)
    if not value:
        raise DechoiError(
            f"text encoder 'clip' needs a local open_clip checkpoint: pass checkpoint=PATH or set {CLIP_CHECKPOINT_ENV}"
        )
    path = Path(value).expanduser()
    if not path.is_file():
        raise DechoiError(f"CLIP checkpoint not found: {path}")
    return path


def _load_model(path: Path, model_name: str, model_config: dict[str, Any] | str | Path | None):
    import open_clip

    try:
        if model_config is not None:
            if not isinstance(model_config, dict):
                model_config = json.loads(Path(model_config).read_text())
            model = open_clip.CLIP(**model_config)
            open_clip.load_checkpoint(model, str(path))
        else:
            model = open_clip.create_model(model_name, pretrained=str(path), load_weights=True)
    except DechoiError:
        raise
    except Exception as err:
        raise DechoiError(f"cannot load CLIP checkpoint {path} as {model_name}: {err}".splitlines()[0]) from err
    if not all(hasattr(model, a) for a in ("token_embedding", "transformer", "ln_final", "positional_embedding")):
        raise DechoiError(f"CLIP model {model_name} has no plain text tower (token_embedding/ln_final)")
    if hasattr(model, "visual"):
        model.visual = torch.nn.Identity()  # only the text tower is used: free the image tower's memory
    return model.eval()


class ClipTextEncoder(TextEncoder):
    """open_clip CLIP text encoder (512-d for ViT-B/32)."""

    name = "clip"

    def __init__(self, checkpoint: str | Path | None = None, model_name: str = "ViT-B-32",
                 model_config: dict[str, Any] | str | Path | None = None, device: str | torch.device = "cpu",
                 batch_size: int = 64, cache_size: int = 4096, disk_cache=None) -> None:
        self.checkpoint = resolve_clip_checkpoint(checkpoint)
        self.model_name = model_name
        self.batch_size = batch_size
        self.model = _load_model(self.checkpoint, model_name, model_config)
        super().__init__(device=device, cache_size=cache_size, disk_cache=disk_cache)
        self.model.to(self.device)
        for param in self.model.parameters():
            param.requires_grad_(False)
        import open_clip

        self.context_length = int(self.model.context_length)
        self.tokenizer = open_clip.SimpleTokenizer(context_length=self.context_length)
        proj = self.model.text_projection
        self.dim = int(proj.out_features if isinstance(proj, torch.nn.Linear) else
                       proj.shape[1] if proj is not None else self.model.ln_final.normalized_shape[0])

    def cache_namespace(self) -> str:
        stat = self.checkpoint.stat()
        return f"clip:{self.model_name}:{self.checkpoint.resolve()}:{stat.st_size}:{int(stat.st_mtime)}"

    def tokenize(self, texts: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """Token ids (B, context) and the valid mask (start token .. end-of-text token inclusive)."""
        ids = self.tokenizer(texts)
        eot = ids.argmax(dim=-1)  # the EOT id is the largest in the vocabulary, as open_clip's argmax pooling
        positions = torch.arange(ids.shape[1]).unsqueeze(0)
        return ids, positions <= eot.unsqueeze(1)

    @torch.no_grad()
    def token_features(self, ids: torch.Tensor) -> torch.Tensor:
        """Projected per-token features (B, context, dim), the same path as ``encode_text`` before pooling."""
        m = self.model
        cast = m.transformer.get_cast_dtype()
        x = m.token_embedding(ids).to(cast) + m.positional_embedding.to(cast)
        x = m.transformer(x, attn_mask=m.attn_mask)
        x = m.ln_final(x)
        proj = m.text_projection
        if isinstance(proj, torch.nn.Linear):
            x = proj(x)
        elif proj is not None:
            x = x @ proj
        return x

    @torch.no_grad()
    def _encode_batch(self, texts: list[str]) -> list[Entry]:
        out: list[Entry] = []
        for start in range(0, len(texts), self.batch_size):
            ids, mask = self.tokenize(texts[start : start + self.batch_size])
            ids = ids.to(self.device)
            tokens = self.token_features(ids)
            pooled = self.model.encode_text(ids)
            for i in range(ids.shape[0]):
                n = int(mask[i].sum())
                out.append((tokens[i, :n], pooled[i]))
        return out
