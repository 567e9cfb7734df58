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
        local = np.matmul(local, rot)  # row vectors: p^T R = (R^T p)^T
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

    (the distance is scaled back to world metres by ``s_t``, as CHOIS does). This is the
    issue's definition; CHOIS' released ``compute_collision`` instead averages only depths
    over 4 cm in frames that have them, which hides shallow penetration. P_hand uses
    the hand vertex indices, P_body all vertices (``vertex_index=None``). For a scene SDF
    (P_o->s, P_h->s) pass ``obj_rot=None, obj_trans=None`` (identity pose).

    ``bounds`` (optional ``(lo[3], hi[3])``, rest frame) is an axis-aligned box containing
    the geometry: points outside the sphere around that box have a non-negative distance,
    contribute exactly 0 and are neither transformed nor queried, which saves most of the
    work for a body next to a small object.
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
    sphere = None if bounds is None else _bounding_sphere(bounds)
    total = 0.0
    step = max(1, _POINTS_PER_CALL // num_verts)
    for start in range(0, num_frames, step):
        sl = slice(start, start + step)
        r_b = None if rot is None else rot[sl]
        t_b = None if trans is None else trans[sl]
        s_b = None if scale is None else scale[sl]
        if sphere is None:
            pts = _to_local(verts[sl], r_b, t_b, s_b).reshape(-1, 3)
            s_pts = None if s_b is None else np.repeat(s_b, num_verts)
        else:
            pts, s_pts = _near_points(verts[sl], r_b, t_b, s_b, *sphere)
        if pts.shape[0] == 0:
            continue
        dist = np.asarray(sdf_fn(pts), dtype=np.float64).reshape(-1)
        if dist.shape[0] != pts.shape[0]:
            raise DechoiError(f"penetration: sdf_fn returned {dist.shape[0]} distances for {pts.shape[0]} points")
        depth = np.maximum(-dist, 0.0)
        total += float(depth.sum() if s_pts is None else depth @ s_pts)
    return total / (num_frames * num_verts)


def _bounding_sphere(bounds: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, float]:
    """Centre and radius (rest frame) of the sphere through the corners of a box."""
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bounds)
    if np.any(hi < lo):
        raise DechoiError(f"penetration: bounds lo {lo} exceeds hi {hi}")
    return (lo + hi) / 2.0, float(np.linalg.norm(hi - lo) / 2.0)


def _near_points(points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None,
                 scale: np.ndarray | None, centre: np.ndarray,
                 radius: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Rest-frame coordinates (K, 3) and scales of the points within the bounding sphere.

    The cull runs in the world frame (one distance per point) so that only the few
    near points are transformed; the rest lie outside the geometry (distance >= 0).
    """
    num_frames = points.shape[0]
    c_world = np.broadcast_to(centre, (num_frames, 3))
    if rot is not None:
        c_world = rot @ centre
    s = np.ones(num_frames) if scale is None else scale
    c_world = c_world * s[:, None]
    if trans is not None:
        c_world = c_world + trans
    diff = points - c_world[:, None, :]
    near = np.einsum("bvi,bvi->bv", diff, diff) <= ((s * radius) ** 2)[:, None]
    frame, vert = np.nonzero(near)
    sel = points[frame, vert]
    if trans is not None:
        sel = sel - trans[frame]
    if rot is not None:
        sel = np.einsum("ki,kij->kj", sel, rot[frame])  # R^T p for each point
    if scale is None:
        return sel, None
    return sel / scale[frame, None], scale[frame]
