"""A random campaign on fresh seeds: the service's optimize answers against the independent cvxpy statement.

Each seed draws a grasp (a random hand with palm contacts, prismatic joints and singular configurations, or mixed-model
fingertips moved rigidly) and a request around it: a load or none, an objective, minimum and maximum normal forces
(loose caps included), torque limits, couplings S, contact stiffness, a nominal fh2; every tenth seed also asks for
pyramids, answered by each QP backend. An answer disagrees when its status differs from the reference's, or an
optimum differs by more than 1e-6 relative (unbalanceable answers are the analysis' rank test: not compared). A 5xx
error is always a failure.

The test suite runs fixed seeds of the same kinds; this looks for what those miss (it found unloaded squeezes,
loose caps and pyramid retries answered wrong or solver_error). Run: make campaign [SEEDS=300 START=...]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from collections import Counter

import cvxpy as cp
import numpy as np

from graspforce.app.config import Settings
from graspforce.app.services import run_item
from graspforce.schemas.to_solver import to_grasp, to_metric
from graspforce.schemas.examples import fingertip_grasp
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.contacts import ContactModel
from graspforce.solver.optimize.problem import nominal_uncontrollable
from tests.helpers import random_rotation, transform_document
from tests.random_grasps import MODELS, random_document
from tests.reference_socp import reference_solve, violation_at

OBJECTIVES = ("min_torque", "min_force", "max_margin")
PYRAMID_SOLVERS = ("auto", "clarabel", "highs", "scs", "ecos")
VALUE_RTOL, VALUE_ATOL = 1e-6, 1e-9


def random_grasp(seed: int, rng: np.random.Generator) -> dict:
    """A seed's grasp: a random hand (every third seed) or two to six mixed-model fingertips moved rigidly."""
    if seed % 3 == 0:
        return random_document(rng)
    k = int(rng.integers(2, 7))
    models = [MODELS[i] for i in rng.integers(0, len(MODELS), size=k)]
    doc = fingertip_grasp(k, mu=float(rng.uniform(0.2, 1.2)), models=models)
    return transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3))


def draw_couplings_and_limits(rng: np.random.Generator, doc: dict, options: dict, reference: dict) -> None:
    """Couplings S for a third of the hands with two joints or more, then torque limits for a third of the grasps
    with actuators, into ``doc``, ``options`` and ``reference``."""
    m = sum(len(f["joints"]) for f in doc["hand"]["fingers"])
    actuators = m
    if m >= 2 and rng.random() < 0.3:
        actuators = int(rng.integers(1, m + 1))
        S = rng.normal(size=(m, actuators)) * (rng.random((m, actuators)) < 0.6)
        doc["hand"]["couplings"] = {"actuators": [f"a{i}" for i in range(actuators)], "S": S.tolist()}
    if actuators and rng.random() < 0.3:
        options["torque_limits"] = reference["torque_limits"] = list(rng.uniform(0.05, 3.0, size=actuators))


def draw_stiffness(rng: np.random.Generator, doc: dict, reference: dict) -> None:
    """Contact stiffness over three decades for a third of the grasps, and the metric's diagonal for the reference."""
    if rng.random() < 0.3:
        stiffness = []
        for contact in doc["contacts"]:
            contact["stiffness"] = list(10 ** rng.uniform(2, 5, size=ContactModel(contact["model"]).size))
            stiffness += contact["stiffness"]
        reference["compliance"] = 1.0 / np.array(stiffness)


def draw(seed: int) -> tuple[dict, dict]:
    """(request document, reference keywords) of one seed."""
    rng = np.random.default_rng(seed)
    doc = random_grasp(seed, rng)
    loaded = rng.random() < 0.85
    doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3))) * loaded)
    objective = OBJECTIVES[seed % 3]
    options, reference = {"objective": objective}, {"objective": objective}
    draw_couplings_and_limits(rng, doc, options, reference)
    if rng.random() < 0.3:
        options["min_normal_force"] = reference["min_normal"] = float(rng.uniform(0, 0.5))
    if rng.random() < 0.2:
        options["min_friction_margin"] = reference["min_margin"] = float(rng.uniform(0, 0.1))
    if objective == "max_margin" or rng.random() < 0.3:  # loose caps too, up to 1e6 N, except for max_margin
        exponent = rng.uniform(0.3, 1.5 if objective == "max_margin" else 6.0)
        options["max_normal_force"] = reference["max_normal"] = float(10 ** exponent)
    draw_stiffness(rng, doc, reference)
    if rng.random() < 0.1:
        options["friction_cone"] = "pyramid"
    doc["options"] = options
    return doc, reference


