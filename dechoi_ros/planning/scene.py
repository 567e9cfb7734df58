"""Indoor scenes for DynaPlan: seeded procedural rooms and scene-mesh loading.

Procedural scenes are small trimesh scenes (z up, floor top at z = 0, metres):
one or two rooms inside outer walls, an interior wall with one or two door
gaps, and axis-aligned furniture boxes.  Two pieces are there on purpose to
exercise the body-height rule of the grid projection: a rug (below 5 cm) and
a pendant lamp (above 1.8 m) never block walking.  Real scans (Replica-style
``.ply``/``.glb``) load through :func:`load_scene_mesh`, which converts a
y-up file to the z-up world frame and puts the floor at z = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from dechoi_ros.errors import DechoiError

WALL_HEIGHT = 2.5
WALL_THICKNESS = 0.1

# name: (size along x, size along y, height) in metres before the yaw.
FURNITURE: dict[str, tuple[float, float, float]] = {
    "bed": (2.0, 1.5, 0.55),
    "sofa": (1.9, 0.85, 0.8),
    "shelf": (0.9, 0.35, 2.0),
    "wardrobe": (1.2, 0.6, 2.1),
    "table": (1.4, 0.8, 0.75),
    "desk": (1.2, 0.6, 0.75),
    "armchair": (0.8, 0.8, 0.9),
}


@dataclass(frozen=True)
class Placement:
    """One furniture piece: its catalog name and axis-aligned footprint."""

    name: str
    xy_min: tuple[float, float]
    xy_max: tuple[float, float]
    height: float


@dataclass
class IndoorScene:
    """A procedural scene plus the layout facts that built it (for tests and plots)."""

    scene: trimesh.Scene
    seed: int
    size_xy: tuple[float, float]
    rooms: list[tuple[float, float, float, float]]
    doors: list[tuple[float, float, float]] = field(default_factory=list)  # (x, y_center, width)
    furniture: list[Placement] = field(default_factory=list)


def _box(xmin: float, ymin: float, zmin: float, xmax: float, ymax: float, zmax: float) -> trimesh.Trimesh:
    extents = [xmax - xmin, ymax - ymin, zmax - zmin]
    centre = [(xmin + xmax) / 2, (ymin + ymax) / 2, (zmin + zmax) / 2]
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def furniture_mesh(name: str, xy_min: tuple[float, float], xy_max: tuple[float, float], height: float) -> trimesh.Trimesh:
    """A furniture piece as boxes: tables and desks get a top and four legs (free space below)."""
    (x0, y0), (x1, y1) = xy_min, xy_max
    if name in ("table", "desk"):
        leg = 0.05
        parts = [_box(x0, y0, height - 0.04, x1, y1, height)]
        for lx, ly in ((x0, y0), (x1 - leg, y0), (x0, y1 - leg), (x1 - leg, y1 - leg)):
            parts.append(_box(lx, ly, 0.0, lx + leg, ly + leg, height - 0.04))
        return trimesh.util.concatenate(parts)
    return _box(x0, y0, 0.0, x1, y1, height)


def _overlaps(a: tuple[float, float, float, float], b: tuple[float, float, float, float], gap: float) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


def _rect_point_distance(rect: tuple[float, float, float, float], x: float, y: float) -> float:
    dx = max(rect[0] - x, 0.0, x - rect[2])
    dy = max(rect[1] - y, 0.0, y - rect[3])
    return float(np.hypot(dx, dy))


def procedural_scene(
    seed: int,
    size_xy: tuple[float, float] | None = None,
    two_rooms: bool | None = None,
    furniture_per_room: tuple[int, int] = (2, 4),
) -> IndoorScene:
    """Build a seeded indoor scene; the same seed always gives the same geometry.

    The inner free space is ``[0, Lx] x [0, Ly]``; outer walls sit just outside
    it, so the whole scene fits a 200 x 200 grid at 5 cm for sizes up to 9.6 m.
    """
    rng = np.random.default_rng(seed)
    lx, ly = size_xy if size_xy is not None else (float(rng.uniform(6.0, 9.6)), float(rng.uniform(5.0, 9.6)))
    if lx <= 2.0 or ly <= 2.0:
        raise DechoiError(f"scene size {lx:.2f} x {ly:.2f} m is too small (both sides must exceed 2 m)")
    if two_rooms is None:
        two_rooms = bool(rng.random() < 0.75)
    t, h = WALL_THICKNESS, WALL_HEIGHT
    scene = trimesh.Scene()
    scene.add_geometry(_box(-t, -t, -0.05, lx + t, ly + t, 0.0), node_name="floor", geom_name="floor")
    walls = [
        _box(-t, -t, 0.0, lx + t, 0.0, h),
        _box(-t, ly, 0.0, lx + t, ly + t, h),
        _box(-t, 0.0, 0.0, 0.0, ly, h),
        _box(lx, 0.0, 0.0, lx + t, ly, h),
    ]
    rooms: list[tuple[float, float, float, float]] = [(0.0, 0.0, lx, ly)]
    doors: list[tuple[float, float, float]] = []
    if two_rooms:
        split = float(rng.uniform(0.4, 0.6) * lx)
        n_doors = 2 if rng.random() < 0.5 and ly > 4.5 else 1
        # Doors in disjoint bands of the interior wall so two doors never merge.
        bands = np.linspace(0.3, ly - 0.3, n_doors + 1)
        spans = []
        for k in range(n_doors):
            width = float(rng.uniform(0.9, 1.2))
            lo, hi = bands[k] + width / 2, bands[k + 1] - width / 2
            centre = float(rng.uniform(lo, hi)) if hi > lo else float((bands[k] + bands[k + 1]) / 2)
            doors.append((split, centre, width))
            spans.append((centre - width / 2, centre + width / 2))
        y = 0.0
        for a, b in spans:
            walls.append(_box(split - t / 2, y, 0.0, split + t / 2, a, h))
            y = b
        walls.append(_box(split - t / 2, y, 0.0, split + t / 2, ly, h))
        rooms = [(0.0, 0.0, split - t / 2, ly), (split + t / 2, 0.0, lx, ly)]
    for k, wall in enumerate(walls):
        scene.add_geometry(wall, node_name=f"wall_{k}", geom_name=f"wall_{k}")

    placed: list[Placement] = []
    names = sorted(FURNITURE)
    for r, (rx0, ry0, rx1, ry1) in enumerate(rooms):
        wanted = int(rng.integers(furniture_per_room[0], furniture_per_room[1] + 1))
        for _ in range(wanted):
            for _attempt in range(30):
                name = names[int(rng.integers(len(names)))]
                sx, sy, sz = FURNITURE[name]
                if rng.random() < 0.5:
                    sx, sy = sy, sx
                if sx > (rx1 - rx0) - 0.8 or sy > (ry1 - ry0) - 0.8:
                    continue
                x0 = float(rng.uniform(rx0, rx1 - sx))
                y0 = float(rng.uniform(ry0, ry1 - sy))
                if rng.random() < 0.6:  # most furniture stands against a wall
                    side = int(rng.integers(4))
                    x0 = rx0 if side == 0 else (rx1 - sx if side == 1 else x0)
                    y0 = ry0 if side == 2 else (ry1 - sy if side == 3 else y0)
                rect = (x0, y0, x0 + sx, y0 + sy)
                if any(_overlaps(rect, (p.xy_min + p.xy_max), 0.7) for p in placed):
                    continue
                if any(_rect_point_distance(rect, dx, dy) < 0.9 + dw / 2 for dx, dy, dw in doors):
                    continue  # keep every door approachable
                placed.append(Placement(name, (rect[0], rect[1]), (rect[2], rect[3]), sz))
                break
    for k, p in enumerate(placed):
        scene.add_geometry(furniture_mesh(p.name, p.xy_min, p.xy_max, p.height),
                           node_name=f"{p.name}_{k}", geom_name=f"{p.name}_{k}")
    # Decor that must not block: a rug below 5 cm and a lamp above 1.8 m in the first room.
    rx0, ry0, rx1, ry1 = rooms[0]
    cx, cy = (rx0 + rx1) / 2, (ry0 + ry1) / 2
    scene.add_geometry(_box(cx - 0.8, cy - 0.5, 0.0, cx + 0.8, cy + 0.5, 0.01), node_name="rug", geom_name="rug")
    scene.add_geometry(_box(cx - 0.2, cy - 0.2, 2.0, cx + 0.2, cy + 0.2, 2.3), node_name="pendant_lamp",
                       geom_name="pendant_lamp")
    return IndoorScene(scene=scene, seed=seed, size_xy=(lx, ly), rooms=rooms, doors=doors, furniture=placed)


def estimate_floor_z(meshes: list[trimesh.Trimesh], bin_m: float = 0.01) -> float:
    """Height of the floor: the level holding the most upward-facing surface area.

    The lowest vertex is not the floor when the floor is a slab or a scan has
    stray points below it; the largest horizontal up-facing area is.
    """
    z, area = [], []
    for m in meshes:
        up = m.face_normals[:, 2] > 0.9
        if up.any():
            z.append(m.triangles_center[up, 2])
            area.append(m.area_faces[up])
    if not z:
        return min(float(m.bounds[0, 2]) for m in meshes)
    zc, ac = np.concatenate(z), np.concatenate(area)
    bins = np.floor((zc - zc.min()) / bin_m).astype(np.int64)
    best = int(np.argmax(np.bincount(bins, weights=ac)))
    sel = bins == best
    return float(np.average(zc[sel], weights=ac[sel]))


def load_scene_mesh(path: str | Path, up_axis: str = "z", floor_to_zero: bool = True) -> trimesh.Scene:
    """Load a scene mesh (.ply/.glb/.obj...) into the z-up world frame.

    ``up_axis="y"`` rotates +y onto +z (x stays x), as Replica and most glTF
    files are y-up.  With ``floor_to_zero`` the floor (:func:`estimate_floor_z`)
    is moved to z = 0.
    """
    path = Path(path)
    if up_axis not in ("z", "y"):
        raise DechoiError(f"up_axis must be 'z' or 'y', got {up_axis!r} (for {path})")
    if not path.is_file():
        raise DechoiError(f"scene mesh not found: {path}")
    try:
        loaded = trimesh.load(str(path), force="scene")
    except Exception as err:  # trimesh raises many types for bad files
        raise DechoiError(f"cannot read scene mesh {path}: {err}") from err
    if not isinstance(loaded, trimesh.Scene) or not loaded.geometry:
        raise DechoiError(f"scene mesh {path} holds no geometry")
    meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        raise DechoiError(f"scene mesh {path} holds no triangles")
    scene = trimesh.Scene()
    if up_axis == "y":
        turn = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])  # y -> z, z -> -y
        for m in meshes:
            m.apply_transform(turn)
    if floor_to_zero:
        z0 = estimate_floor_z(meshes)
        for m in meshes:
            m.apply_translation([0.0, 0.0, -z0])
    for k, m in enumerate(meshes):
        scene.add_geometry(m, node_name=f"mesh_{k}", geom_name=f"mesh_{k}")
    return scene
