"""The paper's three figures reproduce Table 1 (Zhang & Gruver 1996) exactly."""

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS
from tests.helpers import analysis_of

# figure -> (n, m, Nc, dim p1, dim p2, dim h1, dim h2, grasp type)
TABLE_1 = {
    "fig2_dexterous": (9, 9, 6, 6, 0, 3, 0, "dexterous"),
    "fig3_intermediate": (13, 9, 2, 2, 4, 7, 0, "intermediate"),
    "fig4_power": (14, 8, 0, 0, 6, 8, 0, "power"),
}


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_table_1(name):
    a = analysis_of(PAPER_GRASPS[name]())
    n, m, nc, p1, p2, h1, h2, kind = TABLE_1[name]
    assert (a.n, a.m, a.connectivity) == (n, m, nc)
    assert a.dims == {"active": p1, "passive": p2, "controllable_internal": h1, "uncontrollable_internal": h2}
    assert a.grasp_type.value == kind
    # Table 1 assumes A full rank, Ni = 0, Nr = 0
    assert a.indeterminacy == 0 and a.redundancy == 0 and a.rank_A == min(a.n, 6 + a.m)


def test_table_1_closed_forms():
    """Table 1's closed forms in n, m and Nc for the three figures."""
    for name, (n, m, nc, *_rest) in TABLE_1.items():
        d = analysis_of(PAPER_GRASPS[name]()).dims
        if nc == 6:
            expected = (6, 0, n - 6, 0)
        elif nc == 0:
            expected = (0, 6, m, n - m - 6)
        else:
            expected = (nc, 6 - nc, n - 6, 0)
        assert (d["active"], d["passive"], d["controllable_internal"], d["uncontrollable_internal"]) == expected


def test_fig2_active_force_resists_any_wrench():
    """Dexterous grasp: Gamma_p1 maps onto all of R^6 through W, and J^T is one-to-one on it."""
    a = analysis_of(PAPER_GRASPS["fig2_dexterous"]())
    B = a.bases["active"]
    assert np.linalg.matrix_rank(a.grasp.W @ B) == 6
    assert np.linalg.matrix_rank(a.grasp.J.T @ B) == 6


def test_fig4_palm_carries_load_passively():
    """Power grasp: the passive subspace alone balances every wrench, and J^T kills it."""
    a = analysis_of(PAPER_GRASPS["fig4_power"]())
    B = a.bases["passive"]
    assert np.linalg.matrix_rank(a.grasp.W @ B) == 6
    assert np.linalg.norm(a.grasp.J.T @ B) < 1e-12
