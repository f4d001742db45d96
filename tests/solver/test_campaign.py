"""The random campaign (tests/campaign.py, `make campaign`) on fixed seeds, so that it runs and agrees here too."""

import pytest

from graspforce.app.config import Settings
from tests.campaign import check


@pytest.mark.parametrize("block", range(4))
def test_campaign_seeds_agree_with_the_reference(block):
    settings = Settings()
    kinds, problems = set(), []
    for seed in range(block * 15, block * 15 + 15):
        kind, found = check(seed, settings)
        kinds.add(kind)
        problems += found
    assert not problems
    assert any(kind.startswith("compared") for kind in kinds)


@pytest.mark.parametrize("seed", [5000321, 5000699, 5001076, 5001641, 7000519, 9100219])
def test_seeds_the_campaign_found_wrong_agree_now(seed):
    """max_margin optima 1e-6 to 4e-6 short of the true one behind a passing certificate (its gap was relative to
    1 with an objective of 2e-3), an f = 0 pyramid optimum, a pyramid retry whose one formulation failed, and an
    unloaded grasp whose internal forces (128 N, 300x its minimum normal force) balance to 2e-13 of them (its
    equilibrium residual was divided by the minimum normal force's floor: solver_error), and a pyramid QP that HiGHS
    worked on for minutes (it had no time limit)."""
    kind, problems = check(seed, Settings())
    assert kind.startswith("compared") and not problems
