"""The text-encoder interface shared by MiniLM and CLIP.

Subclasses implement :meth:`TextEncoder._encode_batch` on uncached texts;
:meth:`TextEncoder.encode` adds caching, padding and device placement.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.settings import cache_dir
from dechoi_ros.text.cache import EmbeddingCache, Entry
from dechoi_ros.text.features import TextFeatures


def resolve_disk_cache(disk_cache: str | Path | bool | None, name: str) -> Path | None:
    """``True`` -> ``$DECHOI_CACHE/text/<name>``; a path -> that folder; ``None``/``False`` -> no disk cache."""
    if disk_cache is None or disk_cache is False:
        return None
    if disk_cache is True:
        return cache_dir() / "text" / name
    return Path(disk_cache)


class TextEncoder(ABC):
    """A frozen text encoder: ``encode(texts) -> TextFeatures``.

    Attributes: ``name`` (registry name), ``dim`` (feature width of tokens and
    pooled vectors), ``device`` (where outputs are placed), ``cache``.
    """

    name: str = "base"
    dim: int = 0

    def __init__(self, device: str | torch.device = "cpu", cache_size: int = 4096,
                 disk_cache: str | Path | bool | None = None) -> None:
        self.device = torch.device(device)
        self.cache = EmbeddingCache(self.cache_namespace(), cache_size, resolve_disk_cache(disk_cache, self.name))

    def cache_namespace(self) -> str:
        """Identifies the weights, so a disk cache never mixes two models' features."""
        return self.name

    @abstractmethod
    def _encode_batch(self, texts: list[str]) -> list[Entry]:
        """Encode texts not in the cache: per text ``(tokens (L_i, dim), pooled (dim,))``."""

    @torch.no_grad()
    def encode(self, texts: list[str] | tuple[str, ...] | str) -> TextFeatures:
        """Token and pooled features of ``texts`` (duplicates and repeats come from the cache)."""
        if isinstance(texts, str):
            texts = [texts]
        texts = list(texts)
        if not texts:
            raise DechoiError("text encoder: no texts to encode")
        for text in texts:
            if not isinstance(text, str):
                raise DechoiError(f"text encoder: expected a string, got {text!r}")
        entries: dict[str, Entry] = {}
        missing: list[str] = []
        for text in dict.fromkeys(texts):
            entry = self.cache.get(text)
            if entry is None:
                missing.append(text)
            else:
                entries[text] = entry
        if missing:
            for text, entry in zip(missing, self._encode_batch(missing)):
                tokens, pooled = entry[0].float().cpu(), entry[1].float().cpu()
                self.cache.put(text, (tokens, pooled))
                entries[text] = (tokens, pooled)
        return TextFeatures.stack([entries[t] for t in texts]).to(self.device)

    def __call__(self, texts: list[str] | str) -> TextFeatures:
        return self.encode(texts)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dim={self.dim})"