def validated(seed: int, doc: dict, reference: dict, model=GraspRequest) -> tuple[dict, dict, object] | None:
    """(request document, reference keywords, grasp) of a seed's draw read by the request ``model``, with the nominal
    fh2 a third of the grasps with uncontrollable internal forces ask for; None for an invalid draw (the service
    answers it 4xx; the API tests cover that)."""
    try:
        request_model = model.model_validate(doc)
        grasp = to_grasp(request_model)
        analysis = analyze(grasp, metric=to_metric(request_model))
    except Exception:
        return None
    h2 = analysis.dims["uncontrollable_internal"]
    rng = np.random.default_rng(seed + 1)
    if h2 and rng.random() < 0.3:
        coefficients = list(rng.normal(0, 0.3, size=h2))
        doc["options"]["uncontrollable_internal"] = coefficients
        reference["fh2_nominal"] = nominal_uncontrollable(analysis, coefficients)
    return doc, reference, grasp


def request(seed: int) -> tuple[dict, dict, object] | None:
    """validated() of the seed's draw."""
    return validated(seed, *draw(seed))


def check(seed: int, settings: Settings) -> tuple[str, list[str]]:
    """(what the seed came to: compared | unbalanceable | rejected, what disagrees: empty when nothing)."""
    drawn = request(seed)
    if drawn is None:
        return "rejected", []
    doc, reference, grasp = drawn
    pyramid = doc["options"].get("friction_cone") == "pyramid"
    solvers = PYRAMID_SOLVERS if pyramid else ("auto",)
    answers = {}
    for solver in solvers:
        item = copy.deepcopy(doc)
        item["options"]["solver"] = solver
        answer = run_item("optimize", item, settings)
        if not answer["ok"]:
            if answer["error"]["status"] >= 500:
                return "compared", [f"{seed} {solver}: {answer['error']['status']} {answer['error'].get('detail')}"]
            return "rejected", []
        answers[solver] = answer["result"]
    problems = []
    if pyramid:  # the QP backends against each other (the cvxpy statement has exact cones only)
        base = answers["auto"]
        # every objective by value: max_margin's objective_value is the pyramid margin maximized, a unique optimum
        for solver, result in answers.items():
            if result["status"] != base["status"]:
                problems.append(f"{seed} pyramid {solver}: {result['status']} against auto's {base['status']} "
                                f"({(result['message'] or base['message'] or '')[:120]})")
            elif result["status"] == "optimal" and not _close(result["objective_value"], base["objective_value"],
                                                                1e-5, _value_atol(doc)):
                problems.append(f"{seed} pyramid {solver}: {result['objective_value']!r} against auto's "
                                f"{base['objective_value']!r}")
        return "compared (pyramid, every QP backend)", problems
    result = answers["auto"]
    if result["status"] == "unbalanceable":
        return "unbalanceable", []
    try:
        status, value, _ = reference_solve(grasp, np.array(doc["wrench"], dtype=float), strict=True, **reference)
    except cp.error.SolverError:  # neither of cvxpy's solvers finished: no verdict
        return "reference failed", []
    if status == "optimal_inaccurate":  # cvxpy's solvers could not finish: no verdict (seen 17.7 against 22.66)
        return "reference inaccurate", []
    if result["status"] != status:
        if _reference_infeasible_at_a_feasible_point(grasp, doc, reference, result, status):
            return "reference inaccurate", []
        return "compared", [f"{seed}: {result['status']} against the reference's {status} "
                           f"({(result['message'] or '')[:160]})"]
    atol = _value_atol(doc)
    if status == "optimal" and not _close(result["objective_value"], value, VALUE_RTOL, atol):
        if _reference_stopped_short(grasp, doc, reference, result["objective_value"], value, atol) or \
                _loose_cap_misled_reference(grasp, doc, reference, result["objective_value"], value, atol) or \
                _reference_above_a_feasible_point(grasp, doc, reference, result, value):
            return "reference inaccurate", []
        return "compared", [f"{seed}: {doc['options']['objective']} {result['objective_value']!r} against the "
                           f"reference's {value!r}"]
    return f"compared ({status})", []


def _reference_stopped_short(grasp, doc: dict, reference: dict, ours: float, theirs: float, atol: float) -> bool:
    """A max_margin optimum above the reference's is the reference's shortfall, not ours, when the independent
    statement itself reaches ours: solved again with the margin's floor at ours (less the tolerance), it is feasible
    (seen: cvxpy's Clarabel stopping at 0.6380397 with status optimal, and reaching 0.6380408 with the floor). A
    margin below the reference's, or one the statement cannot reach, stays a disagreement."""
    if doc["options"]["objective"] != "max_margin" or ours <= theirs:
        return False
    floor = ours - (VALUE_RTOL * abs(ours) + atol)
    status, value, _ = reference_solve(grasp, np.array(doc["wrench"], dtype=float), strict=True,
                                       **{**reference, "min_margin": max(floor, reference.get("min_margin", 0.0))})
    return status == "optimal" and value is not None and _close(ours, value, VALUE_RTOL, atol)


#: A force whose every constraint of the independent statement holds to this, relative to its largest component,
#: counts as feasible there: the friction check's own SOCP is accurate to about 1e-10 (1e-8 where its tight solve
#: falls back to Clarabel's default tolerances), and a force that far off lowers a quadratic objective by about
#: twice as much, far below the 1e-6 that makes a disagreement.
FEASIBLE_RTOL = 1e-8


