"""Basis Point Set encoding of object geometry (Prokudin et al., ICCV 2019).

The basis is 1024 points drawn uniformly in the unit ball with a fixed seed and
shipped as ``assets/objects/bps_basis_1024.npy`` so every model sees the same
basis.  The code of an object is, for every basis point, the vector from the
basis point to its nearest object point, with the object centred at its centroid.

Radius choice: the object is *not* rescaled into the ball (DESIGN.md: deltas to
the object centred at its centroid).  Metric size is information the model
needs (a 1.7 m lamp is grasped differently from a 0.3 m box); a lamp that
extends past the ball is fine because every basis point still has a nearest
object point, and the deltas then carry the extent.  Surface samples are used
rather than raw vertices, because a box has only eight vertices and its faces
would be invisible to the nearest-point search.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from dechoi_ros.settings import ASSETS_DIR

N_BASIS = 1024
BASIS_SEED = 20190827  # the BPS paper's arXiv date; any fixed value works, this one is shipped
BASIS_RADIUS = 1.0
BASIS_FILE = ASSETS_DIR / "objects" / f"bps_basis_{N_BASIS}.npy"
N_SURFACE_SAMPLES = 2048
SAMPLE_SEED = 0


def generate_basis(n_points: int = N_BASIS, seed: int = BASIS_SEED, radius: float = BASIS_RADIUS) -> np.ndarray:
    """Points uniform in the ball: a uniform direction times radius * u^(1/3) (float32, (n, 3))."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(n_points, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = radius * rng.uniform(size=(n_points, 1)) ** (1.0 / 3.0)
    return (directions * radii).astype(np.float32)


@lru_cache(maxsize=1)
def load_basis() -> np.ndarray:
    """The shipped basis (read-only (1024, 3) float32)."""
    basis = np.load(BASIS_FILE)
    basis.setflags(write=False)
    return basis


def bps_encode(points: np.ndarray, basis: np.ndarray | None = None) -> np.ndarray:
    """Deltas (len(basis), 3) from each basis point to its nearest point of ``points``.

    ``points`` must already be centred at the object's centroid (see
    :func:`mesh_bps`); nothing is recentred or rescaled here.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"bps_encode expects points of shape (N, 3) with N > 0, got {points.shape}")
    basis = load_basis() if basis is None else np.asarray(basis, dtype=np.float64)
    _, nearest = cKDTree(points).query(basis, k=1)
    return (points[nearest] - basis).astype(np.float32)


def bps_encode_batch(point_sets: Sequence[np.ndarray] | np.ndarray, basis: np.ndarray | None = None) -> np.ndarray:
    """:func:`bps_encode` for several point sets (each may have its own N): (B, len(basis), 3)."""
    basis = load_basis() if basis is None else basis
    return np.stack([bps_encode(points, basis) for points in point_sets])


def surface_points(mesh: trimesh.Trimesh, n_points: int = N_SURFACE_SAMPLES, seed: int = SAMPLE_SEED) -> np.ndarray:
    """Area-uniform surface samples (deterministic by seed) so faces, not only vertices, are seen."""
    points, _ = trimesh.sample.sample_surface(mesh, n_points, seed=seed)
    return np.asarray(points, dtype=np.float64)


def mesh_bps(mesh: trimesh.Trimesh, basis: np.ndarray | None = None, n_points: int = N_SURFACE_SAMPLES,
             seed: int = SAMPLE_SEED, center: np.ndarray | None = None) -> np.ndarray:
    """The BPS code of a mesh: surface samples centred at ``center`` (default: the vertex centroid).

    The default centre is :func:`dechoi_ros.objects.catalog.object_centroid`, the
    same point the features use as the object position.
    """
    from dechoi_ros.objects.catalog import object_centroid

    center = object_centroid(mesh) if center is None else np.asarray(center, dtype=np.float64)
    return bps_encode(surface_points(mesh, n_points, seed) - center, basis)
