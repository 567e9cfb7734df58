"""Social-STGCNN (Mohamed et al., CVPR 2020), with the reference code's faults fixed.

One spatio-temporal graph convolution (ST-GCNN) over the observed
displacements, then five time-extrapolator convolutions (TXP-CNN) that map the
8 observed steps to 12 predicted ones, each a bivariate Gaussian over the
step's displacement: ``(mu_x, mu_y, log sigma_x, log sigma_y, rho_raw)``.

Differences from the reference implementation, and why:
- the graph is the renormalised ``D^-1/2 (A + I) D^-1/2`` the paper describes
  (see :func:`~dechoi_ros.planning.predictor.eth_ucy.graph_kernel`);
- time and feature axes are swapped with ``permute``, not ``view``, so the
  TXP-CNN sees the steps as channels instead of scrambled memory;
- the TXP-CNN kernels are ``(3, 1)`` (features x agents): the reference's 3x3
  kernel mixes neighbouring *rows* of the agent list, so predictions depended
  on the order in which agents were listed.  Agents interact through the graph
  only, which also lets a batch of windows be one disjoint graph;
- one agent (V = 1) works: nothing squeezes the agent axis;
- the loss is the bivariate Gaussian negative log-likelihood in log space with
  ``rho`` clamped, not the reference's clamped linear-space density.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

RHO_MAX = 0.95


@dataclass
class GraphBatch:
    """A disjoint union of window graphs as an edge list over ``(t, node)`` pairs.

    ``src``/``dst`` index the flattened ``t * V + node`` axis; ``val`` is the
    normalised edge weight ``Â_t[src, dst]``.
    """

    src: torch.Tensor
    dst: torch.Tensor
    val: torch.Tensor
    num_nodes: int
    num_steps: int

    @classmethod
    def from_dense(cls, graphs: list[np.ndarray]) -> "GraphBatch":
        """Edges of a list of per-window ``(T, V_w, V_w)`` graphs, stacked node-wise."""
        num_steps = graphs[0].shape[0]
        total = sum(g.shape[1] for g in graphs)
        srcs, dsts, vals = [], [], []
        offset = 0
        for g in graphs:
            t, i, j = np.nonzero(g)
            srcs.append(t * total + offset + i)
            dsts.append(t * total + offset + j)
            vals.append(g[t, i, j])
            offset += g.shape[1]
        return cls(torch.from_numpy(np.concatenate(srcs)).long(),
                   torch.from_numpy(np.concatenate(dsts)).long(),
                   torch.from_numpy(np.concatenate(vals).astype(np.float32)),
                   total, num_steps)


def graph_conv(x: torch.Tensor, graph: GraphBatch) -> torch.Tensor:
    """``out[c, t, w] = sum_v x[c, t, v] Â_t[v, w]`` for ``x`` of shape ``(C, T, V)``."""
    c = x.shape[0]
    flat = x.reshape(c, -1)
    out = torch.zeros_like(flat)
    out.index_add_(1, graph.dst, flat[:, graph.src] * graph.val)
    return out.reshape(x.shape)


class STGCN(nn.Module):
    """One spatial graph convolution followed by a temporal convolution, with a residual."""

    def __init__(self, in_ch: int, out_ch: int, t_kernel: int = 3, dropout: float = 0.0):
        super().__init__()
        self.spatial = nn.Conv2d(in_ch, out_ch, 1)
        self.temporal = nn.Sequential(
            nn.BatchNorm2d(out_ch), nn.PReLU(),
            nn.Conv2d(out_ch, out_ch, (t_kernel, 1), padding=((t_kernel - 1) // 2, 0)),
            nn.BatchNorm2d(out_ch), nn.Dropout(dropout),
        )
        self.residual = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1), nn.BatchNorm2d(out_ch))
        self.act = nn.PReLU()

    def forward(self, x: torch.Tensor, graph: GraphBatch) -> torch.Tensor:
        """``x``: ``(1, C, T, V)``."""
        h = graph_conv(self.spatial(x)[0], graph)[None]
        return self.act(self.temporal(h) + self.residual(x))


class SocialSTGCNN(nn.Module):
    """Observed displacements ``(V, T_obs, 2)`` -> Gaussian parameters ``(V, T_pred, 5)``."""

    def __init__(self, obs_len: int = 8, pred_len: int = 12, n_stgcnn: int = 1, n_txpcnn: int = 5,
                 in_ch: int = 2, out_ch: int = 5, kernel: int = 3):
        super().__init__()
        self.obs_len, self.pred_len = obs_len, pred_len
        self.stgcns = nn.ModuleList(
            [STGCN(in_ch if i == 0 else out_ch, out_ch, kernel) for i in range(n_stgcnn)])
        pad = ((kernel - 1) // 2, 0)
        self.txps = nn.ModuleList(
            [nn.Conv2d(obs_len if i == 0 else pred_len, pred_len, (kernel, 1), padding=pad)
             for i in range(n_txpcnn)])
        self.txp_acts = nn.ModuleList([nn.PReLU() for _ in range(n_txpcnn)])
        self.head = nn.Conv2d(pred_len, pred_len, (kernel, 1), padding=pad)

    def forward(self, rel_obs: torch.Tensor, graph: GraphBatch) -> torch.Tensor:
        x = rel_obs.permute(2, 1, 0)[None]  # (1, 2, T_obs, V)
        for layer in self.stgcns:
            x = layer(x, graph)
        x = x.permute(0, 2, 1, 3)  # (1, T_obs, C, V): steps become channels
        x = self.txp_acts[0](self.txps[0](x))
        for conv, act in zip(self.txps[1:], self.txp_acts[1:]):
            x = act(conv(x)) + x
        x = self.head(x)  # (1, T_pred, 5, V)
        return x[0].permute(2, 0, 1)  # (V, T_pred, 5)


def split_params(params: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(mu (..., 2), log_sigma (..., 2), rho (...))`` with ``|rho| <= RHO_MAX``."""
    rho = torch.tanh(params[..., 4]).clamp(-RHO_MAX, RHO_MAX)
    return params[..., 0:2], params[..., 2:4], rho


