"""conic.elastic: the least uniform relaxation that makes a cone program's rows feasible, worked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from graspforce.solver.conic.elastic import elastic_violation

# x (1,): x >= 3 (nonneg row -x + s = -3) and |x| <= 1 (soc rows s = (1, x))
A = np.array([[-1.0], [0.0], [-1.0]])
b = np.array([-3.0, 1.0, 0.0])
CONES = [("nonneg", 1), ("soc", 2)]


def test_two_rows_that_miss_each_other_by_two_need_one_each():
    # x - 3 + v >= 0 and 1 + v >= |x|: the least v is at x = 3 - v = 1 + v, so v = 1
    assert elastic_violation(A, b, CONES, 1.0) == pytest.approx(1.0, abs=1e-7)


def test_a_fixed_variable_is_held_at_zero():
    # x = 0: the first row needs v = 3, the cone none
    assert elastic_violation(A, b, CONES, 1.0, fixed=(0,)) == pytest.approx(3.0, abs=1e-7)


def test_feasible_rows_need_nothing_and_equalities_are_kept():
    # x = 2 exactly (a zero row), x >= 1: feasible, v* = 0; x = 2 with |x| <= 1: the cone needs 1
    eq = np.array([[1.0]]), np.array([2.0])
    assert elastic_violation(np.vstack((eq[0], [[-1.0]])), np.concatenate((eq[1], [-1.0])),
                             [("zero", 1), ("nonneg", 1)], 1.0) == pytest.approx(0.0, abs=1e-7)
    assert elastic_violation(np.vstack((eq[0], [[0.0], [-1.0]])), np.concatenate((eq[1], [1.0, 0.0])),
                             [("zero", 1), ("soc", 2)], 1.0) == pytest.approx(1.0, abs=1e-7)
