"""ADE / FDE and the per-agent best-of-K used in the results table."""
import numpy as np

from dechoi_ros.planning.predictor.metrics import ade, best_of_k, fde


def test_constant_offset():
    truth = np.cumsum(np.ones((12, 2)), 0)
    pred = truth + np.array([3.0, 4.0])
    assert ade(pred, truth) == 5.0 and fde(pred, truth) == 5.0


def test_growing_error():
    truth = np.zeros((4, 2))
    pred = np.stack([np.arange(4.0), np.zeros(4)], -1)  # errors 0, 1, 2, 3
    assert ade(pred, truth) == 1.5 and fde(pred, truth) == 3.0


def test_best_of_k_is_per_agent_and_per_metric():
    truth = np.zeros((2, 3, 2))
    s = np.zeros((2, 2, 3, 2))
    s[0, 0] = [[0, 0], [0, 0], [9, 0]]  # agent 0: sample 0 has best ADE (3), worst FDE
    s[1, 0] = [[2, 0], [2, 0], [2, 0]]  # agent 0: sample 1 ADE 2 FDE 2
    s[0, 1] = [[1, 0], [1, 0], [1, 0]]  # agent 1: sample 0 is best (1 / 1)
    s[1, 1] = [[5, 0], [5, 0], [5, 0]]
    a, f = best_of_k(s, truth)
    np.testing.assert_allclose(a, [2.0, 1.0])
    np.testing.assert_allclose(f, [2.0, 1.0])
    s[0, 0, 2] = [0, 0]  # now sample 0 wins both for agent 0
    a, f = best_of_k(s, truth)
    np.testing.assert_allclose(a, [0.0, 1.0])
