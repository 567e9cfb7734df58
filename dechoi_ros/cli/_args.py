"""argparse ``type=`` helpers with bounds: a value out of range is a one-line usage error (exit 2).

The limits themselves live beside the options that use them (and in the README's "Limits" paragraph).
Kept tiny and import-free so ``dechoi --help`` stays fast.
"""
from __future__ import annotations

import argparse
import math

#: Seeds: torch's CPU generator keeps only the low 32 bits, so larger seeds would alias smaller ones.
SEED_MAX = 2**32 - 1
#: Worker processes of any verb (more than this only thrashes a machine).
MAX_WORKERS = 64
#: torch threads of any verb.
MAX_THREADS = 256


def int_range(lo: int, hi: int | None = None):
    """An int in ``[lo, hi]`` (``hi`` None: no upper bound)."""
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            bound = f"at least {lo}" if hi is None else f"in {lo}..{hi}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def float_range(lo: float, hi: float | None = None, lo_open: bool = False):
    """A finite float in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value < lo or (lo_open and value == lo) or (hi is not None and value > hi):
            left = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(f"must be a finite number in {left}{lo}, {'inf)' if hi is None else f'{hi}]'}"
                                             f", got {text}")
        return value

    parse.__name__ = "number"
    return parse


def finite_float(text: str) -> float:
    """Any finite float (coordinates, angles)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


finite_float.__name__ = "number"

seed_type = int_range(0, SEED_MAX)
workers_type = int_range(1, MAX_WORKERS)
threads_type = int_range(1, MAX_THREADS)
