"""Social-STGCNN trajectory predictor trained on ETH/UCY.

Importing this package registers two predictors with
:mod:`dechoi_ros.planning.prediction` (torch is imported only when one is built):
``social-stgcnn`` (mean paths) and ``social-stgcnn-gauss`` (means and
accumulated covariances, for the Gaussian risk map).
"""
from __future__ import annotations


def _make(gaussian: bool):
    def factory(**kwargs):
        from dechoi_ros.planning.predictor.predictor import SocialSTGCNNPredictor

        return SocialSTGCNNPredictor(gaussian=gaussian, **kwargs)

    return factory


try:
    from dechoi_ros.planning.prediction import register_predictor
except ImportError:  # the planner's contract module is optional for the predictor itself
    register_predictor = None

if register_predictor is not None:
    register_predictor("social-stgcnn", _make(False))
    register_predictor("social-stgcnn-gauss", _make(True))