def _reference_above_a_feasible_point(grasp, doc: dict, reference: dict, result: dict, theirs: float) -> bool:
    """A min_force or min_torque optimum below the reference's proves the reference short when our forces satisfy
    the independent statement's own constraints (tests.reference_socp.violation_at, which shares nothing with the
    service): a minimum cannot lie above a feasible point. Seen, seed 222756: three contacts at one point, held by
    forces of 4,400 N against a load of 0.7 N, where cvxpy's Clarabel stopped at a min_torque of 933437.06 with status
    optimal, and SCS reached 933331.09 beside our 933331.28. An optimum above the reference's, or forces the statement
    refuses, stay a disagreement."""
    if doc["options"]["objective"] == "max_margin" or result["objective_value"] >= theirs:
        return False
    return _feasible_for_the_reference(grasp, doc, reference, result)


def _feasible_for_the_reference(grasp, doc: dict, reference: dict, result: dict) -> bool:
    """Whether our answer's forces satisfy every constraint of the independent statement to FEASIBLE_RTOL."""
    violation = violation_at(grasp, np.array(doc["wrench"], dtype=float), result["contact_forces"], **reference)
    return violation <= FEASIBLE_RTOL


def _reference_infeasible_at_a_feasible_point(grasp, doc: dict, reference: dict, result: dict, theirs: str) -> bool:
    """An optimal answer against the reference's "infeasible" is the reference's failure when our forces satisfy the
    independent statement's own constraints (violation_at, as above): a feasible point proves the problem feasible.
    Seen, seed 241390: six contacts (points, a line, two planes) under a minimum friction margin, held by forces of
    6,600 N; cvxpy's Clarabel and ECOS both call the statement infeasible, SCS reaches 100925868.41 beside our
    certified 100925869.23, and our forces satisfy every constraint to 6e-13. Forces the statement refuses, or any
    other pair of statuses, stay a disagreement."""
    if result["status"] != "optimal" or theirs != "infeasible":
        return False
    return _feasible_for_the_reference(grasp, doc, reference, result)


def _loose_cap_misled_reference(grasp, doc: dict, reference: dict, ours: float, theirs: float, atol: float) -> bool:
    """A min_force or min_torque optimum above the reference's is the reference's shortfall when the statement without
    its max_normal cap reaches ours at a point inside the cap: the capped feasible set lies inside the uncapped one,
    so that point is the capped optimum too (seen, seed 173413: a 5.8e5 N cap over forces of about 1 N left cvxpy's
    Clarabel 6.8e-7 N off the fh2 condition and 3.9e-6 below the optimum; without the cap it reaches ours to 6e-10).
    An optimum the statement cannot reach, or whose reach breaks the cap, stays a disagreement."""
    cap = reference.get("max_normal")
    if doc["options"]["objective"] == "max_margin" or cap is None or ours <= theirs:
        return False
    status, value, f = reference_solve(grasp, np.array(doc["wrench"], dtype=float), strict=True,
                                       **{key: v for key, v in reference.items() if key != "max_normal"})
    if status != "optimal" or value is None or f is None:
        return False
    inside = all(f[s.start] <= cap for s in grasp.contact_slices)
    return inside and _close(ours, value, VALUE_RTOL, atol)


def _value_atol(doc: dict) -> float:
    """The absolute part of an objective's tolerance: margins 1e-9 of the force bound they grow to (max_normal_force),
    squared objectives 1e-9 (exact cones and pyramids alike)."""
    if doc["options"]["objective"] == "max_margin":
        return VALUE_ATOL * doc["options"].get("max_normal_force", 1.0)
    return VALUE_ATOL


def _close(value: float, reference: float, rtol: float, atol: float = VALUE_ATOL) -> bool:
    return abs(value - reference) <= rtol * abs(reference) + atol


def run(check, name: str) -> int:
    """The command line of a campaign: ``check(seed, settings)`` -> (kind, disagreements) over --seeds seeds from
    --start, each disagreement printed as found, then the counts; exit status 1 when anything disagrees."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--start", type=int, default=None, help="first seed (default: from the clock)")
    parser.add_argument("--seeds", type=int, default=300)
    args = parser.parse_args()
    start = args.start if args.start is not None else int(time.time()) % 1_000_000 * 1000
    settings = Settings()
    problems: list[str] = []
    statuses: Counter = Counter()
    began = time.perf_counter()
    for seed in range(start, start + args.seeds):
        kind, found = check(seed, settings)
        statuses["disagree" if found else kind] += 1
        for line in found:
            print(line, flush=True)
        problems += found
    counts = ", ".join(f"{count} {kind}" for kind, count in sorted(statuses.items()))
    print(f"{name}: seeds {start}..{start + args.seeds - 1}: {counts}; {time.perf_counter() - began:.0f} s")
    return 1 if problems else 0


def main() -> int:
    return run(check, "campaign")


if __name__ == "__main__":
    sys.exit(main())
