"""Projection of the trajectory generator's x0 estimates: an object rests until the person can reach it.

The TG plans the object and root paths jointly, and a few centimetres of its object
path routinely drift before the person has arrived (measured: 4-6 cm on average before
the ground-truth onset, docs/results/guidance.md), which reads as a box sliding towards
the person on its own. Nothing moves an object at rest but a body touching it, so at
every sampler step the object path is held at its start until the root comes within
``rest_reach`` (horizontally) of the object's surface; after that frame the path keeps
its shape, with the offset it had drifted by fading out towards the conditioned goal.
The object's centroid is also kept no lower than where its bottom would touch the floor
(the TG otherwise sinks a box resting on the floor by a few centimetres), and an object that
starts and ends at one height is kept no higher than that while the root is out of reach of
it (a kicked box slid 4-5 cm above the floor).

``rest_reach`` = 0.55 m covers 99.5 % of the training windows: their root is that close to
the object's nearest surface point at the frame the object starts to move (median 0.34 m,
max 0.60 m, 2,294 stride windows).

Following a plan (issue 23). A window of a long sequence may carry a *track*: the plan's xy at
every frame (:func:`track_projection`). From the frame the object is first lifted
(``LIFT_HEIGHT`` above where it rests), the object path's xy is pulled onto the track at equal
times, fading in over ``TRACK_RAMP`` frames (at once when it is already lifted at frame 0), and the
root path moves by the same offset, so the person keeps carrying it as the TG planned. The track is
first bent so that it meets the conditioned start and goal exactly (the start offset fading out over
``TRACK_CATCH_UP`` frames, the goal's linearly over the window), so the projection never fights the
conditions; heights are left as the TG made them.
Without this the windows' own paths strayed from the executed plan by 0.37 m median (0.95 m p95) in a
replayed scenario, cutting corners through an obstacle's margin.
"""
from __future__ import annotations

import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.guidance.config import guided_step, last_timestep

#: m: a goal this close to the start height means the object ends where it rests (put back down)
LEVEL_TOLERANCE = 0.02
#: m: the object counts as lifted once its centroid is this far above where it rests (a track starts there)
LIFT_HEIGHT = 0.05
#: frames over which the pull onto a track fades in after the lift (0.5 s)
TRACK_RAMP = 15
#: frames over which a window that starts off its track (a re-plan) catches up with it (1 s)
TRACK_CATCH_UP = 30


