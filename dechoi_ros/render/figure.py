"""Saving matplotlib figures: one place that creates the folder, writes the file and frees the figure."""
from __future__ import annotations

from pathlib import Path
from typing import Any


def save_figure(fig: Any, out: str | Path, **savefig_kwargs: Any) -> Path:
    """Write ``fig`` to ``out`` (parent folders created), close it so long runs do not leak memory, return the path."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, **savefig_kwargs)
    plt.close(fig)
    return out
