"""The random campaign (tests/campaign.py, `make campaign`) on fixed seeds, so that it runs and agrees here too."""

import pytest

from graspforce.app.config import Settings
from graspforce.schemas.requests import GraspRequest
from graspforce.schemas.to_solver import to_grasp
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


def _reference_failing(monkeypatch, change, when=lambda kwargs: True):
    """The campaign's reference_solve with its result changed by ``change`` on the calls whose keywords ``when``
    accepts: a statement failing as the cvxpy statement did on the seeds below, before its fh2 condition had rows of
    unit scale (tests.reference_socp._fh2_held); the calls the excuses make stay the real statement's."""
    import tests.campaign as campaign

    real = campaign.reference_solve

    def reference(*args, **kwargs):
        result = real(*args, **kwargs)
        return change(result) if when(kwargs) else result

    monkeypatch.setattr(campaign, "reference_solve", reference)


def test_a_reference_of_unit_rows_reaches_an_optimum_of_small_forces():
    """Seed 279994: no load, a minimum friction margin of 1.4e-3 N, contact stiffness spanning 1e3 and line and plane
    contacts with levers of 1 cm; the optimum holds forces of 0.01 N. The statement with free multipliers for the fh2
    condition and moment rows as they are stopped 2.4e-5 below our certified optimum, its forces 1e-7 off the fh2
    condition and their margins 1.6e-5 short; of unit rows (tests.reference_socp) it agrees to 3e-8, its optimum
    above ours."""
    assert check(279994, Settings()) == ("compared (optimal)", [])


def test_a_loose_cap_that_misleads_the_reference_is_told_apart(monkeypatch):
    """Seed 173413: with its 5.8e5 N max_normal_force over forces of about 1 N, the statement with free multipliers
    stopped 3.9e-6 below the optimum (6.8e-7 N off the fh2 condition) with status optimal; without the cap, which no
    optimum comes near, it reached ours to 6e-10. The statement of unit rows reaches ours with the cap. A reference
    failing as the old one did is told apart (the statement without the cap reaches ours); a claim 1.5e-4 above
    ours still disagrees."""
    import tests.campaign as campaign

    assert check(173413, Settings()) == ("compared (optimal)", [])
    _reference_failing(monkeypatch, lambda r: (r[0], r[1] * (1 - 3.9e-6), r[2]), when=lambda kw: "max_normal" in kw)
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
    0.7 N; cvxpy's Clarabel, on the statement with free multipliers, stopped at a min_torque of 933437.06 with status
    optimal, where our forces, which satisfy every constraint of the independent statement, give 933331.28 (SCS
    reached 933331.09). The statement of unit rows reaches ours. A reference stopping as high as the old one did is
    told apart; forces that break a friction set or the fh2 condition, claiming the same lower optimum, still
    disagree."""
    import numpy as np

    import tests.campaign as campaign

    assert check(222756, Settings()) == ("compared (optimal)", [])
    _reference_failing(monkeypatch, lambda r: (r[0], r[1] * 933437.06 / 933331.28, r[2]))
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
    """Seed 241390: cvxpy's Clarabel (and ECOS) called the statement infeasible where our optimal forces satisfy every
    one of its constraints to 6e-13 (SCS reached our optimum); that was the statement with free multipliers, and the
    statement of unit rows reaches ours. A reference calling it infeasible as the old one did is told apart; forces
    that break a friction set, claimed optimal, still disagree."""
    import numpy as np

    import tests.campaign as campaign

    assert check(241390, Settings()) == ("compared (optimal)", [])
    _reference_failing(monkeypatch, lambda r: ("infeasible", None, None))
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


def test_a_feasibility_check_of_tiny_margins_on_huge_forces_finishes():
    """Seed 294541: a minimum friction margin of 0.077 N that only forces of 1.7e6 N reach (a load of 1.5 N). Both
    statements call it infeasible; our certified forces meet every one of its constraints to 1e-11 of their size, but
    their corner margins are 4e-8 of it, where the check's Clarabel solve ends inaccurate at any tolerance and proves
    nothing. ECOS finishes it (tests.reference_socp.violation_at), so the disagreement is the reference's. The grasp
    is feasible indeed: asked for a margin 1e-4 higher, the service holds every margin above the one asked here, at
    forces that meet the statement's constraints to 1e-8 of their size."""
    import copy

    import numpy as np

    from graspforce.app.services import run_item
    from tests.campaign import draw
    from tests.reference_socp import violation_at

    assert check(294541, Settings()) == ("reference inaccurate", [])
    doc, reference = draw(294541)
    higher = copy.deepcopy(doc)
    higher["options"]["min_friction_margin"] *= 1 + 1e-4
    result = run_item("optimize", higher, Settings())["result"]
    assert result["status"] == "optimal"
    assert min(c["friction_margin"] for c in result["contacts"]) >= reference["min_margin"]
    grasp = to_grasp(GraspRequest.model_validate(doc))
    assert violation_at(grasp, np.array(doc["wrench"]), result["contact_forces"], **reference) <= 1e-8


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
