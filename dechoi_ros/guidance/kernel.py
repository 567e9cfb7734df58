"""One guidance iteration (loss and gradient) as a compiled CPU kernel (numba), for the shipped terms.

Why: :mod:`dechoi_ros.guidance.closed_form` already has no autograd graph, but it is still about a hundred torch
operations an iteration on (B, 120, 24, 3) tensors, and at batch 1 each costs its dispatch (10-60 us) far more than
its arithmetic: 2.5 ms an iteration, 53 ms of a guided request's 73 ms of extra time on an idle core (issue 21,
docs/results/speed.md). Here the same sums run as plain loops over frames and joints, in float64, in one call.

The maths is :mod:`~dechoi_ros.guidance.closed_form`'s, frame by frame: Gram-Schmidt of the 6D channels, FK along
the parents, the contact, impact (onset), consistency and floor terms, then the chain rule back (children before
parents, then Gram-Schmidt). ``test/test_guidance_equivalence.py`` holds it to autograd term by term. The torch
closed form stays for tensors off the CPU; :func:`supported` says when this kernel applies.
"""
from __future__ import annotations

import numpy as np
import torch
from numba import njit

from dechoi_ros.body.skeleton import HAND_JOINTS, PARENTS
from dechoi_ros.data.layout import JOINT_POS, JOINT_ROT6D
from dechoi_ros.guidance.terms import ANKLES, EFFECTORS, TOES

_PARENTS = np.asarray(PARENTS, np.int64)
_HANDS = np.asarray(HAND_JOINTS, np.int64)
_EFFECTORS = EFFECTORS.numpy().astype(np.int64)
_FEET = np.asarray(TOES + ANKLES, np.int64)          # toes first, then ankles (the floor term's order)
_POS0, _ROT0 = JOINT_POS.start, JOINT_ROT6D.start


def supported(metric: torch.Tensor) -> bool:
    """Whether the kernel can take this window batch (CPU, float32 or float64)."""
    return metric.device.type == "cpu" and metric.dtype in (torch.float32, torch.float64)


@njit(cache=True, fastmath=False)
def _nearest(q0: float, q1: float, q2: float, points: np.ndarray, points_sq: np.ndarray) -> int:
    """Index of the object point nearest to q (the |p|^2 - 2 p.q form of the torch search, same argmin)."""
    best, arg = np.inf, 0
    for n in range(points.shape[0]):
        s = points_sq[n] - 2.0 * (points[n, 0] * q0 + points[n, 1] * q1 + points[n, 2] * q2)
        if s < best:
            best, arg = s, n
    return arg


