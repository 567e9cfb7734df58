"""Embedding cache: instructions repeat across training windows and requests.

An in-memory LRU holds the most recent texts; an optional folder keeps them
across processes (one ``.pt`` file per text, loaded with ``weights_only=True``).
"""
from __future__ import annotations

import hashlib
import os
from collections import OrderedDict
from pathlib import Path

import torch

Entry = tuple[torch.Tensor, torch.Tensor]  # tokens (L, dim), pooled (dim,)


class EmbeddingCache:
    """LRU of per-text ``(tokens, pooled)`` plus an optional on-disk store."""

    def __init__(self, namespace: str, max_items: int = 4096, folder: str | Path | None = None) -> None:
        self.namespace = namespace
        self.max_items = max_items
        self.folder = Path(folder) if folder is not None else None
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        self._memory: OrderedDict[str, Entry] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def _key(self, text: str) -> str:
        return hashlib.sha256(f"{self.namespace}\n{text}".encode("utf-8")).hexdigest()

    def get(self, text: str) -> Entry | None:
        key = self._key(text)
        entry = self._memory.get(key)
        if entry is None and self.folder is not None:
            path = self.folder / f"{key}.pt"
            if path.is_file():
                try:
                    data = torch.load(path, map_location="cpu", weights_only=True)
                    entry = (data["tokens"], data["pooled"])
                except Exception:  # a corrupt or partial file is recomputed, not fatal
                    entry = None
                if entry is not None:
                    self._remember(key, entry)
        if entry is None:
            self.misses += 1
            return None
        self._memory.move_to_end(key)
        self.hits += 1
        return entry

    def put(self, text: str, entry: Entry) -> None:
        tokens, pooled = (entry[0].detach().cpu().contiguous(), entry[1].detach().cpu().contiguous())
        key = self._key(text)
        self._remember(key, (tokens, pooled))
        if self.folder is not None:
            path = self.folder / f"{key}.pt"
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            torch.save({"tokens": tokens, "pooled": pooled}, tmp)
            os.replace(tmp, path)  # atomic: concurrent readers never see half a file

    def _remember(self, key: str, entry: Entry) -> None:
        self._memory[key] = entry
        self._memory.move_to_end(key)
        while len(self._memory) > self.max_items:
            self._memory.popitem(last=False)

    def __len__(self) -> int:
        return len(self._memory)

    def clear(self) -> None:
        self._memory.clear()
        self.hits = self.misses = 0
