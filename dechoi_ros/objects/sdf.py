"""Signed distance field of an object (negative inside) on a regular grid, with fast trilinear queries.

Exact distances come from libigl's AABB tree (``igl.signed_distance``).  Sign:
pseudonormal for a closed, consistently wound mesh (every catalog mesh), the
exact generalized winding number otherwise (robust to holes in user meshes).
Measured on the 3368-face clothesstand, 64^3 grid (262k points, 2-core machine):
libigl pseudonormal 1.0 s, libigl winding number 7.8 s, trimesh closest point +
contains about 400 s (30 s for 20k points); libigl's *fast* winding number mode
returns approximate distances (0.17 mm off on a box), so it is not used.
``pysdf`` 0.1.9 ships only a source archive whose build fails without system Eigen
headers; ``mesh-to-sdf`` 0.0.15 requires pyrender/PyOpenGL (it renders depth maps
to find the surface), which a headless machine lacks.  Neither was usable here.

Resolution: ``resolution`` nodes on the longest padded axis, cells no smaller
than ``min_cell`` (1 cm).  The default 128 resolves the thin parts (a 1.3 cm lamp
pole, tripod legs): of surface points 3 mm inside the mesh, a 64-node grid calls
11-27 % inside for the clothesstand and tripod, the 128-node grid 86-97 %.  It
costs 0.1-14 s per object to build (all 26 designs: 55 s, once; cached).

Grids are cached under ``settings.cache_dir()/sdf`` keyed by a hash of the mesh
and the grid settings, so the dataset generator pays for each object once.
"""
from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from scipy.ndimage import map_coordinates

from dechoi_ros.settings import cache_dir

_CACHE_VERSION = 1


def signed_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Exact signed distance (N,) from points to the mesh surface, negative inside."""
    import igl

    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    points = np.array(points, dtype=np.float64).reshape(-1, 3)
    closed = mesh.is_watertight and mesh.is_winding_consistent
    sign = igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL if closed else igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER
    distances = igl.signed_distance(points, vertices, faces, sign_type=sign)[0]
    return np.asarray(distances, dtype=np.float64)


def mesh_hash(mesh: trimesh.Trimesh) -> str:
    """A content hash of the geometry (vertices and faces), stable across processes."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def grid_layout(bounds: np.ndarray, resolution: int, margin: float, min_cell: float) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """Origin, cubic cell size and node counts: ``resolution`` nodes on the longest padded axis, cells >= min_cell."""
    lo = np.asarray(bounds[0], float) - margin
    size = np.asarray(bounds[1], float) + margin - lo
    cell = max(float(size.max()) / (resolution - 1), float(min_cell))
    shape = tuple(int(n) for n in np.ceil(size / cell - 1e-9).astype(int) + 1)
    return lo, cell, shape  # type: ignore[return-value]


def grid_upper(origin: np.ndarray, cell_size: float, shape) -> np.ndarray:
    """The far corner of a regular grid box (the last node)."""
    return np.asarray(origin) + (np.array(shape) - 1) * cell_size


def grid_nodes(origin: np.ndarray, cell_size: float, shape) -> np.ndarray:
    """All nodes (nx*ny*nz, 3) of a regular grid, x-major (``values.reshape(-1)`` order)."""
    axes = [origin[i] + cell_size * np.arange(shape[i]) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def grid_sdf_query(values: np.ndarray, origin: np.ndarray, cell_size: float, points: np.ndarray) -> np.ndarray:
    """Trilinear SDF (N,) of a grid at points (N, 3), plus the distance to the grid box for points beyond it
    (so it stays positive and grows outside, where the grid has no values)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    clamped = np.clip(points, origin, grid_upper(origin, cell_size, values.shape))
    coords = ((clamped - origin) / cell_size).T
    return map_coordinates(values, coords, order=1, mode="nearest") + np.linalg.norm(points - clamped, axis=1)


