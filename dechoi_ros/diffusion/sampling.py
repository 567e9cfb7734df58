"""The reverse process: a diffusers scheduler driven by an x0-predicting model.

At every step the model's x0 estimate gets the conditioned entries replaced by
their clean values (inpainting-style), an optional hook may adjust it (e.g.
reconstruction guidance), and ``scheduler.step`` computes the next sample. The
final sample gets the conditioned entries replaced once more, so they are exact.
A hook with a ``begin(timesteps)`` method is told the schedule before the first step (the guidance uses it to
know which step is the last, whatever the sampler). The hook therefore never sees the network's own values on the
conditioned entries;
``model``'s return value is that raw estimate (``Generator.sample(raw_x0=...)``
captures it there, for the condition-matching metrics).
"""
from __future__ import annotations

from typing import Callable

import torch

from dechoi_ros.diffusion.masks import replace_conditioned

#: ``model(x_t, t) -> x0`` with ``t`` a (B,) long tensor.
X0Model = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
#: ``hook(x0, x_t, t) -> x0``, applied after condition replacement.
X0Hook = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


@torch.no_grad()
def sample(model: X0Model, scheduler, shape: tuple[int, ...], cond: torch.Tensor | None = None,
           mask: torch.Tensor | None = None, generator: torch.Generator | None = None,
           x0_hook: X0Hook | None = None, device: torch.device | str = "cpu",
           progress: bool = False) -> torch.Tensor:
    """Run ``scheduler`` (timesteps already set) from Gaussian noise of ``shape``.

    ``cond`` and ``mask`` (broadcastable to ``shape``) give the conditioned entries of
    the diffusion variable; ``generator`` makes the run deterministic.
    """
    x = torch.randn(shape, generator=generator, device=device) * scheduler.init_noise_sigma
    timesteps = scheduler.timesteps
    begin = getattr(x0_hook, "begin", None)
    if begin is not None:
        begin(timesteps)
    if progress:
        from tqdm import tqdm
        timesteps = tqdm(timesteps, desc="sampling", leave=False)
    for t in timesteps:
        t_batch = torch.full((shape[0],), int(t), dtype=torch.long, device=device)
        x_in = scheduler.scale_model_input(x, t)
        x0 = model(x_in, t_batch)
        if mask is not None:
            x0 = replace_conditioned(x0, cond, mask)
        if x0_hook is not None:
            x0 = x0_hook(x0, x, t_batch)
        x = scheduler.step(x0, t, x, generator=generator).prev_sample
    if mask is not None:
        x = replace_conditioned(x, cond, mask)
    return x
