"""solver.linalg: the direct LAPACK calls give numpy's own factorizations, bit for bit."""

import numpy as np
import pytest

from graspforce.solver.linalg import q_factor, solve_square, solve_squares, solve_squares_unguarded, svd_full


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


def test_svd_full_is_numpys_svd_bit_for_bit():
    for a in _matrices(7):
        expected = np.linalg.svd(a, full_matrices=True)
        for got, want in zip(svd_full(a), expected):
            assert got.shape == want.shape and np.array_equal(got, want)


def test_solve_square_is_numpys_solve_bit_for_bit_and_none_when_singular():
    rng = np.random.default_rng(9)
    for size in (1, 2, 3, 6, 11):
        for _ in range(20):
            A = rng.normal(size=(size, size)) * 10.0 ** rng.integers(-6, 6)
            B = rng.normal(size=(size, int(rng.integers(1, 7))))
            assert np.array_equal(solve_square(A, B), np.linalg.solve(A, B))
    assert solve_square(np.zeros((3, 3)), np.ones((3, 2))) is None
    assert solve_square(np.array([[1.0, 2.0], [2.0, 4.0]]), np.eye(2)) is None


def test_a_stacks_solves_are_each_matrixs_own_guarded_or_not():
    rng = np.random.default_rng(10)
    A = rng.normal(size=(7, 12, 12))
    A[3] = 0.0  # singular: NaN in its place, the others as alone
    B = rng.normal(size=(7, 12, 1))
    guarded = solve_squares(A, B)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        unguarded = solve_squares_unguarded(A, B)
    np.testing.assert_array_equal(unguarded, guarded)
    assert np.isnan(guarded[3]).all()
    for i in (0, 1, 2, 4, 5, 6):
        assert np.array_equal(guarded[i], np.linalg.solve(A[i], B[i]))


def _vectors(seed: int):
    rng = np.random.default_rng(seed)
    for size in (1, 2, 3, 9, 40, 64, 65, 300):
        for _ in range(20):
            v = rng.normal(size=size) * 10.0 ** rng.integers(-300, 300)
            yield v
            special = v.copy()
            special[rng.integers(0, size)] = rng.choice([np.nan, np.inf, -np.inf, -0.0, 0.0])
            yield special
            if size > 1:
                special = special.copy()
                special[rng.integers(0, size)] = rng.choice([np.nan, np.inf, -np.inf])
                yield special
            yield v[::2]  # a strided view


def _same_float(a: float, b: float) -> bool:
    return (a != a and b != b) or (a == b and np.signbit(a) == np.signbit(b))


def test_reductions_are_numpys():
    from graspforce.solver.linalg import abs_max, amax, amin

    count = 0
    for v in _vectors(2):
        assert _same_float(abs_max(v), float(np.abs(v).max())), v
        assert _same_float(amax(v), float(v.max())), v
        assert _same_float(amin(v), float(v.min())), v
        count += 1
    assert count > 400
    for zeros in ([-0.0, 0.0], [0.0, -0.0], [-0.0, 1.0, 0.0]):  # which zero numpy keeps
        v = np.array(zeros)
        assert _same_float(amax(-np.abs(v)), float((-np.abs(v)).max()))
        assert _same_float(amin(np.abs(v)), float(np.abs(v).min())) and _same_float(amin(v), float(v.min()))
        assert _same_float(amax(v[:2]), float(v[:2].max()))
    assert abs_max(np.zeros(0)) == 0.0
    grid = np.array([[1.0, -7.0], [3.0, 2.0]])  # not 1-D: numpy's own reduction over every entry
    assert abs_max(grid) == 7.0 and amax(grid) == 3.0 and amin(grid) == -7.0
