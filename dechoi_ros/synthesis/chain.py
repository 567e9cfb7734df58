"""Long sequences: windows synthesized one after another, each from the previous one's state, then joined.

Window ``i + 1`` starts from frame ``T - 1 - overlap`` of window ``i`` (see
:func:`~dechoi_ros.synthesis.request.continue_request`), so the two share
``overlap + 1`` frames. :func:`concatenate` cross-fades those frames from the
old window to the new one: positions linearly, rotations (SMPL-X joints and
the object) by slerp. With ``overlap = 0`` the windows are simply joined at
the shared frame.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from dechoi_ros.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, slerp_matrices
from dechoi_ros.errors import DechoiError
from dechoi_ros.synthesis.interaction import Interaction

_LINEAR = ("trans", "joints", "obj_trans", "tg_object_path", "tg_root_path")


def _blend_axis_angle(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Slerp of axis-angle arrays (K, J*3) with per-frame weights (K,)."""
    ra = axis_angle_to_matrix(a.reshape(len(a), -1, 3))
    rb = axis_angle_to_matrix(b.reshape(len(b), -1, 3))
    out = slerp_matrices(ra, rb, np.broadcast_to(w[:, None], ra.shape[:2]).copy())
    return np.asarray(matrix_to_axis_angle(out)).reshape(a.shape)


def concatenate(items: Sequence[Interaction], overlap: int = 0) -> Interaction:
    """One Interaction from consecutive windows sharing ``overlap + 1`` frames (see the module docstring)."""
    items = list(items)
    if not items:
        raise DechoiError("concatenate: no windows")
    if overlap < 0 or any(overlap + 1 > it.num_frames for it in items):
        raise DechoiError(f"concatenate: overlap {overlap} does not fit windows of {items[0].num_frames} frames")
    out = items[0]
    for nxt in items[1:]:
        k = overlap + 1
        w = np.linspace(0.0, 1.0, k) if k > 1 else np.ones(1)
        fields: dict[str, Any] = {}
        for key in _LINEAR:
            a, b = getattr(out, key), getattr(nxt, key)
            if a is None or b is None:
                fields[key] = None
                continue
            shape = (k,) + (1,) * (a.ndim - 1)
            mixed = a[-k:] * (1 - w.reshape(shape)) + b[:k] * w.reshape(shape)
            fields[key] = np.concatenate([a[:-k], mixed, b[k:]])
        for key in ("root_orient", "pose_body"):
            a, b = getattr(out, key), getattr(nxt, key)
            fields[key] = np.concatenate([a[:-k], _blend_axis_angle(a[-k:], b[:k], w), b[k:]])
        ra, rb = out.obj_rot, nxt.obj_rot
        fields["obj_rot"] = np.concatenate([ra[:-k], np.asarray(slerp_matrices(ra[-k:], rb[:k], w)), rb[k:]])
        windows = out.metadata.get("windows", [out.metadata]) + [nxt.metadata]
        out = replace(out, **fields, instruction=out.instruction if out.instruction == nxt.instruction
                      else f"{out.instruction} {nxt.instruction}",
                      metadata={"windows": windows, "overlap": overlap})
    return out


def synthesize_sequence(request, goals: Sequence[Sequence[float]], overlap: int = 0, pipeline=None,
                        instructions: Sequence[str] | None = None, body_model=None,
                        progress: bool = False) -> Interaction:
    """Chain one window per goal (object-centroid sub-goals, e.g. a plan's way-points) into one sequence.

    ``request`` gives the first window (its own goal is replaced by ``goals[0]``); every next window
    starts ``overlap`` frames before the end of the previous one, with the same seed offset by its index.
    Every window plants its feet on one ground (:meth:`SynthesisRequest.on_ground`).
    """
    from dechoi_ros.synthesis.api import load_pipeline, synthesize
    from dechoi_ros.synthesis.request import continue_request

    if not goals:
        raise DechoiError("synthesize_sequence: no goals")
    pipeline = pipeline if pipeline is not None else load_pipeline()
    texts = list(instructions) if instructions is not None else [request.instruction] * len(goals)
    if len(texts) != len(goals):
        raise DechoiError(f"synthesize_sequence: {len(texts)} instructions for {len(goals)} goals")
    first = replace(request, goal=goals[0], instruction=texts[0], num_samples=1).on_ground()  # one floor for all
    windows = [synthesize(first, pipeline=pipeline, body_model=body_model, progress=progress)]
    for i, goal in enumerate(goals[1:], start=1):
        nxt = continue_request(windows[-1], goal, frame=-(overlap + 1), instruction=texts[i],
                               seed=request.seed + i)
        windows.append(synthesize(nxt, pipeline=pipeline, body_model=body_model, progress=progress))
    return concatenate(windows, overlap)
