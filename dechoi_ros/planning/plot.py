"""Top-down pictures of a scene grid and of a DynaPlan episode (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dechoi_ros.planning.grid import SceneGrid
from dechoi_ros.render.figure import save_figure


def _figure(grid: SceneGrid, raw: SceneGrid | None, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = grid.shape
    ox, oy = grid.origin_xy
    extent = (ox, ox + w * grid.resolution, oy, oy + h * grid.resolution)
    fig, ax = plt.subplots(figsize=(7.5, 7.5 * h / max(w, 1) + 0.6), dpi=110)
    img = np.full((h, w, 3), 1.0)
    img[grid.occupied] = (0.80, 0.80, 0.86)  # safety margin
    if raw is not None:
        img[raw.occupied] = (0.25, 0.25, 0.30)  # geometry in the body band
    ax.imshow(img, origin="lower", extent=extent, interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    return fig, ax, plt


def plot_grid(grid: SceneGrid, out: str | Path, raw: SceneGrid | None = None, title: str = "scene grid") -> Path:
    """PNG of a grid: dark = blocked in the body band, light = inflated safety margin."""
    fig, _, plt = _figure(grid, raw, title)
    return save_figure(fig, out, bbox_inches="tight")


def plot_episode(grid: SceneGrid, result, out: str | Path, raw: SceneGrid | None = None,
                 title: str = "DynaPlan episode", static_result=None,
                 motion: dict[str, np.ndarray] | None = None) -> Path:
    """PNG of an episode: static plan, executed path, counterpart tracks, predictions and re-plan points.

    ``motion`` (label -> (N, 2+) world xy) overlays synthesized paths, e.g. the object centroid and pelvis
    of a long sequence along the plan.
    """
    from matplotlib.lines import Line2D

    fig, ax, plt = _figure(grid, raw, title)
    static_xy = grid.cell_to_world(result.static_plan)
    ax.plot(static_xy[:, 0], static_xy[:, 1], "--", color="0.45", lw=1.2, label="static A* plan")
    colours = plt.cm.tab10(np.arange(10))
    tracks = result.counterpart_tracks
    for k in range(tracks.shape[1]):
        c = colours[(k + 1) % 10]
        ax.plot(tracks[:, k, 0], tracks[:, k, 1], "-", color=c, lw=1.4, alpha=0.8)
        ax.plot(*tracks[0, k], "s", color=c, ms=6)
    for t, preds in result.predictions:
        for k, p in enumerate(preds):
            ax.plot(p[:, 0], p[:, 1], ".", color=colours[(k + 1) % 10], ms=3, alpha=0.5)
    pts = result.points
    ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:blue", lw=2.0)
    ax.plot(*pts[0], "o", color="tab:blue", ms=8)
    ax.plot(*grid.cell_to_world(result.static_plan[-1]), "*", color="gold", mec="k", ms=14)
    marks = {"detour": ("D", "tab:orange"), "wait": ("o", "tab:red"), "replan_none": ("x", "k"),
             "step_aside": ("^", "tab:green")}
    for e in result.events:
        if e.kind in marks:
            m, c = marks[e.kind]
            xy = grid.cell_to_world(e.agent_cell)
            ax.plot(xy[0], xy[1], m, color=c, ms=7, mfc="none", mew=1.6)
    for t, k in result.collisions[:1]:
        ax.plot(*pts[t], "X", color="crimson", ms=12)
    if static_result is not None:
        for t, k in static_result.collisions[:1]:
            ax.plot(*static_result.points[t], "X", color="0.3", ms=11)
    handles = [
        Line2D([], [], ls="--", color="0.45", label="static A* plan"),
        Line2D([], [], color="tab:blue", lw=2, label="executed (DynaPlan)"),
        Line2D([], [], color=colours[1], label="counterpart tracks"),
        Line2D([], [], ls="", marker=".", color=colours[1], label="predictions at re-plans"),
        Line2D([], [], ls="", marker="D", mfc="none", color="tab:orange", label="detour"),
        Line2D([], [], ls="", marker="o", mfc="none", color="tab:red", label="wait"),
        Line2D([], [], ls="", marker="X", color="0.3", label="static plan's first collision"),
    ]
    if any(e.kind == "step_aside" for e in result.events):
        handles.append(Line2D([], [], ls="", marker="^", mfc="none", color="tab:green", label="step-aside"))
    for (label, xy), colour in zip((motion or {}).items(), ("tab:cyan", "tab:purple", "tab:brown")):
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.1, alpha=0.9)
        handles.append(Line2D([], [], color=colour, lw=1.1, label=label))
    ox, oy = grid.origin_xy
    ax.set_xlim(ox, ox + grid.shape[1] * grid.resolution)
    ax.set_ylim(oy, oy + grid.shape[0] * grid.resolution)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=8, frameon=False)
    return save_figure(fig, out, bbox_inches="tight")
