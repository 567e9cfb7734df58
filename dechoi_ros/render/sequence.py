"""Pictures of interactions: strobe images of sequences, contact sheets, and GIFs.

Matplotlib 3D (Agg): a 24-joint stick figure, the object as a light triangle
mesh (downsampled), the floor, and the paths of the pelvis and the object.
Contact frames are drawn in red.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from dechoi_ros.body.skeleton import PARENTS
from dechoi_ros.render.figure import save_figure

BONE_COLOR = "#2b5d9c"
CONTACT_COLOR = "#d1342b"
OBJECT_COLOR = "#e0a040"
MAX_TRIANGLES = 400


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    return plt, Poly3DCollection


def _subsample_faces(faces: np.ndarray, limit: int = MAX_TRIANGLES) -> np.ndarray:
    faces = np.asarray(faces)
    if len(faces) <= limit:
        return faces
    idx = np.linspace(0, len(faces) - 1, limit).astype(int)
    return faces[idx]


def _bones(joints: np.ndarray) -> np.ndarray:
    """(23, 2, 3) segments parent -> child."""
    parents = np.array(PARENTS[1:])
    return np.stack([joints[parents], joints[1:]], axis=1)


def _set_equal(ax, points: np.ndarray, pad: float = 0.2) -> None:
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    lo[2] = 0.0
    center = (lo + hi) / 2
    span = float(max(hi - lo))
    ax.set_xlim(center[0] - span / 2, center[0] + span / 2)
    ax.set_ylim(center[1] - span / 2, center[1] + span / 2)
    ax.set_zlim(0, span)
    ax.set_box_aspect((1, 1, 1))


def _floor(ax, points: np.ndarray, pad: float = 0.4) -> None:
    lo, hi = points[:, :2].min(axis=0) - pad, points[:, :2].max(axis=0) + pad
    xs, ys = np.meshgrid([lo[0], hi[0]], [lo[1], hi[1]])
    ax.plot_surface(xs, ys, np.zeros_like(xs), color="#cccccc", alpha=0.35, linewidth=0, shade=False)


def draw_sequence(ax, joints: np.ndarray, obj_vertices: np.ndarray | None = None, faces: np.ndarray | None = None,
                  frames: int | list[int] = 5, contact: np.ndarray | None = None, title: str | None = None,
                  obj_centroid: np.ndarray | None = None) -> None:
    """Draw a strobe of ``frames`` poses (evenly spaced, fading in) with the object and paths."""
    _, Poly3DCollection = _mpl()
    T = len(joints)
    if isinstance(frames, int) and frames == 1 and contact is not None and np.any(contact):
        held = np.flatnonzero(contact)
        idx = [int(held[len(held) // 2])]  # a single pose: show the middle of the contact
    elif isinstance(frames, int):
        idx = list(np.linspace(0, T - 1, frames).round().astype(int))
    else:
        idx = list(frames)
    all_pts = [joints[idx].reshape(-1, 3) if len(idx) == 1 else joints.reshape(-1, 3)]
    if obj_vertices is not None:
        all_pts.append(obj_vertices[idx].reshape(-1, 3))
    pts = np.concatenate(all_pts)
    _floor(ax, pts)
    ax.plot(joints[:, 0, 0], joints[:, 0, 1], 0.002 + 0 * joints[:, 0, 0], color="#555555", lw=1.0, ls="--")
    if obj_centroid is not None:
        ax.plot(obj_centroid[:, 0], obj_centroid[:, 1], 0.003 + 0 * obj_centroid[:, 0], color=OBJECT_COLOR, lw=1.2)
    for k, t in enumerate(idx):
        alpha = 0.35 + 0.65 * (k + 1) / len(idx)
        in_contact = contact is not None and bool(contact[t])
        color = CONTACT_COLOR if in_contact else BONE_COLOR
        for seg in _bones(joints[t]):
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=color, lw=1.6, alpha=alpha)
        ax.scatter(joints[t, [22, 23], 0], joints[t, [22, 23], 1], joints[t, [22, 23], 2], s=6, color=color,
                   alpha=alpha)
        if obj_vertices is not None:
            if faces is not None:
                tri = obj_vertices[t][_subsample_faces(faces)]
                ax.add_collection3d(Poly3DCollection(tri, facecolor=OBJECT_COLOR, edgecolor="none",
                                                     alpha=0.18 + 0.3 * (k + 1) / len(idx)))
            else:
                v = obj_vertices[t][:: max(1, len(obj_vertices[t]) // 300)]
                ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=1, color=OBJECT_COLOR, alpha=alpha)
    _set_equal(ax, pts)
    ax.view_init(elev=22, azim=-60)
    ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
    if title:
        ax.set_title("\n".join(textwrap.wrap(title, 42)), fontsize=8)


def _record_arrays(record: dict, mesh) -> dict:
    from dechoi_ros.data.features import record_motion
    from dechoi_ros.data.records import object_vertices

    motion = record_motion(record, mesh.vertices)
    return {"joints": motion["joints"], "obj_vertices": object_vertices(record, mesh.vertices),
            "faces": np.asarray(mesh.faces), "contact": record.get("contact"),
            "obj_centroid": motion["obj_centroid"]}


def render_sequence_png(record: dict, mesh, out: str | Path, frames: int = 5, title: str | None = None) -> Path:
    """One sequence as a strobe picture (record + its object mesh)."""
    plt, _ = _mpl()
    arr = _record_arrays(record, mesh)
    fig = plt.figure(figsize=(5, 5), dpi=110)
    ax = fig.add_subplot(projection="3d")
    draw_sequence(ax, arr["joints"], arr["obj_vertices"], arr["faces"], frames, arr["contact"],
                  title if title is not None else record.get("text"), arr["obj_centroid"])
    fig.tight_layout()
    return save_figure(fig, out)


def render_contact_sheet(items: list[tuple[dict, object]], out: str | Path, frames: int = 5, cols: int = 3,
                         titles: list[str] | None = None) -> Path:
    """Several sequences (record, mesh) side by side."""
    plt, _ = _mpl()
    rows = int(np.ceil(len(items) / cols))
    fig = plt.figure(figsize=(4.2 * cols, 4.4 * rows), dpi=100)
    for i, (record, mesh) in enumerate(items):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        arr = _record_arrays(record, mesh)
        title = titles[i] if titles else record.get("text")
        draw_sequence(ax, arr["joints"], arr["obj_vertices"], arr["faces"], frames, arr["contact"], title,
                      arr["obj_centroid"])
    fig.tight_layout()
    return save_figure(fig, out)


def render_dataset_sheet(data_dir: str | Path, out: str | Path, split: str = "train", count: int = 6,
                         frames: int = 5) -> Path:
    """A contact sheet of ``count`` sequences of a dataset, different action families first."""
    from dechoi_ros.data.fbm_loader import load_object_mesh, load_split

    records = load_split(data_dir, split)
    chosen, seen = [], set()
    for rec in records:
        fam = rec.get("family", rec["obj_name"])
        if fam not in seen:
            chosen.append(rec)
            seen.add(fam)
        if len(chosen) == count:
            break
    for rec in records:
        if len(chosen) >= count:
            break
        if rec not in chosen:
            chosen.append(rec)
    items = [(rec, load_object_mesh(data_dir, rec)) for rec in chosen]
    return render_contact_sheet(items, out, frames)


def render_motion_gif(joints: np.ndarray, obj_vertices: np.ndarray | None, out: str | Path,
                      paths: dict[str, np.ndarray] | None = None, contact: np.ndarray | None = None,
                      faces: np.ndarray | None = None, fps: int = 30, step: int = 1, title: str | None = None,
                      size: int = 420) -> Path:
    """An animated GIF of a motion (T, 24, 3) with the object (T, N, 3) and optional paths (name -> (T, 3)).

    Drawn with PIL on a fixed orthographic camera (painter's order for the object
    triangles), so ~100 frames take about a second; contact frames are red.
    """
    import imageio.v2 as imageio
    from PIL import Image, ImageDraw

    from dechoi_ros.render.shaded import OrthoCamera

    joints = np.asarray(joints, np.float64)
    T = len(joints)
    pts = [joints.reshape(-1, 3)]
    if obj_vertices is not None:
        obj_vertices = np.asarray(obj_vertices, np.float64)
        pts.append(obj_vertices[:, :: max(1, obj_vertices.shape[1] // 200)].reshape(-1, 3))
    pts = np.concatenate(pts)
    lo, hi = pts.min(0) - 0.3, pts.max(0) + 0.3
    floor = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
    cam = OrthoCamera(np.concatenate([pts, floor]), (size, size), elev=25.0, azim=-60.0, pad=0.15)
    base = Image.new("RGB", (size, size), (250, 250, 250))
    draw = ImageDraw.Draw(base)
    draw.polygon([tuple(p) for p in cam.project(floor)], fill=(222, 222, 222))
    for x in np.arange(np.floor(lo[0]), hi[0], 0.5):
        draw.line([tuple(p) for p in cam.project(np.array([[x, lo[1], 0], [x, hi[1], 0]]))], fill=(205, 205, 205))
    for y in np.arange(np.floor(lo[1]), hi[1], 0.5):
        draw.line([tuple(p) for p in cam.project(np.array([[lo[0], y, 0], [hi[0], y, 0]]))], fill=(205, 205, 205))
    palette = [(60, 60, 60), (200, 120, 20), (30, 140, 60), (120, 60, 160)]
    for k, (name, path) in enumerate((paths or {}).items()):
        path = np.asarray(path, np.float64).copy()
        path[:, 2] = 0.0
        draw.line([tuple(p) for p in cam.project(path)], fill=palette[k % len(palette)], width=2)
        draw.text((6, 6 + 12 * k), name, fill=palette[k % len(palette)])
    if title:
        draw.text((6, size - 16), textwrap.shorten(title, 70), fill=(20, 20, 20))
    tri = _subsample_faces(faces, 600) if faces is not None else None
    parents = np.array(PARENTS[1:])
    images = []
    for t in range(0, T, max(1, step)):
        img = base.copy()
        d = ImageDraw.Draw(img)
        if obj_vertices is not None:
            v = obj_vertices[t]
            if tri is not None:
                tv = v[tri]
                order = np.argsort(cam.depth(tv.mean(1)))
                uv = cam.project(tv)
                normals = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
                shade = np.abs(normals @ cam.back) / np.maximum(np.linalg.norm(normals, axis=1), 1e-12)
                for i in order:
                    c = int(150 + 90 * shade[i])
                    d.polygon([tuple(p) for p in uv[i]], fill=(c, int(c * 0.72), 60))
            else:
                for p in cam.project(v[:: max(1, len(v) // 400)]):
                    d.point(tuple(p), fill=(224, 160, 64))
        color = (209, 52, 43) if contact is not None and bool(contact[t]) else (43, 93, 156)
        uv = cam.project(joints[t])
        for j, par in zip(range(1, 24), parents):
            d.line([tuple(uv[par]), tuple(uv[j])], fill=color, width=3)
        for j in (22, 23):
            x, y = uv[j]
            d.ellipse([x - 3, y - 3, x + 3, y + 3], fill=color)
        images.append(np.asarray(img))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(out, images, duration=1000.0 * max(1, step) / fps, loop=0)
    return out
