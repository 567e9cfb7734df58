"""The planner-facing predictor: world-frame histories in, predicted paths out.

Histories are 8 positions 0.4 s apart (the ETH/UCY rate the model was trained
at); :func:`history_from_track` turns a track sampled at another rate (the
scenes' 30 fps counterparts) into such a history.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.predictor.eth_ucy import OBS_LEN, PRED_LEN, STEP_S, SPLITS, graph_kernel
from dechoi_ros.planning.predictor.social_stgcnn import (GraphBatch, SocialSTGCNN,
                                                          sample_displacements, step_covariances)
from dechoi_ros.settings import ASSETS_DIR

DEFAULT_WEIGHTS_DIR = ASSETS_DIR / "predictor"
#: The shipped default: the model of the ETH leave-out split, trained on HOTEL, UNIV, ZARA1 and ZARA2.
DEFAULT_SPLIT = "eth"


def resample(track: np.ndarray, src_step_s: float, dst_step_s: float = STEP_S,
             anchor: str = "end") -> np.ndarray:
    """Linearly resample a ``(M, 2)`` track from ``src_step_s`` to ``dst_step_s`` spacing.

    ``anchor="end"`` keeps the last sample (what a predictor needs: the newest
    position), ``"start"`` keeps the first.
    """
    track = np.asarray(track, dtype=np.float64)
    if track.ndim != 2 or track.shape[0] < 1 or not np.isfinite(track).all():
        raise DechoiError(f"track must be a finite (M, D) array, got shape {track.shape}")
    if src_step_s <= 0 or dst_step_s <= 0:
        raise DechoiError(f"time steps must be positive, got {src_step_s} and {dst_step_s}")
    t_src = np.arange(len(track)) * src_step_s
    duration = t_src[-1]
    n = int(np.floor(duration / dst_step_s + 1e-9)) + 1
    if anchor == "end":
        t_dst = duration - dst_step_s * np.arange(n)[::-1]
    elif anchor == "start":
        t_dst = dst_step_s * np.arange(n)
    else:
        raise DechoiError(f"anchor must be 'start' or 'end', got {anchor!r}")
    return np.stack([np.interp(t_dst, t_src, track[:, d]) for d in range(track.shape[1])], -1)


def history_from_track(track: np.ndarray, fps: float, obs_len: int = OBS_LEN) -> np.ndarray:
    """The last ``obs_len`` positions of a track sampled at ``fps``, 0.4 s apart, ``(obs_len, 2)``.

    A track shorter than ``(obs_len - 1) * 0.4`` s is padded at the front with its
    first position (the counterpart is taken as standing before it was seen).
    """
    hist = resample(np.asarray(track)[:, :2], 1.0 / fps, STEP_S, anchor="end")[-obs_len:]
    if len(hist) < obs_len:
        hist = np.concatenate([np.repeat(hist[:1], obs_len - len(hist), 0), hist])
    return hist


def _weights_path(weights: str | Path | None) -> Path:
    if weights is None:
        weights = DEFAULT_SPLIT
    if isinstance(weights, str) and weights in SPLITS:
        return DEFAULT_WEIGHTS_DIR / f"{weights}.pt"
    return Path(weights)


class SocialSTGCNNPredictor:
    """Social-STGCNN predictions for a set of agents observed together.

    ``weights``: a state_dict file, a split name (``"eth"`` .. ``"zara2"``: the
    shipped leave-one-out models) or None for the shipped default.
    ``gaussian=True`` makes :meth:`predict` return
    :class:`~dechoi_ros.planning.prediction.GaussianPrediction` objects (the
    planner's Gaussian risk map) instead of mean paths.
    """

    obs_len = OBS_LEN
    pred_len = PRED_LEN
    step_s = STEP_S

    def __init__(self, weights: str | Path | None = None, num_samples: int = 20,
                 seed: int | None = 0, gaussian: bool = False):
        path = _weights_path(weights)
        if not path.exists():
            raise DechoiError(f"{path}: predictor weights not found")
        self.model = SocialSTGCNN(OBS_LEN, PRED_LEN)
        try:
            self.model.load_state_dict(torch.load(path, weights_only=True, map_location="cpu"))
        except (RuntimeError, OSError, KeyError) as err:
            raise DechoiError(f"{path}: not a Social-STGCNN state_dict ({err})") from err
        self.model.eval()
        self.weights = path
        self.num_samples = num_samples
        self.gaussian = gaussian
        self._gen = torch.Generator()
        if seed is not None:
            self._gen.manual_seed(seed)

    # -- inputs -------------------------------------------------------------
    def _prepare(self, histories: Sequence[np.ndarray]) -> tuple[torch.Tensor, GraphBatch, np.ndarray]:
        if len(histories) == 0:
            raise DechoiError("predict needs at least one history")
        obs = []
        for i, h in enumerate(histories):
            h = np.asarray(h, dtype=np.float64)
            if h.ndim != 2 or h.shape[1] != 2 or len(h) < 1 or not np.isfinite(h).all():
                raise DechoiError(f"history {i} must be a finite (n, 2) array, got shape {h.shape}")
            h = h[-OBS_LEN:]
            if len(h) < OBS_LEN:
                h = np.concatenate([np.repeat(h[:1], OBS_LEN - len(h), 0), h])
            obs.append(h)
        obs_abs = np.stack(obs)  # (N, 8, 2)
        rel = np.zeros_like(obs_abs)
        rel[:, 1:] = obs_abs[:, 1:] - obs_abs[:, :-1]
        graph = GraphBatch.from_dense([graph_kernel(rel)])
        return torch.from_numpy(rel.astype(np.float32)), graph, obs_abs[:, -1]

    @torch.no_grad()
    def params(self, histories: Sequence[np.ndarray]) -> tuple[torch.Tensor, np.ndarray]:
        """Raw per-step Gaussian parameters ``(N, 12, 5)`` and the last observed positions ``(N, 2)``."""
        rel, graph, last = self._prepare(histories)
        return self.model(rel, graph), last

    # -- outputs ------------------------------------------------------------
    def predict(self, histories: Sequence[np.ndarray]) -> list:
        """Mean future path of every agent: a list of ``(12, 2)`` world positions, 0.4 s apart
        (a list of ``GaussianPrediction`` when built with ``gaussian=True``)."""
        if self.gaussian:
            from dechoi_ros.planning.prediction import GaussianPrediction

            means, covs = self.predict_gaussian(histories)
            return [GaussianPrediction(m, c) for m, c in zip(means, covs)]
        params, last = self.params(histories)
        means = last[:, None] + np.cumsum(params[..., :2].numpy().astype(np.float64), axis=1)
        return list(means)

    def predict_gaussian(self, histories: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Means ``(N, 12, 2)`` and covariances ``(N, 12, 2, 2)`` of the future positions.

        Positions are sums of the per-step displacements, which the model takes
        as independent, so the covariance of step k is the sum of the step
        covariances up to k.
        """
        params, last = self.params(histories)
        p = params.numpy().astype(np.float64)
        means = last[:, None] + np.cumsum(p[..., :2], axis=1)
        covs = np.cumsum(step_covariances(torch.from_numpy(p)).numpy(), axis=1)
        return means, covs

    def sample(self, histories: Sequence[np.ndarray], k: int | None = None) -> np.ndarray:
        """``k`` (default ``num_samples``) sampled futures ``(k, N, 12, 2)``: cumulative sums
        of sampled displacements from the last observed position."""
        params, last = self.params(histories)
        disp = sample_displacements(params.double(), k or self.num_samples, self._gen).numpy()
        return last[None, :, None] + np.cumsum(disp, axis=2)