class ObjectSDF:
    """A precomputed SDF grid in the object's own frame; ``query`` interpolates it trilinearly.

    Points outside the grid get a conservative positive value: the value at the
    nearest grid point plus the distance to the grid box (the box has a margin
    around the mesh, so that value is positive and never reports contact).
    """

    def __init__(self, mesh: trimesh.Trimesh, resolution: int = 128, margin: float = 0.1,
                 min_cell: float = 0.01, use_cache: bool = True) -> None:
        if resolution < 2:
            raise ValueError(f"SDF resolution must be at least 2, got {resolution}")
        self.origin, self.cell_size, self.shape = grid_layout(mesh.bounds, resolution, margin, min_cell)
        key = f"{mesh_hash(mesh)}-{resolution}-{margin:.6g}-{min_cell:.6g}-v{_CACHE_VERSION}"
        path = cache_dir() / "sdf" / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.npy"
        values = _load_cached(path, self.shape) if use_cache else None
        if values is None:
            values = signed_distance(mesh, self.node_points()).reshape(self.shape).astype(np.float32)
            if use_cache:
                _save_cached(path, values)
        self.values = values
        self._torch: dict[tuple[str, str], object] = {}

    @property
    def upper(self) -> np.ndarray:
        """The far corner of the grid box."""
        return grid_upper(self.origin, self.cell_size, self.shape)

    def node_points(self) -> np.ndarray:
        """All grid nodes (nx*ny*nz, 3), x-major, matching ``values.reshape(-1)``."""
        return grid_nodes(self.origin, self.cell_size, self.shape)

    def query(self, points: np.ndarray) -> np.ndarray:
        """Trilinear SDF (N,) at points (N, 3) in the object's frame."""
        return grid_sdf_query(self.values, self.origin, self.cell_size, points)

    def query_torch(self, points):
        """Differentiable trilinear SDF for a tensor (..., 3) of points, on the points' device and dtype."""
        import torch
        import torch.nn.functional as F

        key = (str(points.device), str(points.dtype))
        grid = self._torch.get(key)
        if grid is None:
            grid = torch.as_tensor(self.values, dtype=points.dtype, device=points.device)[None, None]
            self._torch[key] = grid
        origin = torch.as_tensor(self.origin, dtype=points.dtype, device=points.device)
        upper = torch.as_tensor(self.upper, dtype=points.dtype, device=points.device)
        flat = points.reshape(-1, 3)
        clamped = torch.maximum(torch.minimum(flat, upper), origin)
        normalized = 2.0 * (clamped - origin) / (upper - origin) - 1.0
        # grid_sample reads the last coordinate as the first array axis: values are (x, y, z), so pass (z, y, x).
        sample_at = normalized.flip(-1).reshape(1, -1, 1, 1, 3)
        inside_values = F.grid_sample(grid, sample_at, mode="bilinear", padding_mode="border",
                                      align_corners=True).reshape(-1)
        outside = torch.linalg.norm(flat - clamped, dim=-1)
        return (inside_values + outside).reshape(points.shape[:-1])


def _load_cached(path: Path, shape: tuple[int, int, int]) -> np.ndarray | None:
    try:
        values = np.load(path, allow_pickle=False)
    except Exception:  # missing, truncated or foreign: rebuilt
        return None
    return values if values.shape == shape and values.dtype == np.float32 else None


def _save_cached(path: Path, values: np.ndarray) -> None:
    """Write atomically: several dataset workers may build the same grid at once."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npy")
    np.save(tmp, values)
    os.replace(tmp, path)


@lru_cache(maxsize=64)
def catalog_sdf(name: str, style: str = "train", variation_seed: int | None = None,
                resolution: int = 128) -> ObjectSDF:
    """The SDF of a catalog object, kept in memory (and on disk) for repeated use by one process.

    Building a default grid takes 0.1-14 s per distinct mesh, so a dataset generator
    should draw variation seeds from a small pool rather than one per sequence (or
    use :func:`dechoi_ros.objects.surface.closest_surface_points`, exact and fast).
    """
    from dechoi_ros.objects.catalog import make_object

    return ObjectSDF(make_object(name, style, variation_seed), resolution=resolution)  # type: ignore[arg-type]
