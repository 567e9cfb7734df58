"""Compiled (numba) triangle rasterisation onto a 2D cell grid.

Coordinates are continuous cell units: column u = (x - ox) / res, row
v = (y - oy) / res, so cell (i, j) spans [j, j+1) x [i, i+1) and its centre is
(j + 0.5, i + 0.5).  Two kernels: a conservative footprint (every cell a
triangle touches, degenerate vertical faces included) and a vertical-ray
crossing count used to find the inside of closed solids by parity.
"""
from __future__ import annotations

import numpy as np
from numba import njit

# A tiny irrational-ish offset so parity rays never pass exactly through shared
# edges or vertices of axis-aligned geometry.
_RAY_DU = 1.2345e-6
_RAY_DV = 2.3456e-6


@njit(cache=True)
def _mark(out, u, v):
    h, w = out.shape
    j = int(np.floor(u))
    i = int(np.floor(v))
    if 0 <= i < h and 0 <= j < w:
        out[i, j] = True


@njit(cache=True)
def mark_triangles(tri, out):
    """Set every cell of ``out`` (bool H x W) that a 2D triangle touches.

    ``tri`` is (n, 3, 2) in cell units.  Edges are walked at a quarter cell so
    zero-area triangles (vertical walls seen from above) still mark a line;
    cell centres inside the triangle are marked too.
    """
    h, w = out.shape
    for t in range(tri.shape[0]):
        for e in range(3):
            u0, v0 = tri[t, e, 0], tri[t, e, 1]
            u1, v1 = tri[t, (e + 1) % 3, 0], tri[t, (e + 1) % 3, 1]
            n = int(max(abs(u1 - u0), abs(v1 - v0)) * 4.0) + 1
            for s in range(n + 1):
                a = s / n
                _mark(out, u0 + a * (u1 - u0), v0 + a * (v1 - v0))
        ax, ay = tri[t, 0, 0], tri[t, 0, 1]
        bx, by = tri[t, 1, 0], tri[t, 1, 1]
        cx, cy = tri[t, 2, 0], tri[t, 2, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        j0 = max(int(np.floor(min(ax, bx, cx))), 0)
        j1 = min(int(np.floor(max(ax, bx, cx))), w - 1)
        i0 = max(int(np.floor(min(ay, by, cy))), 0)
        i1 = min(int(np.floor(max(ay, by, cy))), h - 1)
        for i in range(i0, i1 + 1):
            py = i + 0.5
            for j in range(j0, j1 + 1):
                px = j + 0.5
                w0 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                w1 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
                w2 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
                if (w0 >= 0 and w1 >= 0 and w2 >= 0) or (w0 <= 0 and w1 <= 0 and w2 <= 0):
                    out[i, j] = True


@njit(cache=True)
def count_crossings_above(tri, z_level, counts):
    """Add, per cell, how many triangles a vertical ray from (centre, z_level) upward crosses.

    ``tri`` is (n, 3, 3): u, v in cell units and z in metres.  For one closed
    mesh an odd count means the cell centre at ``z_level`` lies inside it.
    """
    h, w = counts.shape
    for t in range(tri.shape[0]):
        ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
        bx, by, bz = tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2]
        cx, cy, cz = tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        if max(az, bz, cz) <= z_level:
            continue
        j0 = max(int(np.floor(min(ax, bx, cx))), 0)
        j1 = min(int(np.floor(max(ax, bx, cx))), w - 1)
        i0 = max(int(np.floor(min(ay, by, cy))), 0)
        i1 = min(int(np.floor(max(ay, by, cy))), h - 1)
        for i in range(i0, i1 + 1):
            py = i + 0.5 + _RAY_DV
            for j in range(j0, j1 + 1):
                px = j + 0.5 + _RAY_DU
                w0 = ((cx - bx) * (py - by) - (cy - by) * (px - bx)) / area
                w1 = ((ax - cx) * (py - cy) - (ay - cy) * (px - cx)) / area
                w2 = 1.0 - w0 - w1
                if w0 > 0 and w1 > 0 and w2 > 0:
                    z = w0 * az + w1 * bz + w2 * cz
                    if z > z_level:
                        counts[i, j] += 1
