"""Penetration of body (or object) vertices into an object or a scene, through any SDF.

The SDF is any callable ``sdf(points[N, 3]) -> distances[N]`` in the geometry's own rest
frame, negative inside (e.g. ``dechoi_ros.objects.sdf.ObjectSDF(...).query``, or an
analytic function in tests), so this module does not depend on how the SDF is built.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics._checks import as_array

SdfFn = Callable[[np.ndarray], np.ndarray]
#: Query points per block of frames (bounds the memory of the float64 temporaries).
_POINTS_PER_CALL = 1_500_000
#: Growth (m, rest frame) of the box in the float32 cull: far above float32 round-off for
#: coordinates of a few metres, so the cull never drops a point inside the box.
_CULL_SLACK = 1e-3


def _pose(obj_rot, obj_trans, obj_scale, num_frames: int):
    rot = None if obj_rot is None else as_array(obj_rot, "obj_rot", (num_frames, 3, 3))
    trans = None if obj_trans is None else as_array(obj_trans, "obj_trans", (num_frames, 3))
    scale = None
    if obj_scale is not None:
        scale = np.broadcast_to(np.asarray(obj_scale, dtype=np.float64).reshape(-1), (num_frames,))
        if np.any(scale <= 0):
            raise DechoiError("penetration: obj_scale must be positive")
    return rot, trans, scale


def penetration_sums(body_vertices: np.ndarray, obj_rot: np.ndarray | None, obj_trans: np.ndarray | None,
                     sdf_fn: SdfFn, *, obj_scale: float | np.ndarray | None = None,
                     bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Per vertex, the sum over frames of its penetration depth in metres, (V,).

    Each world vertex ``p_tv`` (T, V, 3) is mapped to the rest frame of the geometry (whose
    world points are ``s_t R_t x + t_t``) as ``x_tv = R_t^T (p_tv - t_t) / s_t``; its depth
    is ``|min(s_t * sdf(x_tv), 0)|``. Several vertex sets (hands, whole body) then cost one
    pass: :func:`penetration` of a set is the sum of its entries over ``T * |set|``.

    ``bounds`` (optional ``(lo[3], hi[3])``, rest frame) is a box outside which ``sdf_fn`` is
    never negative (a box around the geometry; for a grid SDF, around its cells with a
    negative node). Points outside it contribute exactly 0 and are not queried, which saves
    most of the work for a body next to a small object.
    """
    verts = as_array(body_vertices, "body_vertices", (None, None, 3))
    num_frames, num_verts = verts.shape[:2]
    rot, trans, scale = _pose(obj_rot, obj_trans, obj_scale, num_frames)
    sums = np.zeros(num_verts)
    if num_frames == 0 or num_verts == 0:
        return sums
    box = None if bounds is None else _box(bounds)
    step = max(1, _POINTS_PER_CALL // num_verts)
    for start in range(0, num_frames, step):
        sl = slice(start, start + step)
        r_b = None if rot is None else rot[sl]
        t_b = None if trans is None else trans[sl]
        s_b = np.ones(len(verts[sl])) if scale is None else scale[sl]
        frame, vert, local = _candidates(verts[sl], r_b, t_b, s_b, box)
        if local.shape[0] == 0:
            continue
        dist = np.asarray(sdf_fn(local), dtype=np.float64).reshape(-1)
        if dist.shape[0] != local.shape[0]:
            raise DechoiError(f"penetration: sdf_fn returned {dist.shape[0]} distances for {local.shape[0]} points")
        depth = np.maximum(-dist, 0.0) * s_b[frame]
        sums += np.bincount(vert, weights=depth, minlength=num_verts)
    return sums


def penetrations(body_vertices: np.ndarray, obj_rot: np.ndarray | None, obj_trans: np.ndarray | None,
                 sdf_fn: SdfFn, vertex_sets: Mapping[str, np.ndarray | None], *,
                 obj_scale: float | np.ndarray | None = None,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """:func:`penetration` of several vertex sets (``None`` = all vertices) from one SDF pass."""
    verts = as_array(body_vertices, "body_vertices", (None, None, 3))
    num_frames, num_verts = verts.shape[:2]
    if num_frames == 0 or num_verts == 0:
        return {name: float("nan") for name in vertex_sets}
    sums = penetration_sums(verts, obj_rot, obj_trans, sdf_fn, obj_scale=obj_scale, bounds=bounds)
    return means_of_sums(sums, num_frames, vertex_sets)


def means_of_sums(sums: np.ndarray, num_frames: int, vertex_sets: Mapping[str, np.ndarray | None]) -> dict[str, float]:
    """Mean depth per frame and vertex of each vertex set from per-vertex depth sums (V,)."""
    num_verts = len(sums)
    if num_frames == 0 or num_verts == 0:
        return {name: float("nan") for name in vertex_sets}
    out = {}
    for name, index in vertex_sets.items():
        idx = None if index is None else np.asarray(index, dtype=np.int64)
        if idx is not None and idx.size == 0:
            out[name] = float("nan")
            continue
        total = sums.sum() if idx is None else sums[idx].sum()
        out[name] = float(total) / (num_frames * (num_verts if idx is None else idx.size))
    return out


def penetration(body_vertices: np.ndarray, obj_rot: np.ndarray | None, obj_trans: np.ndarray | None,
                sdf_fn: SdfFn, vertex_index: np.ndarray | None = None, *,
                obj_scale: float | np.ndarray | None = None,
                bounds: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """Mean penetration depth (m) of vertices into the geometry described by ``sdf_fn``.

    With world vertices ``p_tv`` (T, V, 3) and the geometry's pose per frame (its world
    points are ``s_t R_t x + t_t``), each vertex is mapped to the rest frame as
    ``x_tv = R_t^T (p_tv - t_t) / s_t`` and::

        P = mean_{t, v in vertex_index} |min(s_t * sdf(x_tv), 0)|

    (the distance is scaled back to world metres by ``s_t``). The rest-frame mapping is the
    inverse pose, ``R_t^T (p - t_t)``. The penetration CHOIS reports
    (``compute_hand_penetration_metric`` of its trainer) maps ``R_t (p - c_t)`` instead, the
    forward rotation, which is a bug: it is right only for an unrotated (or 180-degree-symmetric)
    object, and for a rotated one it queries the SDF at the wrong points. CHOIS' ``compute_collision``
    in ``evaluation_metrics.py`` (the inverse mapping, but only depths over 4 cm, averaged over the
    frames that have them) is not the metric CHOIS reports and is never called, so it is not the
    reference to compare with. Ours is the mean depth over all frames and vertices. P_hand uses
    the hand vertex indices, P_body all vertices (``vertex_index=None``). For a scene SDF
    (P_o->s, P_h->s) pass ``obj_rot=None, obj_trans=None`` (identity pose). ``bounds``: see
    :func:`penetration_sums` (a box outside which the SDF is non-negative, to skip far points).
    """
    verts = as_array(body_vertices, "body_vertices", (None, None, 3))
    if vertex_index is not None:
        verts = verts[:, np.asarray(vertex_index, dtype=np.int64)]
    if verts.shape[0] == 0 or verts.shape[1] == 0:
        return float("nan")
    sums = penetration_sums(verts, obj_rot, obj_trans, sdf_fn, obj_scale=obj_scale, bounds=bounds)
    return float(sums.sum()) / (verts.shape[0] * verts.shape[1])


def _box(bounds: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The box (lo, hi) in the rest frame (sides may be infinite)."""
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bounds)
    if np.any(hi < lo) or np.isnan(lo).any() or np.isnan(hi).any():
        raise DechoiError(f"penetration: bounds lo {lo} exceeds hi {hi}")
    return lo, hi


def _candidates(points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None, scale: np.ndarray,
                box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame and vertex index and rest-frame coordinates (K, 3) of the points that may be inside.

    Without a box, every point. With one, a conservative float32 test (one fused batched
    matmul in torch on all points, the box grown by :data:`_CULL_SLACK`) keeps a superset
    of the points inside; only those are mapped to the rest frame in float64, exactly as
    without a box. A kept point outside the box reads a non-negative distance, so the
    result is the same as testing every point.
    """
    num_frames, num_verts = points.shape[:2]
    if box is None:
        local = _to_rest(points, rot, trans, scale).reshape(-1, 3)
        frame, vert = np.divmod(np.arange(local.shape[0]), num_verts)
        return frame, vert, local
    frame, vert = _cull(points, rot, trans, scale, *box)
    return frame, vert, _rest_of(frame, points[frame, vert], rot, trans, scale)


def _rest_of(frame: np.ndarray, points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None,
             scale: np.ndarray) -> np.ndarray:
    """Rest-frame coordinates (K, 3) of world points (K, 3) of the (sorted) frames ``frame``,
    one frame at a time with the same arithmetic as :func:`_to_rest`."""
    local = np.empty((len(frame), 3))
    cuts = np.searchsorted(frame, np.arange(len(scale) + 1))
    for f in np.flatnonzero(np.diff(cuts)):
        a, b = cuts[f], cuts[f + 1]
        local[a:b] = _to_rest(points[None, a:b], None if rot is None else rot[f:f + 1],
                              None if trans is None else trans[f:f + 1], scale[f:f + 1])[0]
    return local


def _cull(points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None, scale: np.ndarray,
          lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frame, vertex) of the points whose float32 rest-frame coordinates lie in the grown box."""
    import torch

    num_frames = points.shape[0]
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(finite, (np.where(finite, lo, 0) + np.where(finite, hi, 0)) / 2.0, 0.0)
    half = np.where(finite, (hi - lo) / 2.0, np.inf) + _CULL_SLACK
    r = np.broadcast_to(np.eye(3), (num_frames, 3, 3)) if rot is None else rot
    t = np.zeros((num_frames, 3)) if trans is None else trans
    # |local - mid| with local - mid = p @ (R / s) - (t @ R / s + mid), one batched matmul
    mat = r / scale[:, None, None]
    off = np.einsum("fi,fij->fj", t, mat) + mid
    pts = torch.from_numpy(np.ascontiguousarray(points)).to(torch.float32)
    local = torch.bmm(pts, torch.from_numpy(mat).float())
    local.sub_(torch.from_numpy(off[:, None, :]).float()).abs_()
    inside = (local <= torch.from_numpy(half).float()).all(dim=-1)
    frame, vert = np.nonzero(inside.numpy())
    return frame, vert


def _to_rest(points: np.ndarray, rot: np.ndarray | None, trans: np.ndarray | None,
             scale: np.ndarray) -> np.ndarray:
    """Map world points (b, V, 3) into the rest frame: ``R^T (p - t) / s``."""
    local = points if trans is None else points - trans[:, None, :]
    if rot is not None:
        local = np.matmul(local, rot)  # row vectors: p^T R = (R^T p)^T
    return local / scale[:, None, None]