@njit(cache=True, fastmath=False)
def _window(metric, offsets, rel, centroid, points, points_sq, nearest, search, o_index, o_valid, o_rel, o_centroid,
            w, parents, hands, effectors, feet, grad, parts):
    """Loss terms (added to ``parts``: contact, onset, consistency, floor) and dL/dmetric (written to ``grad``) of
    one window; ``nearest`` (T, 4, 3) is filled when ``search``, else read."""
    t_len = metric.shape[0]
    nj, nr = parents.shape[0], 22
    contact, gate_w, soft, target, onset_w, reach, pref, consist, floor_w, toe_min, ankle_min = (
        w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10])
    x = np.empty((t_len, nr, 3))
    y = np.empty((t_len, nr, 3))
    z = np.empty((t_len, nr, 3))
    bvec = np.empty((t_len, nr, 3))
    na = np.empty((t_len, nr))
    ny = np.empty((t_len, nr))
    fk = np.empty((t_len, nj, 3))
    g_fk = np.zeros((t_len, nj, 3))
    g_j = np.zeros((t_len, nj, 3))
    for t in range(t_len):
        for j in range(nr):
            c0 = _ROT0 + 6 * j
            a0, a1, a2 = metric[t, c0], metric[t, c0 + 1], metric[t, c0 + 2]
            b0, b1, b2 = metric[t, c0 + 3], metric[t, c0 + 4], metric[t, c0 + 5]
            n = max(np.sqrt(a0 * a0 + a1 * a1 + a2 * a2), 1e-8)
            x0, x1, x2 = a0 / n, a1 / n, a2 / n
            d = x0 * b0 + x1 * b1 + x2 * b2
            r0, r1, r2 = b0 - d * x0, b1 - d * x1, b2 - d * x2
            m = max(np.sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-8)
            y0, y1, y2 = r0 / m, r1 / m, r2 / m
            x[t, j, 0], x[t, j, 1], x[t, j, 2] = x0, x1, x2
            y[t, j, 0], y[t, j, 1], y[t, j, 2] = y0, y1, y2
            z[t, j, 0], z[t, j, 1], z[t, j, 2] = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
            bvec[t, j, 0], bvec[t, j, 1], bvec[t, j, 2] = b0, b1, b2
            na[t, j], ny[t, j] = n, m
        for k in range(3):
            fk[t, 0, k] = metric[t, _POS0 + k]
        for i in range(1, nj):
            p = parents[i]
            for k in range(3):
                fk[t, i, k] = (fk[t, p, k] + x[t, p, k] * offsets[i, 0] + y[t, p, k] * offsets[i, 1]
                               + z[t, p, k] * offsets[i, 2])
        # contact: the FK hands, then the channel hands, each onto its nearest object point
        if contact > 0:
            for q in range(4):
                h = hands[q % 2]
                p0 = fk[t, h, 0] if q < 2 else metric[t, _POS0 + 3 * h]
                p1 = fk[t, h, 1] if q < 2 else metric[t, _POS0 + 3 * h + 1]
                p2 = fk[t, h, 2] if q < 2 else metric[t, _POS0 + 3 * h + 2]
                e0, e1, e2 = p0 - centroid[t, 0], p1 - centroid[t, 1], p2 - centroid[t, 2]
                l0 = rel[t, 0, 0] * e0 + rel[t, 1, 0] * e1 + rel[t, 2, 0] * e2      # R^T (p - c)
                l1 = rel[t, 0, 1] * e0 + rel[t, 1, 1] * e1 + rel[t, 2, 1] * e2
                l2 = rel[t, 0, 2] * e0 + rel[t, 1, 2] * e1 + rel[t, 2, 2] * e2
                if search:
                    n_i = _nearest(l0, l1, l2, points, points_sq)
                    nearest[t, q, 0], nearest[t, q, 1], nearest[t, q, 2] = (points[n_i, 0], points[n_i, 1],
                                                                            points[n_i, 2])
                d0, d1, d2 = l0 - nearest[t, q, 0], l1 - nearest[t, q, 1], l2 - nearest[t, q, 2]
                dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                gate = 1.0 / (1.0 + np.exp(-(gate_w - dist) / soft))
                over = max(dist - target, 0.0)
                parts[0] += contact * gate * over * over
                coef = 2.0 * contact * gate * over / max(dist, 1e-12)
                g0, g1, g2 = coef * d0, coef * d1, coef * d2
                gp0 = rel[t, 0, 0] * g0 + rel[t, 0, 1] * g1 + rel[t, 0, 2] * g2      # R g
                gp1 = rel[t, 1, 0] * g0 + rel[t, 1, 1] * g1 + rel[t, 1, 2] * g2
                gp2 = rel[t, 2, 0] * g0 + rel[t, 2, 1] * g1 + rel[t, 2, 2] * g2
                dst = g_fk if q < 2 else g_j
                dst[t, h, 0] += gp0
                dst[t, h, 1] += gp1
                dst[t, h, 2] += gp2
        if consist > 0:
            for i in range(nj):
                for k in range(3):
                    r = fk[t, i, k] - metric[t, _POS0 + 3 * i + k]
                    parts[2] += consist * r * r
                    g_fk[t, i, k] += 2.0 * consist * r
                    g_j[t, i, k] -= 2.0 * consist * r
        if floor_w > 0:
            for f in range(feet.shape[0]):
                lowest = toe_min if f < 2 else ankle_min
                i = feet[f]
                below = max(lowest - fk[t, i, 2], 0.0)
                parts[3] += floor_w * below * below
                g_fk[t, i, 2] -= 2.0 * floor_w * below
                below = max(lowest - metric[t, _POS0 + 3 * i + 2], 0.0)
                parts[3] += floor_w * below * below
                g_j[t, i, 2] -= 2.0 * floor_w * below
    # impact: at each selected frame the nearest effector (hands preferred) onto the object
    if onset_w > 0:
        n_eff = effectors.shape[0]
        for kk in range(o_index.shape[0]):
            t = o_index[kk]
            best_rank, pick = np.inf, 0
            loc = np.empty((n_eff, 3))
            near = np.empty((n_eff, 3))
            dists = np.empty(n_eff)
            for e in range(n_eff):
                i = effectors[e]
                e0 = fk[t, i, 0] - o_centroid[kk, 0]
                e1 = fk[t, i, 1] - o_centroid[kk, 1]
                e2 = fk[t, i, 2] - o_centroid[kk, 2]
                l0 = o_rel[kk, 0, 0] * e0 + o_rel[kk, 1, 0] * e1 + o_rel[kk, 2, 0] * e2
                l1 = o_rel[kk, 0, 1] * e0 + o_rel[kk, 1, 1] * e1 + o_rel[kk, 2, 1] * e2
                l2 = o_rel[kk, 0, 2] * e0 + o_rel[kk, 1, 2] * e1 + o_rel[kk, 2, 2] * e2
                n_i = _nearest(l0, l1, l2, points, points_sq)
                loc[e, 0], loc[e, 1], loc[e, 2] = l0, l1, l2
                near[e, 0], near[e, 1], near[e, 2] = points[n_i, 0], points[n_i, 1], points[n_i, 2]
                d0, d1, d2 = l0 - near[e, 0], l1 - near[e, 1], l2 - near[e, 2]
                dists[e] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                rank = dists[e] - (pref if e < 2 else 0.0)
                if rank < best_rank:
                    best_rank, pick = rank, e
            closest = dists[pick]
            if not o_valid[kk] or not closest < reach:
                continue
            over = max(closest - target, 0.0)
            parts[1] += onset_w * over * over
            coef = 2.0 * onset_w * over / max(closest, 1e-12)
            g0 = coef * (loc[pick, 0] - near[pick, 0])
            g1 = coef * (loc[pick, 1] - near[pick, 1])
            g2 = coef * (loc[pick, 2] - near[pick, 2])
            i = effectors[pick]
            g_fk[t, i, 0] += o_rel[kk, 0, 0] * g0 + o_rel[kk, 0, 1] * g1 + o_rel[kk, 0, 2] * g2
            g_fk[t, i, 1] += o_rel[kk, 1, 0] * g0 + o_rel[kk, 1, 1] * g1 + o_rel[kk, 1, 2] * g2
            g_fk[t, i, 2] += o_rel[kk, 2, 0] * g0 + o_rel[kk, 2, 1] * g1 + o_rel[kk, 2, 2] * g2
    # back through FK (children before parents) and Gram-Schmidt
    gx = np.zeros((nr, 3))
    gy = np.zeros((nr, 3))
    gz = np.zeros((nr, 3))
    for t in range(t_len):
        gx[:] = 0.0
        gy[:] = 0.0
        gz[:] = 0.0
        for i in range(nj - 1, 0, -1):
            p = parents[i]
            for k in range(3):
                g = g_fk[t, i, k]
                g_fk[t, p, k] += g
                gx[p, k] += offsets[i, 0] * g
                gy[p, k] += offsets[i, 1] * g
                gz[p, k] += offsets[i, 2] * g
        for k in range(3):
            grad[t, _POS0 + k] += g_fk[t, 0, k]
        for i in range(nj):
            for k in range(3):
                grad[t, _POS0 + 3 * i + k] += g_j[t, i, k]
        for j in range(nr):
            x0, x1, x2 = x[t, j, 0], x[t, j, 1], x[t, j, 2]
            y0, y1, y2 = y[t, j, 0], y[t, j, 1], y[t, j, 2]
            z0, z1, z2 = gz[j, 0], gz[j, 1], gz[j, 2]
            ax0 = gx[j, 0] + (y1 * z2 - y2 * z1)                                     # z = x cross y
            ax1 = gx[j, 1] + (y2 * z0 - y0 * z2)
            ax2 = gx[j, 2] + (y0 * z1 - y1 * z0)
            ay0 = gy[j, 0] + (z1 * x2 - z2 * x1)
            ay1 = gy[j, 1] + (z2 * x0 - z0 * x2)
            ay2 = gy[j, 2] + (z0 * x1 - z1 * x0)
            dy = y0 * ay0 + y1 * ay1 + y2 * ay2                                       # y = y_raw / |y_raw|
            r0, r1, r2 = (ay0 - y0 * dy) / ny[t, j], (ay1 - y1 * dy) / ny[t, j], (ay2 - y2 * dy) / ny[t, j]
            dr = x0 * r0 + x1 * r1 + x2 * r2                                          # y_raw = b - (x.b) x
            b0, b1, b2 = bvec[t, j, 0], bvec[t, j, 1], bvec[t, j, 2]
            xb = x0 * b0 + x1 * b1 + x2 * b2
            ax0 -= xb * r0 + dr * b0
            ax1 -= xb * r1 + dr * b1
            ax2 -= xb * r2 + dr * b2
            dx = x0 * ax0 + x1 * ax1 + x2 * ax2                                       # x = a / |a|
            c0 = _ROT0 + 6 * j
            grad[t, c0] += (ax0 - x0 * dx) / na[t, j]
            grad[t, c0 + 1] += (ax1 - x1 * dx) / na[t, j]
            grad[t, c0 + 2] += (ax2 - x2 * dx) / na[t, j]
            grad[t, c0 + 3] += r0 - x0 * dr
            grad[t, c0 + 4] += r1 - x1 * dr
            grad[t, c0 + 5] += r2 - x2 * dr


