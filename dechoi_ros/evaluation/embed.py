"""Evaluator embeddings of many motions or instructions, in batches, without gradients."""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from dechoi_ros.models.evaluator import MotionTextEvaluator


@torch.no_grad()
def embed_motions(model: MotionTextEvaluator, joints: np.ndarray | torch.Tensor, batch_size: int = 256) -> np.ndarray:
    """(N, T, 24, 3) metres -> (N, D) float64 motion embeddings."""
    x = torch.as_tensor(np.asarray(joints), dtype=torch.float32)
    out = [model.encode_motion(x[i:i + batch_size]) for i in range(0, len(x), batch_size)]
    return torch.cat(out).double().numpy()


@torch.no_grad()
def embed_texts(model: MotionTextEvaluator, texts: Sequence[str], text_encoder=None, bank=None) -> np.ndarray:
    """(N,) instructions -> (N, D) float64 text embeddings (each distinct text encoded once).

    Features come from ``bank`` (a :class:`~dechoi_ros.training.text_bank.TextBank`) when
    given, else from ``text_encoder`` (default: the shared MiniLM encoder).
    """
    unique = list(dict.fromkeys(texts))
    if bank is not None:
        feats = bank.lookup(unique)
    else:
        if text_encoder is None:
            from dechoi_ros.text import get_text_encoder

            text_encoder = get_text_encoder("minilm")
        feats = text_encoder.encode(unique)
    emb = model.encode_text(feats).double().numpy()
    row = {t: i for i, t in enumerate(unique)}
    return emb[[row[t] for t in texts]]
