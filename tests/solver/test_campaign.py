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


def test_a_loose_cap_that_misleads_the_reference_is_told_apart(monkeypatch):
    """Seed 173413: with its 5.8e5 N max_normal_force over forces of about 1 N, the independent statement stops 3.9e-6
    below the optimum (6.8e-7 N off the fh2 condition) with status optimal; without the cap, which no optimum comes
    near, it reaches ours to 6e-10. That is the reference's shortfall; a claim 1.5e-4 above it still disagrees."""
    import tests.campaign as campaign

    assert check(173413, Settings()) == ("reference inaccurate", [])
    answer = campaign.run_item

    def claiming_more(*args, **kwargs):
        item = answer(*args, **kwargs)
        item["result"]["objective_value"] *= 1 + 1.5e-4
        return item

    monkeypatch.setattr(campaign, "run_item", claiming_more)
    kind, problems = check(173413, Settings())
    assert kind == "compared" and problems


def test_a_reference_above_forces_it_accepts_is_told_apart(monkeypatch):
    """Seed 222756: three contacts (soft finger, line, point) at one point, held by forces of 4,400 N against a load of
    0.7 N; cvxpy's Clarabel stops at a min_torque of 933437.06 with status optimal, where our forces, which satisfy
    every constraint of the independent statement, give 933331.28 (SCS reaches 933331.09). Forces that break a
    friction set or the fh2 condition, claiming the same lower optimum, still disagree."""
    import numpy as np

    import tests.campaign as campaign

    assert check(222756, Settings()) == ("reference inaccurate", [])
    answer = campaign.run_item
    for part in ("friction", "fh2"):
        def breaking(*args, **kwargs):
            item = answer(*args, **kwargs)
            f = np.array(item["result"]["contact_forces"], dtype=float)
            if part == "friction":
                f[9] = -1e-3 * np.max(np.abs(f))  # the point contact pulls
            else:
                f[:4] *= 1 + 1e-6  # the soft finger leaves the fh2 condition (and the balance)
            item["result"]["contact_forces"] = f.tolist()
            return item

        monkeypatch.setattr(campaign, "run_item", breaking)
        kind, problems = check(222756, Settings())
        assert kind == "compared" and problems, part


def test_a_reference_calling_a_feasible_statement_infeasible_is_told_apart(monkeypatch):
    """Seed 241390: cvxpy's Clarabel (and ECOS) call the statement infeasible where our optimal forces satisfy every
    one of its constraints to 6e-13 (SCS reaches our optimum). Forces that break a friction set, claimed optimal,
    still disagree."""
    import numpy as np

    import tests.campaign as campaign

    assert check(241390, Settings()) == ("reference inaccurate", [])
    answer = campaign.run_item

    def breaking(*args, **kwargs):
        item = answer(*args, **kwargs)
        f = np.array(item["result"]["contact_forces"], dtype=float)
        f[0] = -1e-3 * np.max(np.abs(f))  # the first (point) contact pulls
        item["result"]["contact_forces"] = f.tolist()
        return item

    monkeypatch.setattr(campaign, "run_item", breaking)
    kind, problems = check(241390, Settings())
    assert kind == "compared" and problems


def test_pyramid_margins_are_compared_to_the_force_bound_they_grow_to(monkeypatch):
    """Seed 180707: a max_margin pyramid request capped at 8.16 N whose best margin is zero; qpsolvers' Clarabel stops
    6.0e-9 N below it (7e-10 of the cap), within 1e-9 of the cap as the exact cones' margins are judged. A claim
    1e-8 of the cap higher still disagrees."""
    import tests.campaign as campaign

    assert check(180707, Settings()) == ("compared (pyramid, every QP backend)", [])
    answer = campaign.run_item

    def claiming_more(*args, **kwargs):
        item = answer(*args, **kwargs)
        if item["ok"] and args[1]["options"].get("solver") == "auto":
            item["result"]["objective_value"] += 1e-8 * args[1]["options"]["max_normal_force"]
        return item

    monkeypatch.setattr(campaign, "run_item", claiming_more)
    kind, problems = check(180707, Settings())
    assert kind == "compared (pyramid, every QP backend)" and problems
