"""Text encoders behind one interface: ``get_text_encoder("minilm"|"clip").encode(texts)``.

MiniLM (weights bundled in a pip package) is the offline default; CLIP
ViT-B/32 via open_clip from a local checkpoint is the paper's choice.
Both return :class:`TextFeatures` (token features, valid mask, pooled vector)
and cache the embeddings of repeated instructions.
"""
from __future__ import annotations

from typing import Any

from dechoi_ros.errors import DechoiError
from dechoi_ros.text.base import TextEncoder
from dechoi_ros.text.features import TextFeatures

ENCODERS = ("minilm", "clip")
DEFAULT_ENCODER = "minilm"
_SHARED: dict[tuple, TextEncoder] = {}

__all__ = ["TextEncoder", "TextFeatures", "get_text_encoder", "ENCODERS", "DEFAULT_ENCODER"]


def _build(name: str, **kwargs: Any) -> TextEncoder:
    if name == "minilm":
        from dechoi_ros.text.minilm import MiniLMTextEncoder

        return MiniLMTextEncoder(**kwargs)
    if name == "clip":
        from dechoi_ros.text.clip import ClipTextEncoder

        return ClipTextEncoder(**kwargs)
    raise DechoiError(f"unknown text encoder {name!r}: choose one of {', '.join(ENCODERS)}")


def get_text_encoder(name: str = DEFAULT_ENCODER, shared: bool = True, **kwargs: Any) -> TextEncoder:
    """The encoder ``name`` ("minilm" or "clip") built with ``kwargs``.

    With ``shared=True`` (default) one instance per (name, kwargs) is reused in
    the process, so models, datasets and the API share weights and cache.
    """
    kwargs.setdefault("device", "cpu")  # so get_text_encoder(n) and get_text_encoder(n, device="cpu") share
    try:
        key = (name, tuple(sorted((k, str(v)) for k, v in kwargs.items())))
    except TypeError:
        key = None
    if shared and key is not None and key in _SHARED:
        return _SHARED[key]
    encoder = _build(name, **kwargs)
    if shared and key is not None:
        _SHARED[key] = encoder
    return encoder
