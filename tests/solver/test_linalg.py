"""solver.linalg: the direct LAPACK calls give numpy's own factorizations, bit for bit."""

import numpy as np
import pytest

from solver.linalg import q_factor, svd_full


def _matrices(seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(60):
        rows = int(rng.integers(1, 25))
        cols = int(rng.integers(1, rows + 3))
        B = rng.normal(size=(rows, cols)) * 10.0 ** rng.integers(-6, 6)
        yield B
        yield np.asfortranarray(B)
        yield np.hstack([B, B])[:, ::2]  # a non-contiguous view


@pytest.mark.parametrize("complete", [False, True])
def test_q_factor_is_numpys_q_bit_for_bit(complete):
    for B in _matrices(11):
        expected = np.linalg.qr(B, mode="complete" if complete else "reduced")[0]
        q = q_factor(B, complete=complete)
        assert q.shape == expected.shape
        assert np.array_equal(q, expected)


def test_q_factor_leaves_its_input_alone_and_spans_it():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(9, 4))
    before = B.copy()
    q = q_factor(B)
    assert np.array_equal(B, before)
    assert np.allclose(q.T @ q, np.eye(4), atol=1e-14)
    assert np.allclose(q @ (q.T @ B), B, atol=1e-13)


def test_svd_full_reconstructs_and_handles_empty_shapes():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(6, 9))
    u, s, vt = svd_full(a)
    assert u.shape == (6, 6) and vt.shape == (9, 9)
    assert np.allclose((u * s) @ vt[:6], a, atol=1e-13)
    u, s, vt = svd_full(np.zeros((4, 0)))
    assert np.array_equal(u, np.eye(4)) and s.size == 0 and vt.shape == (0, 0)
