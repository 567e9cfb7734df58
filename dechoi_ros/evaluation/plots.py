"""Bar plots of a results table: one small panel per column, one bar per measured row."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from dechoi_ros.metrics.table import COLUMNS


def bar_plot(rows: Sequence, path: str | Path, title: str = "", columns_per_line: int = 6) -> Path:
    """Write a PNG grid of bar charts (report units: cm for distances); unmeasured rows are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = [r for r in rows if not all(math.isnan(v) for v in r.display_values())]
    lines = math.ceil(len(COLUMNS) / columns_per_line)
    fig, axes = plt.subplots(lines, columns_per_line, figsize=(2.6 * columns_per_line, 2.6 * lines), squeeze=False)
    colors = plt.get_cmap("tab10").colors
    for k, col in enumerate(COLUMNS):
        ax = axes[k // columns_per_line][k % columns_per_line]
        values = [r.display_values()[k] for r in measured]
        heights = [0.0 if math.isnan(v) else v for v in values]
        ax.bar(np.arange(len(measured)), heights, color=[colors[i % 10] for i in range(len(measured))])
        arrow = {"lower": " (lower better)", "higher": " (higher better)"}.get(col.better, "")
        ax.set_title(f"{col.header}{' [' + col.unit + ']' if col.unit else ''}{arrow}", fontsize=8)
        ax.set_xticks([])
        ax.tick_params(labelsize=7)
    for k in range(len(COLUMNS), lines * columns_per_line):
        axes[k // columns_per_line][k % columns_per_line].axis("off")
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[i % 10]) for i in range(len(measured))]
    fig.legend(handles, [r.method for r in measured], loc="lower center", ncol=min(5, max(1, len(measured))),
               fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
