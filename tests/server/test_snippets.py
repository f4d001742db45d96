"""The snippets of docs/library.md and the README's ranking example, run as written against a served instance, their
printed numbers checked against independent statements (cvxpy references, hand-solved forces)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fig2_dexterous
from tests.api.test_docs import ROOT, python_snippets, run_snippet
from tests.helpers import grasp_of
from tests.reference_quality import reference_closure_margin, reference_task_resistance
from tests.reference_socp import reference_solve


@pytest.fixture(scope="module")
def outputs(server, monkeypatch_module):
    monkeypatch_module.setenv("GRASPFORCE_URL", f"http://127.0.0.1:{server}")
    namespace: dict = {}
    return [run_snippet(code, f"library.md[{i}]", namespace).splitlines()
            for i, code in enumerate(python_snippets(ROOT / "docs" / "library.md"))]


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def test_documents_snippet_is_the_reference_optimum(outputs):
    kind, objective, margin = outputs[0]
    assert kind == "dexterous optimal"
    doc = fig2_dexterous()
    wrench = np.array([0.0, 0.0, -1.962, 0.0, 0.0, 0.0])
    status, value, _ = reference_solve(grasp_of(doc), wrench, objective="min_torque", min_margin=0.05)
    assert status == "optimal"
    assert float(objective.split(":")[1]) == pytest.approx(value, rel=1e-7)
    # min torque pushes every fingertip to its friction limit; the requested margin is what stops it
    assert float(margin.split(":")[1]) == pytest.approx(0.05, abs=1e-6)


def test_request_error_snippet_names_the_field(outputs):
    (line,) = outputs[1]
    assert line == "422 wrench - must be 6 numbers [fx, fy, fz, mx, my, mz] [N, N·m], not 3"


def test_client_snippet_answers_each_load_and_refuses_the_bad_one(outputs):
    lines = outputs[2]
    assert len(lines) == 5
    grasp = grasp_of(fig2_dexterous())
    for i, load in enumerate((0.5, 1.0, 2.0, 4.0)):
        index, status, value = lines[i].split()
        assert (int(index), status) == (i, "optimal")
        _, expected, _ = reference_solve(grasp, np.array([0.0, 0.0, -load, 0.0, 0.0, 0.0]), objective="min_torque")
        assert float(value) == pytest.approx(expected, rel=1e-5)  # printed to 6 digits
    assert lines[4] == "4 refused: wrench"


def test_typed_snippet_is_the_hand_solved_jaw_grasp(outputs):
    kind, forces, jaws = outputs[3]
    weight, mu = 2.0, 0.5
    assert kind.startswith("intermediate optimal")
    f = np.array(eval(forces.split(":", 1)[1]))
    # each jaw: half the weight along t1 = z, and the least squeeze that friction allows, weight / (2 mu)
    np.testing.assert_allclose(f, [weight / (2 * mu), weight / 2, 0.0] * 2, atol=1e-6)
    np.testing.assert_allclose(eval(jaws.split(":", 1)[1]), [weight / (2 * mu)] * 2, atol=1e-6)


def test_readme_ranking_snippet_names_the_candidate_that_holds_most(server):
    code = python_snippets(ROOT / "README.md", "## Ranking grasps")[0]
    code = code.replace("http://127.0.0.1:8000", f"http://127.0.0.1:{server}")
    (line,) = run_snippet(code, "README.md").splitlines()
    found = re.match(r"best candidate: (\d) holds ([\d.]+) N along gravity \(epsilon ([-\d.]+)\)", line)
    assert found, line
    best, holds = int(found.group(1)), float(found.group(2))
    # the independent statement of the task resistance, for every candidate: the printed one holds the most
    task = np.array([0, 0, -1, 0, 0, 0], dtype=float)
    grasps = [grasp_of(make()) for make in PAPER_GRASPS.values()]
    values = [reference_task_resistance(g, task, max_normal_force=5.0)[1] or 0.0 for g in grasps]
    closed = [i for i, g in enumerate(grasps) if g.W.shape and (reference_closure_margin(g) or 0.0) > 1e-7]
    assert best in closed
    assert holds == pytest.approx(values[best], abs=0.006)
    assert values[best] >= max(values[i] for i in closed) - 1e-6
