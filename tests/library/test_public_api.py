"""The library API: graspforce.analyze/optimize/quality give the HTTP endpoints' documents, and refuse what they refuse.

The HTTP side is the real application (TestClient); the library side is the public namespace only.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import orjson
import pytest
from fastapi.testclient import TestClient

import graspforce
from graspforce.app.main import app
from graspforce.schemas.examples import REQUEST_EXAMPLES, fig2_dexterous, fig4_power
from graspforce.solver import analyze as analyze_grasp
from graspforce.solver.errors import InvalidOptionsError
from tests.helpers import without_timings
from graspforce.solver.optimize import FrictionCone, Objective, OptimizeOptions, optimize as optimize_analysis

OPERATIONS = {"analyze": graspforce.analyze, "optimize": graspforce.optimize, "quality": graspforce.quality}


@pytest.fixture(scope="module")
def http():
    with TestClient(app) as c:
        yield c


def request_for(operation: str, make) -> dict:
    doc = make()
    if operation != "optimize":
        doc.pop("options", None)
    if operation == "quality":
        doc["options"] = {"quality": {"task_wrenches": [[0, 0, -1, 0, 0, 0]]}}
    return doc


@pytest.mark.parametrize("operation", sorted(OPERATIONS))
@pytest.mark.parametrize("example", sorted(REQUEST_EXAMPLES))
def test_library_answer_is_the_http_answer_byte_for_byte(http, operation, example):
    body = request_for(operation, REQUEST_EXAMPLES[example])
    response = http.post(f"/v1/{operation}", content=orjson.dumps(body), headers={"content-type": "application/json"})
    assert response.status_code == 200, response.text
    answer = OPERATIONS[operation](body)
    assert orjson.dumps(without_timings(answer)) == orjson.dumps(without_timings(orjson.loads(response.content)))
    # plain Python values: the standard library's json can write the answer too
    import json
    json.dumps(answer)


def test_json_text_bytes_and_dict_give_the_same_answer():
    body = fig2_dexterous()
    answers = [graspforce.optimize(body), graspforce.optimize(orjson.dumps(body)),
               graspforce.optimize(orjson.dumps(body).decode())]
    assert len({orjson.dumps(without_timings(a)) for a in answers}) == 1


def test_numpy_arrays_in_a_request_are_taken_as_their_values():
    body = fig2_dexterous()
    with_arrays = fig2_dexterous()
    with_arrays["wrench"] = np.array(with_arrays["wrench"])
    assert without_timings(graspforce.optimize(with_arrays)) == without_timings(graspforce.optimize(body))


HOSTILE = {
    "short wrench": lambda d: d.update(wrench=[0, 0, -1, 0, 0]),
    "string objective typo": lambda d: d["options"].update(objective="min_torq"),
    "unknown contact model": lambda d: d["contacts"][1].update(model="sticky"),
    "negative mu": lambda d: d["contacts"][0].update(mu=-1),
    "unknown finger": lambda d: d["contacts"][2].update(finger="pinky"),
    "zero normal": lambda d: d["contacts"][0].update(normal=[0, 0, 0]),
    "unknown solver": lambda d: d["options"].update(solver="nope"),
    "extra field": lambda d: d.update(colour="red"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_refused_request_raises_request_error_with_the_http_errors(http, case):
    body = fig2_dexterous()
    HOSTILE[case](body)
    response = http.post("/v1/optimize", content=orjson.dumps(body), headers={"content-type": "application/json"})
    assert response.status_code == 422
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.optimize(body)
    assert caught.value.status == 422
    assert caught.value.errors == response.json()["errors"]
    assert caught.value.errors and all(e["field"] and e["message"] for e in caught.value.errors)


def test_bad_json_text_is_a_request_error():
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.analyze(b'{"contacts": [')
    assert caught.value.status == 422 and caught.value.errors[0]["field"] == "$"


def test_a_request_that_is_not_a_document_is_a_type_error():
    with pytest.raises(TypeError, match="dict or JSON text"):
        graspforce.optimize([1, 2, 3])


def test_limits_bound_library_calls_too():
    body = fig2_dexterous()
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.optimize(body, limits=graspforce.RequestLimits(max_contacts=2))
    assert caught.value.errors[0]["field"] == "contacts"


def _modules_loaded_by(code: str, modules: tuple[str, ...]) -> list[str]:
    """Which of ``modules`` a fresh interpreter has imported after running ``code``."""
    probe = f"import sys\n{code}\nprint(','.join(m for m in {modules!r} if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return [m for m in result.stdout.strip().split(",") if m]


def test_import_graspforce_loads_no_web_framework():
    code = "import graspforce\nfrom graspforce.schemas.examples import fig2_dexterous\ngraspforce.optimize(fig2_dexterous())"
    assert _modules_loaded_by(code, ("fastapi", "starlette", "uvicorn", "pydantic_settings", "httpx")) == []


def test_joint_chain_answers_load_no_hand_model_machinery():
    # `graspforce run` imports the services before it forks its workers; model hands and scenes load with the first
    # of them
    code = ("import graspforce.app.services\nimport graspforce\nfrom graspforce.schemas.examples import fig2_dexterous\n"
            "graspforce.optimize(fig2_dexterous())")
    assert _modules_loaded_by(code, ("graspforce.solver.hand_models", "graspforce.solver.hand_models.scene",
                                     "mujoco", "pinocchio")) == []


def test_public_names_load_on_first_use_and_the_command_line_loads_the_solver_only_to_run():
    # a bare import, and the command line with its engines: the solver loads when a run's pool is about to fork its
    # workers (app.worker_start), not for a usage error or `graspforce serve`
    code = "import graspforce, graspforce.app.cli, graspforce.app.engines"
    assert _modules_loaded_by(code, ("graspforce.solver", "scipy", "pydantic", "qpsolvers")) == []
    for name in graspforce.__all__:
        assert getattr(graspforce, name) is not None
    assert set(graspforce.__all__) <= set(dir(graspforce))
    with pytest.raises(AttributeError, match="no_such_name"):
        graspforce.no_such_name


# --- the typed layer: string options are their enums, unknown strings are refused by name ---------------------------

def _analysis_and_wrench(make=fig2_dexterous):
    from graspforce.app.services import request_analysis
    from graspforce.schemas.requests import GraspRequest

    doc = make()
    return request_analysis(GraspRequest.model_validate(doc), graspforce.RequestLimits()), np.asarray(doc["wrench"])


@pytest.mark.parametrize("objective", [o.value for o in Objective])
def test_string_objective_is_the_enum_and_the_http_answer(objective):
    analysis, wrench = _analysis_and_wrench()
    extra = {"max_normal_force": 10.0} if objective == "max_margin" else {}
    by_string = optimize_analysis(analysis, wrench, OptimizeOptions(objective=objective, **extra))
    by_enum = optimize_analysis(analysis, wrench, OptimizeOptions(objective=Objective(objective), **extra))
    body = fig2_dexterous()
    body["options"] = {"objective": objective, **extra}
    document = graspforce.optimize(body)
    assert by_string.status.value == by_enum.status.value == document["status"] == "optimal"
    assert by_string.objective_value == by_enum.objective_value == document["objective_value"]
    # the value is the objective's own definition, computed here from the answer's forces and torques
    tau = np.asarray(document["joint_torques"])
    f = np.concatenate([c["force"] for c in document["contacts"]])
    expected = {"min_torque": float(tau @ tau), "min_force": float(f @ f),
                "max_margin": min(c["friction_margin"] for c in document["contacts"])}[objective]
    # max_margin reports the best margin t*; its (least-squares) force keeps t* - 1e-6 x max(t*, F_ref) at least
    tolerance = 1e-6 * 10.0 * (1 + 1e-5) if objective == "max_margin" else 1e-9 * abs(expected)
    assert document["objective_value"] == pytest.approx(expected, abs=tolerance + 1e-12)


def test_unknown_option_strings_are_refused_naming_the_allowed_values():
    with pytest.raises(InvalidOptionsError, match="'min_torque', 'min_force' or 'max_margin'") as caught:
        OptimizeOptions(objective="min_torq")
    assert caught.value.field == "options.objective"
    with pytest.raises(InvalidOptionsError, match="'exact' or 'pyramid'"):
        OptimizeOptions(friction_cone="pyramids")
    with pytest.raises(InvalidOptionsError, match="'auto', 'reduced' or 'full'"):
        OptimizeOptions(formulation="dense")
    assert OptimizeOptions(friction_cone="pyramid").friction_cone is FrictionCone.PYRAMID


def test_contact_model_and_joint_type_strings_are_their_enums():
    from graspforce.solver import Contact, ContactModel, Joint, JointType

    e = np.eye(3)
    contact = Contact("c", "point_friction", e[0], e[2], e[0], e[1], mu=0.5)
    assert contact.model is ContactModel.POINT_FRICTION and contact.size == 3
    with pytest.raises(InvalidOptionsError, match="'point_frictionless'"):
        Contact("c", "pointy", e[0], e[2], e[0], e[1])
    assert Joint("j", "revolute", e[2], e[0]).type is JointType.REVOLUTE
    with pytest.raises(InvalidOptionsError, match="'revolute' or 'prismatic'"):
        Joint("j", "hinge", e[2], e[0])


def test_power_grasp_through_the_typed_layer_matches_the_document():
    analysis, wrench = _analysis_and_wrench(fig4_power)
    assert analyze_grasp(analysis.grasp).grasp_type.value == graspforce.analyze(fig4_power())["grasp_type"]


def test_without_the_solvers_extra_cvxpy_is_a_refusal_listing_the_installed_solvers(monkeypatch):
    from graspforce.solver.optimize import cvxpy_

    monkeypatch.setattr(cvxpy_, "available", lambda: False)
    body = fig2_dexterous()
    body["options"]["solver"] = "cvxpy"
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.optimize(body)
    assert caught.value.errors[0]["field"] == "options.solver"
    assert "available: auto, clarabel" in caught.value.errors[0]["message"]
    body["options"]["solver"] = "auto"
    assert graspforce.optimize(body)["status"] == "optimal"
