"""Noise schedules and samplers, all from diffusers (nothing hand-written).

Training uses :class:`diffusers.DDPMScheduler` with the paper's settings:
1000 steps, cosine schedule (``squaredcos_cap_v2``) and x0 prediction
(``prediction_type="sample"``). Samplers share that exact config:
``ddpm`` (the paper's full ancestral sampler), ``ddim`` (deterministic, eta 0)
and ``dpm`` (DPM-Solver++ 2M, the fast default).
"""
from __future__ import annotations

from typing import Any

from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler

from dechoi_ros.errors import DechoiError

NUM_TRAIN_TIMESTEPS = 1000
BETA_SCHEDULE = "squaredcos_cap_v2"
PREDICTION_TYPE = "sample"
SAMPLERS = ("ddpm", "ddim", "dpm")
#: Default number of denoising steps of each sampler (ddpm runs the full chain).
DEFAULT_STEPS = {"ddpm": NUM_TRAIN_TIMESTEPS, "ddim": 50, "dpm": 20}


def training_scheduler(num_train_timesteps: int = NUM_TRAIN_TIMESTEPS) -> DDPMScheduler:
    """The forward (noising) process used in training: cosine betas, x0 target, no clipping.

    Clipping is off because normalised positions of unseen windows may leave [-1, 1] slightly.
    """
    return DDPMScheduler(
        num_train_timesteps=num_train_timesteps,
        beta_schedule=BETA_SCHEDULE,
        prediction_type=PREDICTION_TYPE,
        clip_sample=False,
        variance_type="fixed_small",
    )


def make_sampler(name: str, steps: int | None = None,
                 num_train_timesteps: int = NUM_TRAIN_TIMESTEPS) -> Any:
    """A fresh scheduler (they are stateful) named ``ddpm``/``ddim``/``dpm`` with ``steps`` set."""
    if name not in SAMPLERS:
        raise DechoiError(f"unknown sampler {name!r}; choose one of {', '.join(SAMPLERS)}")
    steps = DEFAULT_STEPS[name] if steps is None else int(steps)
    if not 1 <= steps <= num_train_timesteps:
        raise DechoiError(f"sampler steps {steps} out of range 1..{num_train_timesteps}")
    base = training_scheduler(num_train_timesteps)
    if name == "ddpm":
        sched = base
    elif name == "ddim":
        sched = DDIMScheduler.from_config(base.config, set_alpha_to_one=True, timestep_spacing="trailing")
    else:
        sched = DPMSolverMultistepScheduler.from_config(
            base.config, algorithm_type="dpmsolver++", solver_order=2,
            timestep_spacing="trailing", final_sigmas_type="zero", lower_order_final=True,
        )
    sched.set_timesteps(steps)
    return sched
