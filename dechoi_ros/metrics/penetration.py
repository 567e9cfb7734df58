"""Penetration of body (or object) vertices into an object or a scene, through any SDF.

The SDF is any callable ``sdf(points[N, 3]) -> distances[N]`` in the geometry's own rest
frame, negative inside (e.g. ``dechoi_ros.objects.sdf.ObjectSDF(...).query``, or an
analytic function in tests), so this module does not depend on how the SDF is built.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics._checks import as_array

SdfFn = Callable[[np.ndarray], np.ndarray]
#: Query points per SDF call (bounds memory for big grids; ~40 MB of float64 coordinates).
_POINTS_PER_CALL = 1_500_000


def _to_local(points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None,
              scale: np.ndarray | None) -> np.ndarray:
    """Map world points (b, V, 3) into the rest frame: ``R^T (p - t) / s``."""
    local = points if trans is None else points - trans[:, None, :]
    if rot is not None:
        local = np.einsum("bji,bvj->bvi", rot, local)  # R^T applied to each point
    if scale is not None:
        local = local / scale[:, None, None]
    return local


def penetration(body_vertices: np.ndarray, obj_rot: np.ndarray | None, obj_trans: np.ndarray | None,
                sdf_fn: SdfFn, vertex_index: np.ndarray | None = None, *,
                obj_scale: float | np.ndarray | None = None,
                bounds: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """Mean penetration depth (m) of vertices into the geometry described by ``sdf_fn``.

    With world vertices ``p_tv`` (T, V, 3) and the geometry's pose per frame (its world
    points are ``s_t R_t x + t_t``), each vertex is mapped to the rest frame as
    ``x_tv = R_t^T (p_tv - t_t) / s_t`` and::

        P = mean_{t, v in vertex_index} |min(s_t * sdf(x_tv), 0)|

    (the distance is scaled back to world metres by ``s_t``, as CHOIS does). P_hand uses
    the hand vertex indices, P_body all vertices (``vertex_index=None``). For a scene SDF
    (P_o->s, P_h->s) pass ``obj_rot=None, obj_trans=None`` (identity pose).

    ``bounds`` (optional ``(lo[3], hi[3])``, rest frame) is an axis-aligned box containing
    the geometry: points outside it have a non-negative distance, contribute exactly 0,
    and are not queried, which saves most SDF calls for a body next to a small object.
    """
    verts = as_array(body_vertices, "body_vertices", (None, None, 3))
    num_frames = verts.shape[0]
    if vertex_index is not None:
        verts = verts[:, np.asarray(vertex_index, dtype=np.int64)]
    rot = None if obj_rot is None else as_array(obj_rot, "obj_rot", (num_frames, 3, 3))
    trans = None if obj_trans is None else as_array(obj_trans, "obj_trans", (num_frames, 3))
    scale = None
    if obj_scale is not None:
        scale = np.broadcast_to(np.asarray(obj_scale, dtype=np.float64).reshape(-1), (num_frames,))
        if np.any(scale <= 0):
            raise DechoiError("penetration: obj_scale must be positive")
    num_verts = verts.shape[1]
    if num_frames == 0 or num_verts == 0:
        return float("nan")
    lo = hi = None
    if bounds is not None:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bounds)
    total = 0.0
    step = max(1, _POINTS_PER_CALL // num_verts)
    for start in range(0, num_frames, step):
        sl = slice(start, start + step)
        local = _to_local(verts[sl], None if rot is None else rot[sl],
                          None if trans is None else trans[sl], None if scale is None else scale[sl])
        # Per-point world scale so distances come back in metres.
        s = np.ones(local.shape[:2]) if scale is None else np.broadcast_to(scale[sl, None], local.shape[:2])
        pts = local.reshape(-1, 3)
        s = s.reshape(-1)
        if lo is not None:
            inside = np.all((pts >= lo) & (pts <= hi), axis=1)
            pts, s = pts[inside], s[inside]
        if pts.shape[0] == 0:
            continue
        dist = np.asarray(sdf_fn(pts), dtype=np.float64).reshape(-1)
        if dist.shape[0] != pts.shape[0]:
            raise DechoiError(f"penetration: sdf_fn returned {dist.shape[0]} distances for {pts.shape[0]} points")
        total += float(np.sum(np.maximum(-dist, 0.0) * s))
    return total / (num_frames * num_verts)
