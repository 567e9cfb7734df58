"""Reconstruction guidance on the action generator's x0 estimates (DecHOI's inference guidance).

At every sampler step the AG predicts a clean window x0. The hook takes a few
gradient steps on that estimate to lower a geometric loss (hands onto the object
when they are already near it, FK body agreeing with the joint-position channels,
feet above the floor and planted feet still) and hands the corrected x0 back to the
scheduler, which moves the noisy sample towards it. Conditioned entries (start
frame, goal, object and root paths) are never changed.

>>> hook = make_guidance_hook(pipe.ag, bps)                 # (B, 1024, 3) BPS of the windows
>>> out = pipe.generate(start, goal, bps, texts, ag_x0_hook=hook)
"""
from __future__ import annotations

from typing import Any

import torch

from dechoi_ros.body.skeleton import HAND_JOINTS, NUM_JOINTS
from dechoi_ros.data.layout import JOINT_POS, JOINT_ROT6D
from dechoi_ros.errors import DechoiError
from dechoi_ros.guidance import closed_form, kernel
from dechoi_ros.guidance.config import DEFAULT_GUIDANCE, GuidanceConfig, guided_step, last_timestep
from dechoi_ros.guidance.terms import (EFFECTOR_FEET, EFFECTORS, bps_points, consistency_loss, contact_loss,
                                       fk_positions, floor_loss, frame_selection, moving_contact_loss,
                                       nearest_points, object_pose, onset_frames, onset_loss_at,
                                       rest_offsets_from_frame, sliding_loss, smooth_along_time, to_object_frame,
                                       upper_body_channels)

__all__ = ["EFFECTOR_FEET", "GuidanceHook", "guided_step", "make_guidance_hook", "make_hooks"]



