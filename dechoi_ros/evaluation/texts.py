"""Which instructions mean the same thing: positive groups for the contrastive evaluator.

Many synthetic sequences share one instruction template and several templates
are paraphrases of one action on one object ("Kick the box." / "Give the box a
kick."). Treating such pairs as negatives would teach the evaluator to separate
motions that no text can tell apart, so pairs in one *group* are positives.
A text that matches a synthetic phrasing belongs to group ``family:object``;
any other text (the real annotations) to its normalised wording.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Iterable

import numpy as np

_WORDS = re.compile(r"[^a-z0-9]+")


def normalize_text(text: str) -> str:
    """Lower case, punctuation and repeated spaces removed."""
    return _WORDS.sub(" ", str(text).lower()).strip()


@lru_cache(maxsize=1)
def _phrasing_table() -> dict[str, str]:
    """Normalised synthetic instruction -> ``family:object`` for every family, object and phrasing."""
    from dechoi_ros.data.synthetic.families import FAMILIES, display_name

    table: dict[str, str] = {}
    for fam in FAMILIES:
        for obj in fam.objects:
            for phrase in fam.phrasings:
                table[normalize_text(phrase.format(o=display_name(obj)))] = f"{fam.name}:{obj}"
    return table


def instruction_key(text: str) -> str:
    """The meaning of an instruction: ``family:object`` for a synthetic phrasing, else its wording."""
    norm = normalize_text(text)
    return _phrasing_table().get(norm, norm)


def text_groups(texts: Iterable[str]) -> np.ndarray:
    """Integer group labels (N,), equal for instructions with the same :func:`instruction_key`."""
    keys = [instruction_key(t) for t in texts]
    index = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    return np.asarray([index[k] for k in keys], dtype=np.int64)
