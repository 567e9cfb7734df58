"""Saving matplotlib figures: one place that creates the folder, writes the file and frees the figure."""
from __future__ import annotations

from pathlib import Path
from typing import Any


def save_figure(fig: Any, out: str | Path, **savefig_kwargs: Any) -> Path:
    """Write ``fig`` to ``out`` (parent folders created), close it so long runs do not leak memory, return the path."""
    import matplotlib.pyplot as plt

    from dechoi_ros.io_safety import atomic_path

    out = Path(out)
    try:
        with atomic_path(out) as tmp:  # a kill mid-write never leaves a truncated picture under the real name
            fig.savefig(tmp, **savefig_kwargs)
    finally:
        plt.close(fig)
    return out
