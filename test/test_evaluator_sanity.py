"""The shipped evaluator on real (ground-truth) test windows: matched text-motion pairs rank far above
chance, shuffled texts fall to chance, and two halves of the real data are close in FID while motions
with their frames shuffled in time are far.

Runs on the fixture in test/data (first windows of test sequences, written by
``python -m dechoi_ros.evaluation.fixtures``); the full-split check runs when the
dataset named by $DECHOI_EVAL_DATA is present.
"""
import os
from pathlib import Path

import numpy as np
import pytest

from dechoi_ros.evaluation.sanity import CHANCE_R_PRECISION, evaluator_sanity, mean_r_precision, time_shuffled
from dechoi_ros.evaluation.windows import EvaluatorWindows
from dechoi_ros.models.evaluator import EVALUATOR_PATH, load_evaluator

FIXTURE = Path(__file__).parent / "data" / "evaluator_test_windows.npz"

pytestmark = pytest.mark.skipif(not EVALUATOR_PATH.is_file(), reason=f"no shipped evaluator at {EVALUATOR_PATH}")


@pytest.fixture(scope="module")
def model():
    return load_evaluator()[0]


@pytest.fixture(scope="module")
def figures(model):
    return evaluator_sanity(model, EvaluatorWindows.load_fixture(FIXTURE))


def test_ground_truth_r_precision_is_well_above_chance(figures):
    assert figures["windows"] >= 32
    assert figures["r_precision"] >= 0.7


def test_shuffled_texts_drop_r_precision_to_chance(figures):
    assert figures["r_precision_shuffled_text"] < CHANCE_R_PRECISION + 0.15
    assert figures["r_precision"] - figures["r_precision_shuffled_text"] > 0.5


def test_real_halves_are_close_and_time_shuffled_motion_is_far(figures):
    # 18 vs 18 windows: both figures carry the same small-sample bias, the gap is the motion's order
    assert figures["fid_half_vs_half"] < 0.6 * figures["fid_half_vs_time_shuffled_half"]


def test_time_shuffling_keeps_the_poses():
    w = EvaluatorWindows.load_fixture(FIXTURE)
    shuffled = time_shuffled(w.joints[:2])
    assert np.allclose(np.sort(shuffled[:, :, 0, 2], axis=1), np.sort(w.joints[:2, :, 0, 2], axis=1))
    assert not np.allclose(shuffled, w.joints[:2])


def test_r_precision_of_perfect_and_random_embeddings():
    rng = np.random.default_rng(0)
    emb = rng.normal(size=(64, 8))
    assert mean_r_precision(emb, emb) == 1.0
    rand = np.mean([mean_r_precision(rng.normal(size=(256, 8)), rng.normal(size=(256, 8)), seed=s) for s in range(3)])
    assert abs(rand - CHANCE_R_PRECISION) < 0.05


DATA = os.environ.get("DECHOI_EVAL_DATA", "")


@pytest.mark.slow
@pytest.mark.skipif(not (DATA and Path(DATA, "test_diffusion_manip_seq_joints24.p").is_file()),
                    reason="set DECHOI_EVAL_DATA to a generated dataset folder for the full test split")
def test_full_test_split(model):
    fig = evaluator_sanity(model, EvaluatorWindows.from_data_dir(DATA, "test", "first"))
    assert fig["r_precision"] >= 0.7
    assert fig["r_precision_shuffled_text"] < CHANCE_R_PRECISION + 0.1
    assert fig["fid_half_vs_half"] < 0.5 * fig["fid_half_vs_time_shuffled_half"]
