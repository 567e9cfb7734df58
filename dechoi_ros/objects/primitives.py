"""Solid building blocks for the procedural catalog, and exact booleans through manifold3d.

Every primitive is a closed (watertight) trimesh solid; multi-part objects are
fused with manifold3d's boolean union so the result is one closed surface and
an inside/outside test (hence the sign of an SDF) is well defined.  Parts are
made to overlap a little rather than merely touch, which keeps the unions robust.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh

#: Tessellation of round parts: fine enough to look round in a picture, coarse enough to stay small.
SECTIONS = 24


def box(size: Sequence[float], center: Sequence[float] = (0.0, 0.0, 0.0),
        rotation: np.ndarray | None = None) -> trimesh.Trimesh:
    """An axis-aligned box of full extents ``size`` centred at ``center`` (optionally rotated first)."""
    transform = np.eye(4)
    if rotation is not None:
        transform[:3, :3] = rotation
    transform[:3, 3] = center
    return trimesh.creation.box(extents=np.asarray(size, float), transform=transform)


def rod(radius: float, start: Sequence[float], end: Sequence[float],
        sections: int = SECTIONS) -> trimesh.Trimesh:
    """A round cylinder between two points (legs, poles, tubes, handles)."""
    return trimesh.creation.cylinder(radius=radius, segment=np.array([start, end], float), sections=sections)


def disc(radius: float, z0: float, z1: float, center_xy: Sequence[float] = (0.0, 0.0),
         sections: int = 2 * SECTIONS) -> trimesh.Trimesh:
    """A vertical cylinder from ``z0`` to ``z1`` (bases, table tops, bins)."""
    cx, cy = center_xy
    return rod(radius, (cx, cy, z0), (cx, cy, z1), sections)


def _ring(radius: float, z: float, center_xy: Sequence[float], sections: int) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    return np.stack([center_xy[0] + radius * np.cos(angles), center_xy[1] + radius * np.sin(angles),
                     np.full(sections, z)], axis=1)


def frustum(r0: float, r1: float, z0: float, z1: float, center_xy: Sequence[float] = (0.0, 0.0),
            sections: int = 2 * SECTIONS) -> trimesh.Trimesh:
    """A truncated cone, radius ``r0`` at ``z0`` and ``r1`` at ``z1`` (lamp shades, tapered bins)."""
    points = np.concatenate([_ring(r0, z0, center_xy, sections), _ring(r1, z1, center_xy, sections)])
    return trimesh.convex.convex_hull(points)


def tapered_box(bottom: Sequence[float], top: Sequence[float], z0: float, z1: float) -> trimesh.Trimesh:
    """A box whose xy footprint goes from ``bottom`` (w, d) at ``z0`` to ``top`` at ``z1`` (totes, bins)."""
    corners = []
    for (w, d), z in ((bottom, z0), (top, z1)):
        for sx in (-0.5, 0.5):
            for sy in (-0.5, 0.5):
                corners.append((sx * w, sy * d, z))
    return trimesh.convex.convex_hull(np.array(corners))


def rounded_box(size: Sequence[float], radius: float, center: Sequence[float] = (0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """A box with rounded edges and corners: the convex hull of eight corner spheres."""
    half = np.asarray(size, float) / 2.0 - radius
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    points = [sphere.vertices + np.array([sx, sy, sz]) * half
              for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    return trimesh.convex.convex_hull(np.concatenate(points) + np.asarray(center, float))


def ball(radius: float, center: Sequence[float]) -> trimesh.Trimesh:
    """A sphere (knobs, feet)."""
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    sphere.apply_translation(center)
    return sphere


def rotation_x(degrees: float) -> np.ndarray:
    """A rotation matrix about x (tilted screens and backs)."""
    return trimesh.transformations.rotation_matrix(np.radians(degrees), [1, 0, 0])[:3, :3]


def union(parts: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """The exact boolean union of closed parts (manifold3d), one watertight surface."""
    if len(parts) == 1:
        return parts[0].copy()
    return trimesh.boolean.union(list(parts), engine="manifold")


def difference(solid: trimesh.Trimesh, cutters: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """``solid`` minus the cutters (open crates, hand holes), still watertight."""
    return trimesh.boolean.difference([solid, *cutters], engine="manifold")
