"""Settings of the AG reconstruction guidance, validated once so a bad value fails with one line."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from dechoi_ros.errors import DechoiError

#: At most this many gradient steps per sampler step (each costs one AG-sized backward pass; more would
#: make a request run for hours).
MAX_ITERATIONS = 100
#: The widest temporal smoothing of a guidance step (frames of sigma): a quarter of a window.
MAX_SMOOTH_FRAMES = 30


@dataclass(frozen=True)
class GuidanceConfig:
    """Weights and schedule of the guidance applied to every AG x0 estimate, and the TG projection.

    Distances are metres in the window's canonical frame (floor z = 0). The AG loss is
    ``contact * L_contact + moving_contact * L_moving + onset_contact * L_onset + consistency * L_fk
    + floor * L_floor + sliding * L_slide`` (each a sum of squared metres, see
    :mod:`dechoi_ros.guidance.terms`); ``iterations`` plain gradient steps of size ``step_size``
    act on the normalised x0 at every sampler step whose timestep is at most ``max_timestep``
    (of 1000). ``rest_reach`` > 0 also projects every TG x0 (:mod:`dechoi_ros.guidance.paths`).
    """

    contact: float = 2.0
    #: weight of the carried-object term: in frames where the object moves faster than
    #: ``moving_speed`` (m per frame), the closer hand is pulled onto it whatever its distance
    moving_contact: float = 0.0
    moving_speed: float = 0.005
    #: weight of the impact term: where the object goes from rest to motion (speed above
    #: ``moving_speed``), the hand or foot nearest to it (within ``onset_reach`` m) is pulled onto it
    onset_contact: float = 10.0
    onset_reach: float = 0.6
    #: a hand is pulled rather than a foot unless the foot is this much (m) nearer the object
    onset_hand_preference: float = 0.15
    #: an impact needs the object at rest for this many frames before it (0: any speed-up counts)
    onset_rest_frames: int = 10
    #: TG projection (dechoi_ros.guidance.paths): the object path is held at its start until the
    #: root is within this horizontal distance (m) of the object's surface; 0 switches it off
    rest_reach: float = 0.55
    consistency: float = 1.0
    floor: float = 1.0
    sliding: float = 0.0
    step_size: float = 0.3
    #: the step on the 6D rotation channels is step_size times this (the FK hands and feet move
    #: through the rotations with lever arms well under a metre, so they need a larger step)
    rotation_step_scale: float = 1.5
    #: the AG refinement runs on the sampler steps whose timestep is at most ``max_timestep`` (of 1000), with
    #: ``iterations`` gradient steps each: 7 on the last 3 of dpm-10's steps (21 gradient evaluations) gave Table 1's
    #: first 64 windows contact F1 0.789 / FS 0.091 / P_hand 0.080 against 0.792 / 0.093 / 0.088 for 5 on all 10
    #: (50 evaluations) at 1.3x instead of 2x the unguided cost (issue 21; docs/results/guidance_cost.md)
    iterations: int = 7
    max_timestep: int = 300
    #: the TG projection acts on the sampler steps whose timestep is at most this (the last step is always one of
    #: them, so the delivered paths are always projected); on the last 3 of 10 it gave the same table as on all
    path_max_timestep: int = 300
    #: hands closer than this to the object are pulled onto it (soft gate, m)
    contact_gate: float = 0.2
    #: width of the sigmoid gate (m)
    gate_softness: float = 0.01
    #: the pulled hand stops this far from the nearest object point (m)
    contact_target: float = 0.01
    #: lowest allowed toe and ankle heights above the floor (m)
    toe_min_height: float = 0.0
    ankle_min_height: float = 0.04
    #: a foot moving less than this per frame (m) and lower than static_height counts as planted
    static_speed: float = 0.01
    static_height: float = 0.06
    #: sigma (frames) of a Gaussian along time applied to every gradient step on the upper body's channels
    #: (spine, neck, head, arms, hands; :func:`~dechoi_ros.guidance.terms.smooth_along_time`), so a pull onto the
    #: object at one frame moves the neighbouring frames too instead of making a one-frame jump; 0 = off.
    #: The legs are left frame-exact: smoothed, foot sliding rose from 0.09 to 0.23 cm/frame (64 Table 1 windows)
    smooth_frames: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DechoiError(f"guidance {f.name} must be a finite number, got {v!r}")
        for name in ("contact", "moving_contact", "onset_contact", "onset_reach", "onset_hand_preference",
                     "rest_reach", "moving_speed", "consistency", "floor", "sliding", "step_size",
                     "rotation_step_scale", "contact_target", "static_speed", "static_height"):
            if getattr(self, name) < 0:
                raise DechoiError(f"guidance {name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("contact_gate", "gate_softness"):
            if getattr(self, name) <= 0:
                raise DechoiError(f"guidance {name} must be > 0, got {getattr(self, name)!r}")
        if int(self.onset_rest_frames) != self.onset_rest_frames or not 0 <= self.onset_rest_frames <= 60:
            raise DechoiError(f"guidance onset_rest_frames must be an integer in 0..60, got {self.onset_rest_frames!r}")
        if int(self.iterations) != self.iterations or not 0 <= self.iterations <= MAX_ITERATIONS:
            raise DechoiError(f"guidance iterations must be an integer in 0..{MAX_ITERATIONS}, got {self.iterations!r}")
        for name in ("max_timestep", "path_max_timestep"):
            value = getattr(self, name)
            if int(value) != value or not 0 <= value <= 1000:
                raise DechoiError(f"guidance {name} must be an integer in 0..1000, got {value!r}")
        if not 0 <= self.smooth_frames <= MAX_SMOOTH_FRAMES:
            raise DechoiError(f"guidance smooth_frames must be in 0..{MAX_SMOOTH_FRAMES} frames, got {self.smooth_frames!r}")
        if self.contact_target >= self.contact_gate:
            raise DechoiError(f"guidance contact_target {self.contact_target} must be below contact_gate "
                              f"{self.contact_gate}")

    @property
    def active(self) -> bool:
        """Whether the AG guidance changes anything at all (the TG projection is ``rest_reach`` > 0)."""
        return self.iterations > 0 and self.step_size > 0 and (
            self.contact > 0 or self.moving_contact > 0 or self.onset_contact > 0 or self.consistency > 0
            or self.floor > 0 or self.sliding > 0)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "GuidanceConfig":
        """A config from a (partial) mapping; unknown keys are an error, not silently ignored."""
        if data is not None and not isinstance(data, dict):
            raise DechoiError(f"guidance settings must be a mapping, got {data!r}")
        data = dict(data or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(str(k) for k in set(data) - known)
        if unknown:
            raise DechoiError(f"unknown guidance setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**data)


#: Whether synthesis guides the AG when a request does not say (chosen by measurement,
#: docs/results/guidance.md).
DEFAULT_ENABLED = True
#: The configuration used when guidance is switched on without settings (chosen by measurement,
#: docs/results/guidance.md).
DEFAULT_GUIDANCE = GuidanceConfig()


def guided_step(t, max_timestep: int, last_timestep: int | None) -> bool:
    """Whether a sampler step at timestep ``t`` (a (B,) tensor or an int) is guided: at most ``max_timestep``, or
    the schedule's last step."""
    step = int(t.max()) if hasattr(t, "max") else int(t)
    return step <= max_timestep or (last_timestep is not None and step <= last_timestep)


def last_timestep(timesteps) -> int | None:
    """The last (smallest) timestep of a sampler's schedule, what a hook's ``begin(timesteps)`` keeps."""
    return int(min(int(t) for t in timesteps)) if len(timesteps) else None