def _nearest_distance(query: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(B, T): the distance from each query point (B, T, 2) to the nearest of ``points`` (B, N, 2), by differences
    (not the |a|^2 + |b|^2 - 2ab form, whose rounding could move a point across the reach threshold)."""
    return torch.cdist(query, points, compute_mode="donot_use_mm_for_euclid_dist").amin(dim=-1)


def track_projection(obj: torch.Tensor, root: torch.Tensor, track: torch.Tensor, valid: torch.Tensor,
                     rest_z: torch.Tensor, ramp: int = TRACK_RAMP) -> tuple[torch.Tensor, torch.Tensor]:
    """Object and root paths (B, T, 3, metres) with the object's xy pulled onto ``track`` (B, T, 2) once lifted.

    ``valid`` (B,) bool: which windows have a track; ``rest_z`` (B,) the centroid height of the object
    resting on the floor. Frame 0 and T-1 (the conditions) come back unchanged: the track is corrected to
    start at ``obj[:, 0]`` (the offset fading out over ``TRACK_CATCH_UP`` frames: a window that starts off
    its plan, after a re-plan, catches up within a second) and to end at ``obj[:, -1]`` (linearly over the
    window). The root moves by the object's offset at every frame (the carry relation is kept).
    """
    b, t, _ = obj.shape
    lifted = torch.cummax((obj[..., 2] > rest_z[:, None] + LIFT_HEIGHT).to(torch.int64), dim=1).values.bool()
    first = lifted.to(torch.float32).argmax(dim=1)  # (B,) first lifted frame (0 when never: w stays 0 then)
    frames = torch.arange(t, device=obj.device, dtype=obj.dtype)[None].expand(b, t)
    u = ((frames - first[:, None].to(obj.dtype)) / max(int(ramp), 1)).clamp(0.0, 1.0)
    w = u * u * (3.0 - 2.0 * u)  # smoothstep
    w = torch.where(first[:, None] == 0, torch.ones_like(w), w)  # already lifted at the start: follow at once
    w = torch.where(lifted & valid.to(torch.bool)[:, None], w, torch.zeros_like(w))
    s = (frames / max(t - 1, 1))[..., None]  # (B, T, 1)
    c = (1.0 - frames / max(min(TRACK_CATCH_UP, t - 1), 1)).clamp(0.0, 1.0)[..., None]
    c = c * c * (3.0 - 2.0 * c)  # 1 at the start, 0 from TRACK_CATCH_UP on, smoothly
    trk = track.to(obj)
    target = trk + c * (obj[:, :1, :2] - trk[:, :1]) + s * (obj[:, -1:, :2] - trk[:, -1:])
    delta = w[..., None] * (target - obj[..., :2])
    zero = torch.zeros_like(delta[..., :1])
    shift = torch.cat([delta, zero], dim=-1)
    return obj + shift, root + shift


def follow_track(x0: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, track: torch.Tensor, valid: torch.Tensor,
                 rest_z: torch.Tensor) -> torch.Tensor:
    """Normalised TG x0 (B, T, 6) with only the track pulled in (:func:`track_projection`); ``lo`` / ``hi`` the
    TG's normalisation of those channels. A window of another length than the track is left as it is."""
    lo, hi = lo.to(x0), hi.to(x0)
    metric = (x0 + 1.0) * 0.5 * (hi - lo) + lo
    if track.shape[1] != metric.shape[1]:
        return x0
    obj, root = track_projection(metric[..., :3], metric[..., 3:], track, valid, rest_z.to(x0))
    return (torch.cat([obj, root], dim=-1) - lo) / (hi - lo) * 2.0 - 1.0


class RestUntilReachedHook:
    """``hook(x0, x_t, t) -> x0`` for the TG (``TrajectoryGenerator.sample(x0_hook=...)``), batched over B."""

    def __init__(self, tg, points_centred: torch.Tensor, start_centroid: torch.Tensor, reach: float,
                 track: torch.Tensor | None = None, track_valid: torch.Tensor | None = None,
                 max_timestep: int = 1000) -> None:
        self.max_timestep = int(max_timestep)
        self.last_timestep: int | None = None  # the sampler schedule's last timestep (begin), always projected
        if reach <= 0:
            raise DechoiError(f"rest_reach must be > 0 to project paths, got {reach!r}")
        self.tg = tg
        self.points = torch.as_tensor(points_centred, dtype=torch.float32)  # (B, N, 3), canonical frame
        self.start = torch.as_tensor(start_centroid, dtype=torch.float32)    # (B, 3) metres
        if self.points.ndim != 3 or self.start.shape != (len(self.points), 3):
            raise DechoiError(f"path hook: points (B, N, 3) and start (B, 3) expected, got "
                              f"{tuple(self.points.shape)} and {tuple(self.start.shape)}")
        self.reach = float(reach)
        self.track = None if track is None else torch.as_tensor(track, dtype=torch.float32)  # (B, T, 2) canonical
        if self.track is not None:
            if self.track.ndim != 3 or self.track.shape[0] != len(self.points) or self.track.shape[2] != 2:
                raise DechoiError(f"path hook: track (B={len(self.points)}, T, 2) expected, got "
                                  f"{tuple(self.track.shape)}")
            self.track_valid = (torch.ones(len(self.points), dtype=torch.bool) if track_valid is None
                                else torch.as_tensor(track_valid, dtype=torch.bool).reshape(-1))
        idx = tg.channel_index
        self.lo, self.hi = tg.feat_lo[idx], tg.feat_hi[idx]

    def project(self, paths: torch.Tensor) -> torch.Tensor:
        """Metric paths (B, T, 6: object centroid, root) -> the same with the object at rest until reached."""
        obj, root = paths[..., :3], paths[..., 3:]
        surface = self.start[:, None, :2] + self.points[..., :2].to(paths)  # (B, N, 2)
        gap = _nearest_distance(root[..., :2], surface)  # (B, T) root to the nearest surface point
        reached = torch.cummax((gap < self.reach).to(torch.int64), dim=1).values.bool()
        reached[:, -1] = True  # the goal frame is the goal whatever the root does
        b, t = reached.shape
        first = reached.to(torch.float32).argmax(dim=1)  # (B,) first frame in reach
        frames = torch.arange(t, device=paths.device)[None].expand(b, t)
        drift = obj[torch.arange(b), first] - self.start.to(paths)  # (B, 3) offset at the first reached frame
        span = (t - 1 - first).clamp(min=1).to(paths.dtype)
        fade = ((t - 1 - frames).to(paths.dtype) / span[:, None]).clamp(0.0, 1.0)  # 1 at `first`, 0 at the end
        held = torch.where(reached[..., None], obj - fade[..., None] * drift[:, None], self.start[:, None].to(paths))
        # never below the floor: the centroid at least as high as with the object's bottom on it
        start_z = self.start[:, 2].to(paths)
        lowest = (-self.points[..., 2].amin(dim=1)).to(paths)  # (B,) centroid height of an object on the floor
        z = torch.maximum(held[..., 2], torch.minimum(lowest, start_z)[:, None])
        # and an object nobody can hold does not float: when it starts and ends at one height (pushed,
        # kicked, pulled, carried and put back down), it stays no higher than that while out of reach
        # root to the surface now: the root relative to the held centroid against the centred points (one fused
        # distance kernel; the (B, T, N, 2) surface positions cost 4x as much to build)
        unheld = _nearest_distance(root[..., :2] - held[..., :2], self.points[..., :2].to(paths)) >= self.reach
        level = (held[:, -1, 2] - start_z).abs() < LEVEL_TOLERANCE  # (B,)
        z = torch.where(unheld & level[:, None], torch.minimum(z, start_z[:, None]), z)
        obj = torch.cat([held[..., :2], z[..., None]], dim=-1)
        if self.track is not None and self.track.shape[1] == obj.shape[1]:
            obj, root = track_projection(obj, root, self.track, self.track_valid, torch.minimum(lowest, start_z))
        return torch.cat([obj, root], dim=-1)

    def begin(self, timesteps) -> None:
        """The sampler's schedule (see :meth:`GuidanceHook.begin`): its last step is always projected, so the
        delivered paths are, whatever the sampler."""
        self.last_timestep = last_timestep(timesteps)

    def __call__(self, x0: torch.Tensor, x_t: torch.Tensor | None = None,
                 t: torch.Tensor | None = None) -> torch.Tensor:
        if t is not None and not guided_step(t, self.max_timestep, self.last_timestep):
            if self.track is None:
                return x0
            rest_z = torch.minimum(-self.points[..., 2].amin(dim=1), self.start[:, 2])
            return follow_track(x0, self.lo, self.hi, self.track, self.track_valid, rest_z)  # a plan, every step
        lo, hi = self.lo.to(x0), self.hi.to(x0)
        metric = (x0 + 1.0) * 0.5 * (hi - lo) + lo
        out = self.project(metric)
        return (out - lo) / (hi - lo) * 2.0 - 1.0


class FollowTrackHook:
    """``hook(x0, x_t, t) -> x0`` for the TG that only pulls objects onto their tracks once lifted
    (:func:`track_projection`): a long sequence's windows follow their plan with the guidance off too."""

    def __init__(self, tg, points_centred: torch.Tensor, start_centroid: torch.Tensor, track: torch.Tensor,
                 track_valid: torch.Tensor | None = None) -> None:
        points = torch.as_tensor(points_centred, dtype=torch.float32)
        start = torch.as_tensor(start_centroid, dtype=torch.float32)
        self.track = torch.as_tensor(track, dtype=torch.float32)
        if self.track.ndim != 3 or self.track.shape[0] != len(points) or self.track.shape[2] != 2:
            raise DechoiError(f"track hook: track (B={len(points)}, T, 2) expected, got {tuple(self.track.shape)}")
        self.valid = (torch.ones(len(points), dtype=torch.bool) if track_valid is None
                      else torch.as_tensor(track_valid, dtype=torch.bool).reshape(-1))
        self.rest_z = torch.minimum(-points[..., 2].amin(dim=1), start[:, 2])  # (B,) centroid height on the floor
        idx = tg.channel_index
        self.lo, self.hi = tg.feat_lo[idx], tg.feat_hi[idx]

    def __call__(self, x0: torch.Tensor, x_t: torch.Tensor | None = None,
                 t: torch.Tensor | None = None) -> torch.Tensor:
        return follow_track(x0, self.lo, self.hi, self.track, self.valid, self.rest_z)


def surface_points(bps: torch.Tensor, object_points=None) -> torch.Tensor:
    """(B, N, 3) object surface points, centred, in the first frame's orientation: the real ones when given.

    The points recovered from the BPS features (:func:`~dechoi_ros.guidance.terms.bps_points`) are the surface
    points nearest to a ball of basis points, so a tall object's bottom can be missed: with them the rest height
    of a floor lamp came out up to 35 cm too low (Table 2, issue 23). ``object_points`` (B, P, 3) are
    ``window_sample(...)["object_points"]``.
    """
    if object_points is not None:
        return torch.as_tensor(object_points, dtype=torch.float32)
    from dechoi_ros.guidance.terms import bps_points

    return bps_points(bps)


def make_track_hook(tg, bps: torch.Tensor, start_centroid_metres: torch.Tensor, track: torch.Tensor,
                    track_valid: torch.Tensor | None = None, object_points=None) -> FollowTrackHook:
    """The track-only TG projection for one batch (:class:`FollowTrackHook`)."""
    return FollowTrackHook(tg, surface_points(bps, object_points), start_centroid_metres, track, track_valid)


def make_path_hook(tg, bps: torch.Tensor, start_centroid_metres: torch.Tensor, reach: float,
                   track: torch.Tensor | None = None, track_valid: torch.Tensor | None = None,
                   object_points=None, max_timestep: int = 1000) -> RestUntilReachedHook:
    """The TG projection for one batch: ``bps`` (B, 1024, 3) of the objects, their start centroids (B, 3);
    ``track`` (B, T, 2, canonical xy) with ``track_valid`` (B,) for the windows that follow a plan;
    ``object_points`` (B, P, 3) the real surface points, when known (:func:`surface_points`)."""
    return RestUntilReachedHook(tg, surface_points(bps, object_points), start_centroid_metres, reach, track,
                                track_valid, max_timestep)