def _np(x: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float64)


def loss_and_grad(hook, metric: torch.Tensor, offsets: torch.Tensor, pose: tuple[torch.Tensor, torch.Tensor],
                  nearest: torch.Tensor | None, onset: tuple | None,
                  want_parts: bool = False) -> tuple[torch.Tensor, dict[str, float] | None, torch.Tensor | None]:
    """:func:`dechoi_ros.guidance.closed_form.loss_and_grad`, by the compiled kernel (same arguments, same result
    to float rounding)."""
    cfg = hook.config
    b, t_len, _ = metric.shape
    m, off = _np(metric), _np(offsets)
    rel, centroid = _np(pose[0]), _np(pose[1])
    points, points_sq = _np(hook.points), _np(hook._points_sq)
    search = nearest is None
    near = np.empty((b, t_len, 4, 3)) if search else _np(nearest)
    if cfg.onset_contact > 0:
        if onset is None:
            onset = hook.onset_selection(pose)
        o_index = onset[0].cpu().numpy().astype(np.int64)
        o_valid = onset[1].cpu().numpy().astype(np.bool_)
        o_rel, o_centroid = _np(onset[2]), _np(onset[3])
    else:
        o_index = np.zeros((b, 0), np.int64)
        o_valid = np.zeros((b, 0), np.bool_)
        o_rel, o_centroid = np.zeros((b, 0, 3, 3)), np.zeros((b, 0, 3))
    w = np.array([cfg.contact, cfg.contact_gate, cfg.gate_softness, cfg.contact_target, cfg.onset_contact,
                  cfg.onset_reach, cfg.onset_hand_preference, cfg.consistency, cfg.floor, cfg.toe_min_height,
                  cfg.ankle_min_height], np.float64)
    grad = np.zeros((b, t_len, metric.shape[-1]))
    parts = np.zeros((b, 4))
    for i in range(b):
        _window(m[i], off[i], rel[i], centroid[i], points[i], points_sq[i], near[i], search, o_index[i], o_valid[i],
                o_rel[i], o_centroid[i], w, _PARENTS, _HANDS, _EFFECTORS, _FEET, grad[i], parts[i])
    floats = None
    if want_parts:
        total = parts.sum(axis=0)
        floats = {}
        if cfg.contact > 0:
            floats["contact"] = float(total[0])
        if cfg.onset_contact > 0:
            floats["onset_contact"] = float(total[1])
        if cfg.consistency > 0:
            floats["consistency"] = float(total[2])
        if cfg.floor > 0:
            floats["floor"] = float(total[3])
    nearest_out = torch.from_numpy(near.astype(np.float32)) if cfg.contact > 0 else None
    return torch.from_numpy(grad).to(metric.dtype), floats, nearest_out


__all__ = ["loss_and_grad", "supported"]