def bivariate_nll(params: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Negative log-density of ``target (..., 2)`` under each step's bivariate Gaussian."""
    mu, log_sigma, rho = split_params(params)
    z = (target - mu) * torch.exp(-log_sigma)
    one_m_r2 = 1.0 - rho * rho
    quad = (z[..., 0] ** 2 + z[..., 1] ** 2 - 2.0 * rho * z[..., 0] * z[..., 1]) / one_m_r2
    return (math.log(2.0 * math.pi) + log_sigma.sum(-1) + 0.5 * torch.log(one_m_r2) + 0.5 * quad)


def step_covariances(params: torch.Tensor) -> torch.Tensor:
    """Per-step displacement covariances ``(..., 2, 2)``."""
    _, log_sigma, rho = split_params(params)
    s = torch.exp(log_sigma)
    sxy = rho * s[..., 0] * s[..., 1]
    row0 = torch.stack([s[..., 0] ** 2, sxy], -1)
    row1 = torch.stack([sxy, s[..., 1] ** 2], -1)
    return torch.stack([row0, row1], -2)


def sample_displacements(params: torch.Tensor, k: int,
                         generator: torch.Generator | None = None) -> torch.Tensor:
    """``k`` independent draws of every step's displacement: ``(k, ...,  2)``."""
    mu, log_sigma, rho = split_params(params)
    s = torch.exp(log_sigma)
    eps = torch.randn((k,) + tuple(mu.shape), generator=generator, dtype=mu.dtype)
    dx = s[..., 0] * eps[..., 0]
    dy = s[..., 1] * (rho * eps[..., 0] + torch.sqrt(1.0 - rho * rho) * eps[..., 1])
    return mu + torch.stack([dx, dy], -1)
