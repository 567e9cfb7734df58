"""Social-STGCNN model: shapes, single agent, batching as disjoint graphs, order-independence, NLL, sampling."""
import numpy as np
import pytest
import torch
from scipy.stats import multivariate_normal

from dechoi_ros.planning.predictor.eth_ucy import build_windows, graph_kernel
from dechoi_ros.planning.predictor.social_stgcnn import (RHO_MAX, GraphBatch, SocialSTGCNN,
                                                          bivariate_nll, sample_displacements,
                                                          split_params, step_covariances)
from dechoi_ros.planning.predictor.train import TrainConfig, make_batch, train_epoch


def _window(rng, v):
    rel = rng.normal(scale=0.3, size=(v, 8, 2)).astype(np.float32)
    rel[:, 0] = 0
    return rel, graph_kernel(rel)


def _run(model, rels, graphs):
    return model(torch.from_numpy(np.concatenate(rels)), GraphBatch.from_dense(graphs))


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny tensors: a second intra-op thread only spins against the other jobs on a shared CPU."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture()
def model():
    torch.manual_seed(0)
    m = SocialSTGCNN()
    m.eval()
    return m


def test_single_agent_forward(model):
    rel, g = _window(np.random.default_rng(0), 1)
    out = _run(model, [rel], [g])
    assert out.shape == (1, 12, 5) and torch.isfinite(out).all()
    model.train()
    out = _run(model, [rel], [g])  # also in training mode (BatchNorm over one agent's steps)
    assert torch.isfinite(out).all()
    out.sum().backward()


def test_batch_is_disjoint_union(model):
    rng = np.random.default_rng(1)
    w1, w2 = _window(rng, 3), _window(rng, 1)
    both = _run(model, [w1[0], w2[0]], [w1[1], w2[1]])
    torch.testing.assert_close(both[:3], _run(model, [w1[0]], [w1[1]]), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(both[3:], _run(model, [w2[0]], [w2[1]]), atol=1e-5, rtol=1e-5)


def test_agent_order_does_not_matter(model):
    rel, _ = _window(np.random.default_rng(2), 5)
    perm = np.array([3, 0, 4, 1, 2])
    out = _run(model, [rel], [graph_kernel(rel)])
    out_p = _run(model, [rel[perm]], [graph_kernel(rel[perm])])
    torch.testing.assert_close(out_p, out[perm], atol=1e-5, rtol=1e-5)


def test_neighbours_change_prediction(model):
    rng = np.random.default_rng(4)
    rel, _ = _window(rng, 2)
    alone = _run(model, [rel[:1]], [graph_kernel(rel[:1])])
    together = _run(model, [rel], [graph_kernel(rel)])
    assert not torch.allclose(alone[0], together[0])


def test_nll_matches_scipy():
    rng = np.random.default_rng(5)
    params = torch.from_numpy(rng.normal(size=(50, 5))).double()
    params[:7, 4] = 9.0  # tanh -> 1: rho must be clamped, not infinite
    target = torch.from_numpy(rng.normal(size=(50, 2))).double()
    nll = bivariate_nll(params, target).numpy()
    cov = step_covariances(params).numpy()
    mu = params[:, :2].numpy()
    ref = [-multivariate_normal(mu[i], cov[i]).logpdf(target[i].numpy()) for i in range(50)]
    np.testing.assert_allclose(nll, ref, rtol=1e-9, atol=1e-9)
    assert split_params(params)[2].abs().max() <= RHO_MAX


def test_nll_is_finite_far_from_mean():
    params = torch.tensor([[0.0, 0.0, -4.0, -4.0, 3.0]])
    nll = bivariate_nll(params, torch.tensor([[50.0, -50.0]]))
    assert torch.isfinite(nll).all() and nll.item() > 1e6  # a linear-space pdf would underflow to 0


def test_samples_follow_the_gaussian():
    params = torch.tensor([[0.3, -0.2, np.log(0.5), np.log(0.2), np.arctanh(0.6)]], dtype=torch.float64)
    s = sample_displacements(params, 40000, torch.Generator().manual_seed(0)).numpy()[:, 0]
    np.testing.assert_allclose(s.mean(0), [0.3, -0.2], atol=0.01)
    np.testing.assert_allclose(np.cov(s.T), step_covariances(params).numpy()[0], atol=0.01)


def test_overfits_straight_lines(tmp_path):
    """A few hundred optimiser steps on (slightly noisy) constant-velocity walkers drive the error and the NLL down."""
    rng = np.random.default_rng(0)
    for p in range(16):  # one walker a file: 16 single-agent windows
        v, x0 = rng.uniform(-0.5, 0.5, 2), rng.uniform(-5, 5, 2)
        xy = x0 + np.arange(20)[:, None] * v + rng.normal(scale=0.02, size=(20, 2))
        lines = [f"{k * 10} {p} {x:.4f} {y:.4f}" for k, (x, y) in enumerate(xy)]
        (tmp_path / f"{p}.txt").write_text("\n".join(lines) + "\n")
    ws = build_windows(sorted(tmp_path.glob("*.txt")))
    cfg = TrainConfig(batch_windows=16, lr=0.003, augment_rotation=False)
    torch.manual_seed(0)
    m = SocialSTGCNN()
    opt = torch.optim.Adam(m.parameters(), lr=cfg.lr)

    def mean_error() -> tuple[float, float]:
        m.eval()
        b = make_batch(ws, np.arange(len(ws)))
        with torch.no_grad():
            out = m(b.obs_rel, b.graph)
        path = b.last_obs[:, None] + torch.cumsum(out[..., :2], 1)
        return (path - b.pred_abs).norm(dim=-1).mean().item(), bivariate_nll(out, b.pred_rel).mean().item()

    err0, nll0 = mean_error()
    r = np.random.default_rng(0)
    for _ in range(200):
        train_epoch(m, opt, ws, cfg, r)
    err, nll = mean_error()
    assert err < 0.4 * err0 and nll < nll0 - 3.0
