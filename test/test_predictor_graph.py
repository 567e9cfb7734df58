"""The velocity graph is Social-STGCNN's kernel with the Kipf renormalisation D^-1/2 (A+I) D^-1/2."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dechoi_ros.planning.predictor.eth_ucy import graph_kernel


def _rel(vel_per_step: np.ndarray) -> np.ndarray:
    """(T, V, 2) velocities -> (V, T, 2) displacements as the loader stores them."""
    return np.transpose(vel_per_step, (1, 0, 2))


def test_two_nodes_known_answer():
    # velocities 0.5 m apart at every step -> a = 1 / 0.5 = 2
    v = np.zeros((8, 2, 2))
    v[:, 1, 0] = 0.5
    g = graph_kernel(_rel(v))
    a = 2.0
    expected = np.array([[1, a], [a, 1]]) / (1 + a)  # D = diag(1 + a)
    np.testing.assert_allclose(g, np.broadcast_to(expected, (8, 2, 2)), rtol=1e-6)
    # not the reference code's I - D^-1/2 A D^-1/2, whose off-diagonal is negative
    assert (g > 0).all()


def test_three_nodes_matches_formula():
    rng = np.random.default_rng(3)
    rel = rng.normal(size=(3, 8, 2))
    g = graph_kernel(rel)
    for t in range(8):
        v = rel[:, t]
        a = np.array([[0 if i == j else 1 / np.linalg.norm(v[i] - v[j]) for j in range(3)] for i in range(3)])
        ah = a + np.eye(3)
        d = np.diag(1 / np.sqrt(ah.sum(1)))
        np.testing.assert_allclose(g[t], d @ ah @ d, rtol=1e-5)


def test_single_agent_and_equal_velocities():
    assert np.allclose(graph_kernel(np.ones((1, 8, 2))), 1.0)
    g = graph_kernel(np.zeros((2, 8, 2)))  # identical velocities: no edge, not inf
    np.testing.assert_allclose(g, np.broadcast_to(np.eye(2), (8, 2, 2)))


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, (4, 8, 2), elements=st.floats(-3, 3)))
def test_symmetric_finite_and_bounded(rel):
    g = graph_kernel(rel)
    assert np.isfinite(g).all()
    np.testing.assert_allclose(g, np.transpose(g, (0, 2, 1)), atol=1e-6)
    # eigenvalues of the renormalised adjacency lie in (-1, 1]
    eig = np.linalg.eigvalsh(g.astype(np.float64))
    assert eig.max() <= 1 + 1e-5 and eig.min() >= -1 - 1e-5
