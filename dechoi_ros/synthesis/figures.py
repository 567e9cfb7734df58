"""Pictures of a synthesized :class:`Interaction`, drawn with the render room's matplotlib helpers.

The GIF is :func:`dechoi_ros.render.sequence.render_motion_gif` (stick figure,
object mesh, TG paths, contact frames in red); the contact sheet is a grid of
key frames drawn with :func:`dechoi_ros.render.sequence.draw_sequence`, each
titled with its time and whether a hand touches the object.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dechoi_ros.render.figure import save_figure
from dechoi_ros.synthesis.interaction import Interaction


def interaction_gif(item: Interaction, out: str | Path, step: int = 2) -> Path:
    """Animated GIF of the whole window (every ``step``-th frame, played in real time)."""
    from dechoi_ros.render.sequence import render_motion_gif

    paths = {}
    if item.tg_object_path is not None:
        paths["object path (TG)"] = item.tg_object_path
    if item.tg_root_path is not None:
        paths["root path (TG)"] = item.tg_root_path
    return render_motion_gif(item.joints, item.object_world_vertices(), out, paths=paths,
                             contact=item.hand_contact(), faces=item.obj_faces, fps=item.fps, step=step,
                             title=item.instruction)


def contact_sheet(item: Interaction, out: str | Path, panels: int = 8, cols: int = 4) -> Path:
    """PNG grid of ``panels`` evenly spaced key frames; red skeleton = hand in contact with the object."""
    from dechoi_ros.render.sequence import _mpl, draw_sequence

    plt, _ = _mpl()
    frames = np.linspace(0, item.num_frames - 1, panels).round().astype(int)
    contact = item.hand_contact()
    verts = item.object_world_vertices()
    centroids = item.object_centroids()
    rows = int(np.ceil(panels / cols))
    fig = plt.figure(figsize=(3.2 * cols, 3.4 * rows + 0.4), dpi=90)
    for k, t in enumerate(frames):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        state = "contact" if contact[t] else "free"
        draw_sequence(ax, item.joints, verts, item.obj_faces, [int(t)], contact,
                      f"t = {t / item.fps:.2f} s ({state})", centroids)
    fig.suptitle(item.instruction, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)