class GuidanceHook:
    """``hook(x0, x_t, t) -> x0`` for :meth:`DecHOIPipeline.generate` (``ag_x0_hook``); batched over B."""

    def __init__(self, ag, points_centred: torch.Tensor, config: GuidanceConfig = DEFAULT_GUIDANCE,
                 rest_offsets: torch.Tensor | None = None) -> None:
        if not isinstance(config, GuidanceConfig):
            raise DechoiError(f"guidance config must be a GuidanceConfig, got {type(config).__name__}")
        self.ag, self.config = ag, config
        self.points = torch.as_tensor(points_centred, dtype=torch.float32)
        if self.points.ndim != 3 or self.points.shape[-1] != 3:
            raise DechoiError(f"guidance object points must be (B, N, 3), got {tuple(self.points.shape)}")
        self.rest_offsets = None if rest_offsets is None else torch.as_tensor(rest_offsets, dtype=torch.float32)
        if self.rest_offsets is not None and self.rest_offsets.shape != (len(self.points), NUM_JOINTS, 3):
            raise DechoiError(f"guidance rest_offsets must be ({len(self.points)}, {NUM_JOINTS}, 3), "
                              f"got {tuple(self.rest_offsets.shape)}")
        #: the object points' squared norms, for every nearest-point search of the hook's life
        self._points_sq = self.points.square().sum(-1)
        #: loss terms (metres^2, summed) before the first gradient step of each call, for diagnostics
        self.history: list[dict[str, float]] = []
        #: True: every gradient by autograd (the reference the closed form is tested against); False: the closed
        #: form (:mod:`dechoi_ros.guidance.closed_form`) wherever it covers the config's terms
        self.use_autograd = False
        #: the sampler schedule's last timestep (:meth:`begin`), always guided; None: not told
        self.last_timestep: int | None = None
        #: (the conditioned start frame, the rest offsets derived from it): see :meth:`_fixed_inputs`
        self._fixed: tuple | None = None

    def terms(self, metric: torch.Tensor, offsets: torch.Tensor, pose: tuple[torch.Tensor, torch.Tensor],
              nearest: torch.Tensor | None = None,
              onset: tuple | None = None) -> tuple[dict[str, torch.Tensor], torch.Tensor | None]:
        """The weighted loss terms of metric features (B, T, 216) and the nearest object points used.

        ``pose`` is the (fixed) object pose; ``nearest`` the hands' nearest object points from an
        earlier iteration (None: searched now); ``onset`` the impact frames of that pose
        (:meth:`onset_selection`; None: found now). Forward kinematics and the rotations are computed
        once here and shared by every term.
        """
        cfg = self.config
        fk = fk_positions(metric, offsets)
        joints = metric[..., JOINT_POS].reshape(*metric.shape[:-1], NUM_JOINTS, 3)
        out: dict[str, torch.Tensor] = {}
        if cfg.contact > 0 or cfg.moving_contact > 0:
            hands = torch.cat([fk[..., list(HAND_JOINTS), :], joints[..., list(HAND_JOINTS), :]], dim=-2)
            local = to_object_frame(hands, *pose)
            if nearest is None:
                nearest = nearest_points(local, self.points.to(local), self._points_sq.to(local))
            if cfg.contact > 0:
                out["contact"] = cfg.contact * contact_loss(local, nearest, cfg.contact_gate, cfg.gate_softness,
                                                            cfg.contact_target)
            if cfg.moving_contact > 0:
                out["moving_contact"] = cfg.moving_contact * moving_contact_loss(
                    local, nearest, pose[1], cfg.moving_speed, cfg.contact_target)
        if cfg.onset_contact > 0:
            if onset is None:
                onset = self.onset_selection(pose)
            index, valid, rel, centroid = onset
            if index.shape[1] == 0:  # no impact in any window: the term is 0 and pulls nothing
                out["onset_contact"] = metric.new_zeros(())
            else:
                ends = fk.index_select(-2, EFFECTORS.to(fk.device))  # (B, T, E, 3)
                ends = torch.gather(ends, 1, index[..., None, None].expand(-1, -1, *ends.shape[2:]))
                local = to_object_frame(ends, rel, centroid)
                near_ends = nearest_points(local, self.points.to(local), self._points_sq.to(local))
                out["onset_contact"] = cfg.onset_contact * onset_loss_at(
                    local, near_ends, valid, cfg.contact_target, cfg.onset_reach, hands=len(HAND_JOINTS),
                    hand_preference=cfg.onset_hand_preference)
        if cfg.consistency > 0:
            out["consistency"] = cfg.consistency * consistency_loss(fk, joints)
        if cfg.floor > 0:
            out["floor"] = cfg.floor * (floor_loss(fk, cfg.toe_min_height, cfg.ankle_min_height)
                                        + floor_loss(joints, cfg.toe_min_height, cfg.ankle_min_height))
        if cfg.sliding > 0:
            out["sliding"] = cfg.sliding * (sliding_loss(fk, cfg.static_speed, cfg.static_height)
                                            + sliding_loss(joints, cfg.static_speed, cfg.static_height))
        return out, nearest

    def onset_selection(self, pose: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """``(index, valid, rotation, centroid)`` of the impact frames of a fixed object ``pose``.

        The onset term counts only in the frames around a rest-to-motion change of the object path
        (:func:`~dechoi_ros.guidance.terms.onset_frames`); the path is fixed during a refinement, so the
        frames are found once and the term (its nearest-point search included) runs on them alone.
        """
        cfg = self.config
        with torch.no_grad():
            near = onset_frames(pose[1], cfg.moving_speed, rest_frames=int(cfg.onset_rest_frames))
            index, valid = frame_selection(near)
            rel = torch.gather(pose[0], 1, index[..., None, None].expand(-1, -1, 3, 3))
            centroid = torch.gather(pose[1], 1, index[..., None].expand(-1, -1, 3))
        return index, valid, rel, centroid

    def _fixed_inputs(self, metric: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor],
                                                            tuple | None]:
        """``(rest offsets, object pose, impact frames)`` of metric x0 (B, T, 216), under no_grad.

        The rest offsets depend on the conditioned start frame alone, the same at every sampler step, so they are
        derived at the first call and kept while that frame is unchanged. The pose is not: the object's rotation
        channels are the AG's own (only its centroid path is given), so the pose and the impact frames' rotations
        are found again at every call.
        """
        frame0 = metric[:, 0]
        cached = self._fixed
        if cached is not None and cached[0].shape == frame0.shape and torch.equal(cached[0], frame0):
            offsets = cached[1]
        else:
            offsets = self.rest_offsets if self.rest_offsets is not None else rest_offsets_from_frame(frame0)
            offsets = offsets.to(metric)
            self._fixed = (frame0.clone(), offsets)
        pose = object_pose(metric)
        onset = self.onset_selection(pose) if self.config.onset_contact > 0 else None
        return offsets, pose, onset

    def refine(self, x0: torch.Tensor) -> torch.Tensor:
        """``config.iterations`` gradient steps on normalised x0 (B, T, 216); conditioned entries kept.

        The steps are taken in metric units (metres for positions), so the step size means
        the same for every channel whatever its normalisation range. The object pose, the
        hands' nearest object points and the impact frames are fixed at the first iteration
        (the steps are small, and the object path is a condition); only the loss and its
        gradient are built under autograd.
        """
        cfg, ag = self.config, self.ag
        b, t, _ = x0.shape
        if len(self.points) != b:
            raise DechoiError(f"guidance hook was built for {len(self.points)} windows, got a batch of {b}")
        with torch.no_grad():
            free = (~ag.condition_mask(t).to(x0.device)).to(x0.dtype)
            step = torch.full((x0.shape[-1],), cfg.step_size, dtype=x0.dtype, device=x0.device)
            step[JOINT_ROT6D] *= cfg.rotation_step_scale
            step = step * free
            metric = ag.denormalize(x0.detach())
            offsets, pose, onset = self._fixed_inputs(metric)
            upper = upper_body_channels() if cfg.smooth_frames > 0 else None
        nearest = None
        if closed_form.supports(cfg) and not self.use_autograd:
            # the compiled kernel on the CPU, the torch closed form elsewhere: the same sums
            fn = kernel.loss_and_grad if kernel.supported(metric) else closed_form.loss_and_grad
            with torch.no_grad():
                for k in range(cfg.iterations):
                    grad, parts, nearest = fn(self, metric, offsets, pose, nearest, onset, want_parts=k == 0)
                    if k == 0:
                        self.history.append(parts)
                    if upper is not None:
                        grad = smooth_along_time(grad, cfg.smooth_frames, upper)
                    metric = metric - step * grad
            return torch.where(free.bool(), ag.normalize(metric), x0)
        with torch.enable_grad():
            for k in range(cfg.iterations):
                metric = metric.detach().requires_grad_(True)
                parts, nearest = self.terms(metric, offsets, pose, nearest, onset)
                loss = sum(parts.values())
                if k == 0:
                    self.history.append({n: float(v.detach()) for n, v in parts.items()})
                if not torch.is_tensor(loss) or not loss.requires_grad:
                    break  # no term depends on the window: nothing to step on
                (grad,) = torch.autograd.grad(loss, metric)
                if upper is not None:  # the same direction, spread along time (no one-frame jumps)
                    grad = smooth_along_time(grad, cfg.smooth_frames, upper)
                metric = metric - step * grad
        return torch.where(free.bool(), ag.normalize(metric.detach()), x0)

    def begin(self, timesteps) -> None:
        """The sampler's schedule (called by :func:`~dechoi_ros.diffusion.sampling.sample` before its first step):
        its last step is always guided, so a sampler of few steps (ddim-2: 999, 499) is never left unguided."""
        self.last_timestep = last_timestep(timesteps)

    def __call__(self, x0: torch.Tensor, x_t: torch.Tensor | None = None,
                 t: torch.Tensor | None = None) -> torch.Tensor:
        """The guided x0; unchanged when the config is inactive or ``t`` is above ``max_timestep`` (the
        schedule's last step excepted, see :meth:`begin`)."""
        cfg = self.config
        if not cfg.active:
            return x0
        if t is not None and not guided_step(t, cfg.max_timestep, self.last_timestep):
            return x0
        return self.refine(x0)


