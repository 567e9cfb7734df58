"""The 2D walkability grid of a scene (the planner's map).

Conventions match nav_msgs/OccupancyGrid: ``occupied[i, j]`` is row i (y) and
column j (x); ``origin_xy`` is the world position of the lower-left corner of
cell (0, 0); cell (i, j) covers x in [ox + j res, ox + (j+1) res) and likewise
for y.  Cells are passed around as (row, col) integer pairs.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
import trimesh
from scipy import ndimage

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning import _raster

BODY_BAND = (0.05, 1.8)  # metres above the floor where any geometry blocks walking
DEFAULT_RESOLUTION = 0.05
DEFAULT_MARGIN = 0.3


@dataclass(frozen=True, eq=False)
class SceneGrid:
    """Occupancy on a regular grid; True = not walkable."""

    occupied: np.ndarray
    resolution: float = DEFAULT_RESOLUTION
    origin_xy: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.ndim != 2 or occ.dtype != bool:
            raise DechoiError(f"SceneGrid.occupied must be a 2D bool array, got {occ.dtype} {occ.shape}")
        if not self.resolution > 0:
            raise DechoiError(f"SceneGrid resolution must be positive, got {self.resolution}")
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin_xy", (float(self.origin_xy[0]), float(self.origin_xy[1])))

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    def world_to_cell(self, xy: np.ndarray | Iterable[float]) -> np.ndarray:
        """World xy (..., 2) -> integer (row, col) (..., 2) of the containing cell (may be out of bounds)."""
        xy = np.asarray(xy, dtype=float)
        uv = (xy - np.asarray(self.origin_xy)) / self.resolution
        return np.floor(uv[..., ::-1]).astype(np.int64)

    def cell_to_world(self, cells: np.ndarray | Iterable[int]) -> np.ndarray:
        """(row, col) (..., 2) -> world xy (..., 2) of the cell centres."""
        ij = np.asarray(cells, dtype=float)
        return (ij[..., ::-1] + 0.5) * self.resolution + np.asarray(self.origin_xy)

    def in_bounds(self, cells: np.ndarray | Iterable[int]) -> np.ndarray:
        ij = np.asarray(cells)
        h, w = self.shape
        return (ij[..., 0] >= 0) & (ij[..., 0] < h) & (ij[..., 1] >= 0) & (ij[..., 1] < w)

    def is_free(self, cell: Iterable[int]) -> bool:
        i, j = (int(c) for c in cell)
        return bool(self.in_bounds((i, j))) and not bool(self.occupied[i, j])

    def with_occupied(self, occupied: np.ndarray) -> "SceneGrid":
        return SceneGrid(occupied=occupied, resolution=self.resolution, origin_xy=self.origin_xy)


def inflate(grid: SceneGrid, margin_m: float = DEFAULT_MARGIN) -> SceneGrid:
    """Block every cell whose centre is within ``margin_m`` of an occupied cell centre.

    A human is not a point: the margin keeps the planned pelvis path a body
    radius away from walls and furniture.  Uses an exact Euclidean distance
    transform, so the margin is round, not a square dilation.
    """
    if margin_m < 0:
        raise DechoiError(f"inflation margin must be >= 0, got {margin_m}")
    if margin_m == 0 or not grid.occupied.any():
        return grid.with_occupied(grid.occupied.copy())
    dist = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution
    return grid.with_occupied(dist <= margin_m + 1e-9)


def clearance(grid: SceneGrid) -> np.ndarray:
    """Distance in metres from each cell centre to the nearest occupied cell centre."""
    if not grid.occupied.any():
        return np.full(grid.shape, np.inf)
    return ndimage.distance_transform_edt(~grid.occupied) * grid.resolution


def _scene_meshes(scene: object) -> list[trimesh.Trimesh]:
    inner = getattr(scene, "scene", scene)  # an IndoorScene carries its trimesh scene
    if isinstance(inner, trimesh.Trimesh):
        return [inner]
    if isinstance(inner, trimesh.Scene):
        return [g for g in inner.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    raise DechoiError(f"cannot project {type(scene).__name__} to a grid (need a trimesh Scene or Trimesh)")


def _closed_parts(mesh: trimesh.Trimesh, max_faces: int = 200_000) -> list[trimesh.Trimesh]:
    """The closed (watertight) pieces of a mesh, whose insides the parity test can fill.

    A merged export (furniture and an open floor sheet in one mesh) is not
    watertight as a whole, but its boxes still are; very large scans are
    treated as open surfaces only.
    """
    if mesh.is_watertight:
        return [mesh]
    if len(mesh.faces) > max_faces:
        return []
    return list(mesh.split(only_watertight=True))


def project_scene(
    scene: object,
    resolution: float = DEFAULT_RESOLUTION,
    band: tuple[float, float] = BODY_BAND,
    floor_z: float = 0.0,
    bounds_xy: tuple[tuple[float, float], tuple[float, float]] | None = None,
    pad_cells: int = 2,
) -> SceneGrid:
    """Rasterise a scene: a cell is occupied when any geometry lies in the body band above it.

    Two tests together cover every case: (1) the parts of all surfaces inside
    the band [floor_z + band[0], floor_z + band[1]] are clipped out and their
    footprints rasterised (this catches table tops and open scan surfaces);
    (2) for closed meshes, a vertical-ray parity test at mid-band finds cells
    whose solid spans the whole band (a thick wall's inside has no surface in
    the band).  Anything fully below (rugs, the floor) or above (lamps) is free.
    """
    meshes = _scene_meshes(scene)
    if not meshes:
        raise DechoiError("scene has no triangles to project")
    z_lo, z_hi = floor_z + band[0], floor_z + band[1]
    if not z_hi > z_lo:
        raise DechoiError(f"body band {band} is empty")
    if bounds_xy is None:
        lo = np.min([m.bounds[0, :2] for m in meshes], axis=0)
        hi = np.max([m.bounds[1, :2] for m in meshes], axis=0)
    else:
        lo, hi = np.asarray(bounds_xy[0], float), np.asarray(bounds_xy[1], float)
    origin = lo - pad_cells * resolution
    width = int(np.ceil((hi[0] - origin[0]) / resolution)) + pad_cells
    height = int(np.ceil((hi[1] - origin[1]) / resolution)) + pad_cells
    if width * height > 40_000_000:
        raise DechoiError(f"grid of {height} x {width} cells at {resolution} m is too large")
    occupied = np.zeros((height, width), dtype=bool)
    z_mid = 0.5 * (z_lo + z_hi)
    for mesh in meshes:
        verts = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        v, f = trimesh.intersections.slice_faces_plane(verts, faces, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, z_lo]))[:2]
        if len(f):
            v, f = trimesh.intersections.slice_faces_plane(v, f, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, z_hi]))[:2]
        if len(f):
            tri = (v[f][:, :, :2] - origin) / resolution
            _raster.mark_triangles(np.ascontiguousarray(tri), occupied)
        for solid in _closed_parts(mesh):
            tri3 = np.asarray(solid.triangles, dtype=float).copy()
            tri3[:, :, :2] = (tri3[:, :, :2] - origin) / resolution
            counts = np.zeros((height, width), dtype=np.int32)
            _raster.count_crossings_above(np.ascontiguousarray(tri3), z_mid, counts)
            occupied |= (counts % 2) == 1
    return SceneGrid(occupied=occupied, resolution=resolution, origin_xy=(float(origin[0]), float(origin[1])))


def largest_free_component(grid: SceneGrid) -> np.ndarray:
    """Mask of the largest 8-connected free region (where starts and goals are sampled)."""
    labels, n = ndimage.label(~grid.occupied, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return np.zeros(grid.shape, dtype=bool)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))
