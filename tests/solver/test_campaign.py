"""The random campaign (tests/campaign.py, `make campaign`) on fixed seeds, so that it runs and agrees here too."""

import pytest

from app.config import Settings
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