def make_guidance_hook(ag, bps: torch.Tensor | None = None, config: GuidanceConfig | dict[str, Any] | None = None,
                       rest_offsets: torch.Tensor | None = None,
                       object_points_centred: torch.Tensor | None = None) -> GuidanceHook:
    """A guidance hook for one batch of windows.

    Args:
        ag: the :class:`~dechoi_ros.models.generators.ActionGenerator` (its normalisation and mask).
        bps: (B, 1024, 3) BPS of the windows' objects (the object points are basis + deltas), or
        object_points_centred: (B, N, 3) first-frame object points centred at the centroid instead
            (e.g. mesh surface samples), in the canonical frame.
        config: a :class:`GuidanceConfig`, a dict of its fields, or None (:data:`DEFAULT_GUIDANCE`).
        rest_offsets: (B, 24, 3) skeleton offsets; None: derived from the conditioned start frame.
    """
    if object_points_centred is None:
        if bps is None:
            raise DechoiError("make_guidance_hook needs bps or object_points_centred")
        object_points_centred = bps_points(bps)
    if config is None:
        config = DEFAULT_GUIDANCE
    elif isinstance(config, dict):
        config = GuidanceConfig.from_dict(config)
    return GuidanceHook(ag, object_points_centred, config, rest_offsets)


def make_hooks(pipe, bps: torch.Tensor, start_normalized: torch.Tensor, config: GuidanceConfig | None,
               rest_offsets: torch.Tensor | None = None, track: torch.Tensor | None = None,
               track_valid: torch.Tensor | None = None, object_points=None):
    """``(tg_x0_hook, ag_x0_hook)`` of ``config`` for one batch (None for a hook that is off).

    ``start_normalized`` (B, 216) is the conditioned first frame; the TG projection
    (``config.rest_reach`` > 0) needs its object centroid. ``track`` (B, T, 2, canonical metres) and
    ``track_valid`` (B,): the plan the windows' objects follow once lifted
    (:func:`~dechoi_ros.guidance.paths.track_projection`; part of the TG projection, and the only TG hook
    when ``config`` is None or its ``rest_reach`` is 0). ``object_points`` (B, P, 3): the objects' real
    surface points (centred, first-frame orientation) for the TG projection, else recovered from ``bps``.
    """
    if isinstance(config, dict):
        config = GuidanceConfig.from_dict(config)
    tg_hook = None
    if (config is not None and config.rest_reach > 0) or track is not None:
        from dechoi_ros.data.layout import OBJ_POS
        from dechoi_ros.guidance.paths import make_path_hook, make_track_hook

        start = pipe.denormalize(torch.as_tensor(start_normalized))[..., OBJ_POS].reshape(-1, 3)
        if config is not None and config.rest_reach > 0:
            tg_hook = make_path_hook(pipe.tg, bps, start, config.rest_reach, track, track_valid, object_points,
                                     max_timestep=config.path_max_timestep)
        else:  # no guidance: the plan is still followed (a long sequence's windows)
            tg_hook = make_track_hook(pipe.tg, bps, start, track, track_valid, object_points)
    return tg_hook, (None if config is None else make_guidance_hook(pipe.ag, bps, config, rest_offsets))
