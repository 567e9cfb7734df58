"""The noise schedule is the paper's, and every sampler honours the conditions exactly."""
import pytest
import torch

from dechoi_ros.diffusion.masks import replace_conditioned
from dechoi_ros.diffusion.sampling import sample
from dechoi_ros.diffusion.schedule import SAMPLERS, make_sampler, training_scheduler
from dechoi_ros.errors import DechoiError


def test_training_scheduler_is_cosine_x0_1000():
    s = training_scheduler()
    assert s.config.num_train_timesteps == 1000
    assert s.config.beta_schedule == "squaredcos_cap_v2"
    assert s.config.prediction_type == "sample"
    # cosine schedule: alpha_bar(t) ~ cos^2(pi/2 * (t/T + s)/(1 + s)), s = 0.008
    t = torch.tensor([250, 500, 750])
    s_off = 0.008
    expected = torch.cos((t / 1000 + s_off) / (1 + s_off) * torch.pi / 2) ** 2 / torch.cos(
        torch.tensor(s_off / (1 + s_off) * torch.pi / 2)) ** 2
    assert torch.allclose(s.alphas_cumprod[t], expected, atol=2e-3)


@pytest.mark.parametrize("name", SAMPLERS)
def test_samplers_share_the_training_schedule(name):
    s = make_sampler(name, 10)
    assert s.config.prediction_type == "sample"
    assert s.config.beta_schedule == "squaredcos_cap_v2"
    assert len(s.timesteps) == 10
    assert torch.allclose(s.alphas_cumprod, training_scheduler().alphas_cumprod)


def test_bad_sampler_requests_raise_one_line_errors():
    with pytest.raises(DechoiError, match="unknown sampler"):
        make_sampler("euler")
    with pytest.raises(DechoiError, match="out of range"):
        make_sampler("ddim", 0)


@pytest.mark.parametrize("name,steps", [("ddpm", 1000), ("ddim", 8), ("dpm", 8)])
def test_condition_replacement_keeps_conditioned_entries_exact(name, steps):
    shape = (2, 12, 5)
    g = torch.Generator().manual_seed(0)
    cond = torch.randn(shape, generator=g)
    mask = torch.zeros(12, 5, dtype=torch.bool)
    mask[0] = True
    mask[-1, :2] = True
    seen = []

    def model(x_t, t):  # a crude "denoiser" that ignores the condition on purpose
        seen.append(int(t[0]))
        return 0.5 * x_t

    out = sample(model, make_sampler(name, steps), shape, cond, mask, generator=torch.Generator().manual_seed(1))
    assert torch.equal(out[:, mask], cond[:, mask])
    assert not torch.allclose(out[:, ~mask], cond[:, ~mask])
    assert len(seen) == steps and seen[0] > seen[-1]


def test_sampling_is_deterministic_by_seed():
    def model(x_t, t):
        return torch.tanh(x_t)

    runs = [sample(model, make_sampler("ddpm", 50), (1, 4, 3), generator=torch.Generator().manual_seed(s))
            for s in (3, 3, 4)]
    assert torch.equal(runs[0], runs[1])
    assert not torch.equal(runs[0], runs[2])


def test_replace_conditioned_broadcasts_mask():
    x = torch.zeros(2, 3, 4)
    cond = torch.ones(2, 3, 4)
    mask = torch.zeros(3, 4, dtype=torch.bool)
    mask[1, 2] = True
    out = replace_conditioned(x, cond, mask)
    assert out.sum() == 2 and out[:, 1, 2].eq(1).all()
