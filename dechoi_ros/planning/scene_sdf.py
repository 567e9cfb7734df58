"""Signed distance field of a scene (negative inside walls and furniture), for P_o->s and P_h->s.

A scene is a union of closed parts (walls, furniture boxes, a scanned mesh's
pieces).  The field on a regular grid is the minimum over the parts of each
part's exact signed distance (libigl, :func:`dechoi_ros.objects.sdf.signed_distance`):
exact outside the union and a lower bound of the depth inside it, with the sign
right even where parts overlap or touch (a concatenated mesh would give the
inner faces' sign there).  Parts whose top lies below the grid's body band (the
floor slab, a rug) are left out on purpose: standing on the floor is H_feet's
business, not a scene penetration.

Queries are trilinear on the grid; a point whose xy lies outside the (dilated)
footprint of every part is not interpolated and gets its 2D distance to the
footprint minus one cell, a non-negative lower bound of its true distance, so a
body walking through an empty room costs one table look-up per vertex (only
the sign and the depth inside matter to the penetration metrics).
Grids are cached on disk (``settings.cache_dir()/scene_sdf``) by a hash of the
parts and the grid settings: the benchmark builds each scene once.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import trimesh
from scipy import ndimage

from dechoi_ros.errors import DechoiError
from dechoi_ros.objects.sdf import grid_nodes, grid_sdf_query, grid_upper
from dechoi_ros.planning.grid import BODY_BAND
from dechoi_ros.settings import cache_dir

_CACHE_VERSION = 1


def scene_parts(scene, min_top: float = BODY_BAND[0]) -> list[trimesh.Trimesh]:
    """The meshes of a trimesh scene (or IndoorScene) in world coordinates whose top is above ``min_top``."""
    scene = getattr(scene, "scene", scene)
    meshes = scene.dump() if isinstance(scene, trimesh.Scene) else [scene]
    parts = [m for m in meshes if isinstance(m, trimesh.Trimesh) and len(m.faces) and m.bounds[1][2] > min_top]
    if not parts:
        raise DechoiError("scene SDF: the scene has no geometry above the floor")
    return parts


def _parts_hash(parts: list[trimesh.Trimesh]) -> str:
    digest = hashlib.sha256()
    for m in parts:
        digest.update(np.ascontiguousarray(m.vertices, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(m.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


class SceneSDF:
    """SDF grid of a scene in the world frame (metres); ``query(points)`` -> distances, negative inside."""

    def __init__(self, scene, cell: float = 0.05, margin: float = 0.1, use_cache: bool = True) -> None:
        from dechoi_ros.objects.sdf import signed_distance

        if not cell > 0:
            raise DechoiError(f"scene SDF cell must be positive, got {cell}")
        parts = scene_parts(scene)
        lo = np.min([m.bounds[0] for m in parts], axis=0) - margin
        hi = np.max([m.bounds[1] for m in parts], axis=0) + margin
        self.origin, self.cell_size = lo, float(cell)
        self.shape = tuple(int(n) for n in np.ceil((hi - lo) / cell - 1e-9).astype(int) + 1)
        key = f"{_parts_hash(parts)}-{cell:.6g}-{margin:.6g}-v{_CACHE_VERSION}"
        path = cache_dir() / "scene_sdf" / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.npz"
        loaded = _load(path, self.shape) if use_cache else None
        if loaded is None:
            nodes = self.node_points()
            values = np.full(len(nodes), np.inf)
            footprint = np.zeros(self.shape[:2], bool)
            for m in parts:
                # Exact distance only where this part can be the nearest within a few cells;
                # elsewhere the other parts or the far value decide (min over parts).
                near = np.all((nodes >= m.bounds[0] - 4 * cell) & (nodes <= m.bounds[1] + 4 * cell), axis=1)
                d = signed_distance(m, nodes[near])
                values[near] = np.minimum(values[near], d)
                i0 = np.clip(np.floor((m.bounds[0][:2] - lo[:2]) / cell).astype(int), 0, None)
                i1 = np.ceil((m.bounds[1][:2] - lo[:2]) / cell).astype(int) + 1
                footprint[i0[0]:i1[0], i0[1]:i1[1]] = True
            # Nodes far from every part: a distance to the nearest part's box is enough for a lower bound.
            far = ~np.isfinite(values)
            if far.any():
                values[far] = 4 * cell
            values = values.reshape(self.shape).astype(np.float32)
            if use_cache:
                _save(path, values, footprint)
        else:
            values, footprint = loaded
        self.values = values
        self.footprint = ndimage.binary_dilation(footprint, iterations=2)
        # 2D distance (m) from a node column to the footprint: the lower bound for culled points.
        # Lower bound of the distance from a node column outside the footprint to any geometry: its 2D
        # distance to the footprint less one cell (the footprint covers every part's xy box).
        self._lower = np.maximum(ndimage.distance_transform_edt(~self.footprint) * self.cell_size - self.cell_size,
                                 0.0).astype(np.float32)

    @property
    def upper(self) -> np.ndarray:
        return grid_upper(self.origin, self.cell_size, self.shape)

    def node_points(self) -> np.ndarray:
        return grid_nodes(self.origin, self.cell_size, self.shape)

    def query(self, points: np.ndarray) -> np.ndarray:
        """SDF (N,) at world points (N, 3), negative inside.

        Near geometry (the point's xy, projected onto the grid box, in the dilated footprint): trilinear
        on the grid, plus the distance to the grid box for points beyond it (positive there, as
        :class:`~dechoi_ros.objects.sdf.ObjectSDF`). Elsewhere: the 2D distance to the footprint less a
        cell, a non-negative lower bound of the true distance, at the cost of one look-up.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ij = np.rint((points[:, :2] - self.origin[:2]) / self.cell_size).astype(np.int64)
        np.clip(ij, 0, np.array(self.shape[:2]) - 1, out=ij)
        near = self.footprint[ij[:, 0], ij[:, 1]]
        out = self._lower[ij[:, 0], ij[:, 1]].astype(np.float64)
        if near.any():
            out[near] = grid_sdf_query(self.values, self.origin, self.cell_size, points[near])
        return out

    __call__ = query


def _load(path: Path, shape: tuple[int, ...]):
    try:
        with np.load(path, allow_pickle=False) as data:
            values, footprint = data["values"], data["footprint"]
    except Exception:  # missing, truncated (BadZipFile, EOFError) or foreign: rebuilt
        return None
    if values.shape != tuple(shape) or values.dtype != np.float32:
        return None
    return values, footprint.astype(bool)


def _save(path: Path, values: np.ndarray, footprint: np.ndarray) -> None:
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, values=values, footprint=footprint)
    os.replace(tmp, path)
