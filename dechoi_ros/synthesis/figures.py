"""Pictures of a synthesized :class:`Interaction`: an animated GIF and a PNG contact sheet.

Both are drawn by :class:`dechoi_ros.render.shaded.MotionPainter`: the posed body
mesh and the object, shaded and depth-sorted, from one fixed camera that looks
across the person -> object line (person left, object right), with floor shadows
and the TG's planned paths on the floor. A hand touching the object (joint within
5 cm of its surface, the metrics' definition) is drawn red, a foot likewise.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dechoi_ros.synthesis.interaction import Interaction

GIF_SIZE = (480, 360)
PANEL_SIZE = (360, 300)


def part_contact(item: Interaction, threshold: float | None = None) -> np.ndarray:
    """bool (T, 4): left hand, right hand, left foot, right foot within ``threshold`` (default the
    metrics' 5 cm) of the object surface; a foot is its ankle or toe joint."""
    from dechoi_ros.body.skeleton import HAND_JOINTS, LEFT_ANKLE, LEFT_TOE, RIGHT_ANKLE, RIGHT_TOE
    from dechoi_ros.metrics.contact import CONTACT_THRESHOLD, contact_labels

    limit = CONTACT_THRESHOLD if threshold is None else threshold
    points = item.object_world_contact_points()
    parts = [[HAND_JOINTS[0]], [HAND_JOINTS[1]], [LEFT_ANKLE, LEFT_TOE], [RIGHT_ANKLE, RIGHT_TOE]]
    return np.stack([contact_labels(item.joints[:, joints], points, limit) for joints in parts], axis=1)


def motion_painter(item: Interaction, size: tuple[int, int] = GIF_SIZE, body_model=None):
    """A painter for ``item``: its body mesh through the body model, its object, its TG paths."""
    from dechoi_ros.render.shaded import MotionPainter, body_proxy
    from dechoi_ros.synthesis.body import _model

    model = _model(body_model, item.gender)
    paths = {"object path (TG)": item.tg_object_path, "root path (TG)": item.tg_root_path}
    return MotionPainter(item.body_vertices(body_model=model), body_proxy(model), item.object_world_vertices(),
                         item.obj_faces, item.joints[:, 0, :2], size=size, paths=paths)


def _label(item: Interaction, t: int, contact: np.ndarray) -> str:
    from dechoi_ros.render.shaded import CONTACT_PARTS

    lift = item.object_centroids()[t, 2] - item.object_centroids()[0, 2]
    on = [name for name, flag in zip(CONTACT_PARTS, contact[t]) if flag]
    state = "no contact" if not on else ("both hands" if on[:2] == ["left hand", "right hand"] and len(on) == 2
                                         else " + ".join(on))
    return f"t = {t / item.fps:.2f} s   {state}   object {100 * lift:+.0f} cm"


def interaction_gif(item: Interaction, out: str | Path, step: int = 2) -> Path:
    """Animated GIF of the whole window (every ``step``-th frame, played in real time)."""
    import imageio.v2 as imageio

    painter = motion_painter(item)
    contact = part_contact(item)
    frames = [np.asarray(painter.frame(t, tuple(contact[t]), _label(item, t, contact), item.instruction))
              for t in range(0, item.num_frames, max(1, step))]
    from dechoi_ros.io_safety import atomic_path

    out = Path(out)
    with atomic_path(out) as tmp:
        imageio.mimsave(tmp, frames, duration=1000.0 * max(1, step) / item.fps, loop=0)
    return out


def key_frames(item: Interaction, contact: np.ndarray, panels: int) -> np.ndarray:
    """``panels`` evenly spaced frames, with the nearest ones moved onto the moments a viewer looks for:
    the first touch (a kick lasts a few frames and falls between even panels) and the highest lift."""
    frames = np.linspace(0, item.num_frames - 1, panels).round().astype(int)
    touch = contact.any(axis=1)
    events = [int(np.argmax(touch))] if touch.any() else []
    lift = item.object_centroids()[:, 2] - item.object_centroids()[0, 2]
    if lift.max() > 0.05:
        events.append(int(np.argmax(lift)))
    for t in events:
        free = [k for k in range(1, panels - 1) if frames[k] not in events]  # keep the first and last panels
        if t not in frames and free:
            k = min(free, key=lambda k: abs(frames[k] - t))
            frames[k] = t
    return np.sort(frames)


def contact_sheet(item: Interaction, out: str | Path, panels: int = 8, cols: int = 4) -> Path:
    """PNG grid of ``panels`` evenly spaced key frames from one camera; red hands or feet = in contact."""
    from PIL import Image, ImageDraw

    painter = motion_painter(item, size=PANEL_SIZE)
    contact = part_contact(item)
    frames = key_frames(item, contact, panels)
    rows = int(np.ceil(panels / cols))
    w, h = PANEL_SIZE
    header = 26
    sheet = Image.new("RGB", (cols * w, rows * h + header), (255, 255, 255))
    ImageDraw.Draw(sheet).text((8, 7), f"{item.instruction}  ({item.obj_name}, {item.num_frames} frames)",
                               fill=(10, 10, 10))
    for k, t in enumerate(frames):
        tile = painter.frame(int(t), tuple(contact[t]), _label(item, int(t), contact), legend=k == 0)
        sheet.paste(tile, ((k % cols) * w, header + (k // cols) * h))
    from dechoi_ros.io_safety import atomic_path

    out = Path(out)
    with atomic_path(out) as tmp:
        sheet.save(tmp)
    return out
