"""The shared denoiser: shapes, text through cross-attention, padding ignored, token-mode ablation."""
import pytest
import torch

from dechoi_ros.models.denoiser import Denoiser, DenoiserConfig, sinusoidal_embedding

B, T, L, DT = 2, 16, 6, 12


def _inputs(x_dim=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(B, L, dtype=torch.bool)
    mask[1, 4:] = False
    return dict(x_t=torch.randn(B, T, x_dim, generator=g), timesteps=torch.tensor([10, 900]),
                cond=torch.randn(B, T, 216, generator=g), cond_mask=(torch.rand(B, T, 216, generator=g) > 0.5).float(),
                bps=torch.randn(B, 1024, 3, generator=g), text_tokens=torch.randn(B, L, DT, generator=g),
                text_mask=mask, text_pooled=torch.randn(B, DT, generator=g))


def _net(mode="cross", x_dim=6):
    torch.manual_seed(0)
    return Denoiser(DenoiserConfig(x_dim=x_dim, width=32, layers=2, heads=4, text_dim=DT, text_mode=mode,
                                   dropout=0.0, obj_dim=16)).eval()


@pytest.mark.parametrize("mode,x_dim", [("cross", 6), ("cross", 216), ("token", 216)])
def test_output_shape_matches_the_diffusion_variable(mode, x_dim):
    out = _net(mode, x_dim)(**_inputs(x_dim))
    assert out.shape == (B, T, x_dim) and torch.isfinite(out).all()


def test_cross_attention_reads_the_text_tokens():
    net, inp = _net(), _inputs()
    base = net(**inp)
    changed = dict(inp, text_tokens=inp["text_tokens"] + torch.randn(B, L, DT))
    assert (net(**changed) - base).abs().max() > 1e-3


def test_padded_tokens_do_not_matter():
    net, inp = _net(), _inputs()
    base = net(**inp)
    tokens = inp["text_tokens"].clone()
    tokens[1, 4:] = 100.0 * torch.randn(L - 4, DT)  # garbage under the padding
    assert torch.allclose(net(**dict(inp, text_tokens=tokens)), base, atol=1e-5)
    longer = dict(inp, text_tokens=torch.cat([inp["text_tokens"], torch.randn(B, 3, DT)], 1),
                  text_mask=torch.cat([inp["text_mask"], torch.zeros(B, 3, dtype=torch.bool)], 1))
    assert torch.allclose(net(**longer), base, atol=1e-5)


def test_cross_mode_ignores_the_pooled_vector_and_token_mode_uses_it():
    inp = _inputs()
    other = dict(inp, text_pooled=torch.randn(B, DT))
    cross, token = _net("cross"), _net("token")
    assert torch.allclose(cross(**other), cross(**inp))
    assert (token(**other) - token(**inp)).abs().max() > 1e-3
    # ... and token mode does not look at the individual tokens
    assert torch.allclose(token(**dict(inp, text_tokens=torch.randn(B, L, DT))), token(**inp))


def test_object_geometry_and_noise_step_change_the_prediction():
    net, inp = _net(), _inputs()
    base = net(**inp)
    assert (net(**dict(inp, bps=inp["bps"] * 0.5)) - base).abs().max() > 1e-4
    assert (net(**dict(inp, timesteps=torch.tensor([500, 20]))) - base).abs().max() > 1e-4


def test_unknown_text_mode_is_rejected():
    with pytest.raises(ValueError, match="text_mode"):
        Denoiser(DenoiserConfig(x_dim=6, text_mode="pooled"))


def test_sinusoidal_embedding_distinguishes_steps():
    e = sinusoidal_embedding(torch.arange(1000), 64)
    assert e.shape == (1000, 64)
    assert torch.cdist(e[:10], e[:10]).add(torch.eye(10)).min() > 0.1
