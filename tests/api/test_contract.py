"""API.md's contract on the paper's grasps: every field, values checked against the solver."""

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS
from graspforce.schemas.responses import AnalyzeResponse, BatchResponse, OptimizeResponse
from graspforce.solver import analyze
from graspforce.solver.optimize import optimize
from tests.helpers import grasp_of

ANALYZE_FIELDS = {"n", "m", "ranks", "indeterminacy", "redundancy", "mobility", "connectivity", "grasp_type", "classes",
                  "subspaces", "matrices", "joint_names", "contact_slices", "components"}
OPTIMIZE_FIELDS = ANALYZE_FIELDS | {"status", "objective", "objective_value", "contact_forces", "contacts", "components",
                                    "joint_torques", "solver"}


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_analyze_fields_match_solver(client, name):
    doc = PAPER_GRASPS[name]()
    r = client.post("/v1/analyze", json=doc)
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    body = r.json()
    AnalyzeResponse.model_validate(body)
    assert ANALYZE_FIELDS <= set(body)
    a = analyze(grasp_of(doc))
    assert (body["n"], body["m"]) == (a.n, a.m)
    assert body["ranks"] == {"W": a.rank_W, "J": a.rank_J, "A": a.rank_A}
    assert (body["indeterminacy"], body["redundancy"], body["mobility"], body["connectivity"]) == \
        (a.indeterminacy, a.redundancy, a.mobility, a.connectivity)
    assert body["grasp_type"] == a.grasp_type.value and body["classes"] == a.classes
    for key, B in a.bases.items():
        sub = body["subspaces"][key]
        assert sub["dim"] == B.shape[1]
        basis = np.array(sub["basis"]).reshape(-1, a.n)
        assert np.allclose(basis @ basis.T, np.eye(B.shape[1]), atol=1e-9)  # orthonormal, one vector per entry
        assert np.allclose(basis, B.T)
    assert np.allclose(body["matrices"]["W"], a.grasp.W) and np.allclose(np.array(body["matrices"]["J"]).reshape(a.n, a.m), a.grasp.J)
    assert body["joint_names"] == [j["name"] for f in doc["hand"]["fingers"] for j in f["joints"]]
    starts = np.cumsum([0] + [s["size"] for s in body["contact_slices"]])[:-1]
    assert [s["start"] for s in body["contact_slices"]] == list(starts)
    assert [s["name"] for s in body["contact_slices"]] == [c["name"] for c in doc["contacts"]]
    assert body["components"] is None


def test_analyze_splits_a_given_force(client):
    doc = PAPER_GRASPS["fig3_intermediate"]()
    f = np.random.default_rng(0).standard_normal(13)
    doc["contact_forces"] = list(f)
    body = client.post("/v1/analyze", json=doc).json()
    parts = {k: np.array(v) for k, v in body["components"].items()}
    assert set(parts) == {"active", "passive", "controllable_internal", "uncontrollable_internal"}
    assert np.allclose(sum(parts.values()), f, atol=1e-12)
    expected = analyze(grasp_of(doc)).split(f)
    for k, v in parts.items():
        assert np.allclose(v, getattr(expected, k))


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_optimize_fields_match_solver(client, name):
    doc = PAPER_GRASPS[name]()
    r = client.post("/v1/optimize", json=doc)
    assert r.status_code == 200
    body = r.json()
    OptimizeResponse.model_validate(body)
    assert OPTIMIZE_FIELDS <= set(body)
    grasp = grasp_of(doc)
    expected = optimize(analyze(grasp), np.array(doc["wrench"]))
    assert body["status"] == "optimal" and body["objective"] == "min_torque"
    assert abs(body["objective_value"] - expected.objective_value) <= 1e-9 + 1e-6 * expected.objective_value
    f = np.array(body["contact_forces"])
    tau = np.array(body["joint_torques"])
    assert np.allclose(tau, grasp.J.T @ f, atol=1e-12)
    assert np.linalg.norm(grasp.W @ f + np.array(doc["wrench"])) < 1e-7
    for c, s in zip(body["contacts"], grasp.contact_slices):
        assert c["name"] == s.name and np.allclose(c["force"], f[s.start:s.stop]) and c["friction_margin"] >= -1e-9
    parts = np.array(list(body["components"].values()))
    assert np.allclose(parts.sum(axis=0), f, atol=1e-9)
    # an interior-point method's iterations (graspforce's own or Clarabel's), or none where no constraint is active
    # (conic.unconstrained)
    solver = body["solver"]
    assert (solver["name"], solver["iterations"] > 0) in (("interior-point", True), ("clarabel", True),
                                                          ("unconstrained", False))
    assert solver["solve_time_ms"] > 0


def test_include_bases_false_drops_bases(client):
    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc["options"] = {"include_bases": False}
    body = client.post("/v1/analyze", json=doc).json()
    assert all(s["basis"] is None for s in body["subspaces"].values())
    assert body["subspaces"]["controllable_internal"]["dim"] == 3


def test_raw_matrix_form_matches_geometry(client):
    doc = PAPER_GRASPS["fig3_intermediate"]()
    grasp = grasp_of(doc)
    raw = {"matrices": {"W": grasp.W.tolist(), "J": grasp.J.tolist()},
           "contacts": [{k: c[k] for k in ("name", "model", "mu", "length") if k in c} for c in doc["contacts"]],
           "wrench": doc["wrench"]}
    geo = client.post("/v1/optimize", json=doc).json()
    mat = client.post("/v1/optimize", json=raw).json()
    for key in ("ranks", "connectivity", "grasp_type", "classes"):
        assert mat[key] == geo[key], key
    assert mat["joint_names"] == [f"j{j}" for j in range(9)]
    assert abs(mat["objective_value"] - geo["objective_value"]) <= 1e-6 * geo["objective_value"]


def test_optimize_statuses_are_200(client):
    unbalanceable = {"contacts": [{"model": "point_frictionless", "position": [0.03, 0, 0], "normal": [-1, 0, 0]},
                                  {"model": "point_frictionless", "position": [-0.03, 0, 0], "normal": [1, 0, 0]}],
                     "wrench": [0, 2, 0, 0, 0, 0]}
    body = client.post("/v1/optimize", json=unbalanceable).json()
    assert body["status"] == "unbalanceable" and body["contact_forces"] is None and body["joint_torques"] is None
    assert np.allclose(body["unbalanced_wrench"], [0, 2, 0, 0, 0, 0])
    infeasible = PAPER_GRASPS["fig2_dexterous"]()
    infeasible["options"] = {"torque_limits": [1e-5] * 9}
    body = client.post("/v1/optimize", json=infeasible).json()
    assert body["status"] == "infeasible" and body["contacts"] is None and body["subspaces"]["active"]["dim"] == 6


@pytest.mark.parametrize("options", [{"friction_cone": "pyramid"}, {"solver": "ecos"}, {"objective": "min_force"},
                                     {"objective": "max_margin", "max_normal_force": 5.0}])
def test_optimize_options(client, options):
    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc["options"] = options
    body = client.post("/v1/optimize", json=doc).json()
    assert body["status"] == "optimal", body["message"]
    assert body["objective"] == options.get("objective", "min_torque")
    if options.get("objective") == "max_margin":
        # the best margin t*, and the least-squares force within 1e-6 x max(t*, F_ref) of it (F_ref: the 5 N cap)
        smallest = min(c["friction_margin"] for c in body["contacts"])
        assert body["objective_value"] - 1e-6 * 5.0 * (1 + 1e-5) <= smallest <= body["objective_value"] + 1e-9


def test_batch_keeps_order_and_isolates_bad_items(client):
    good = PAPER_GRASPS["fig2_dexterous"]()
    infeasible = PAPER_GRASPS["fig2_dexterous"]()
    infeasible["options"] = {"torque_limits": [1e-5] * 9}
    bad = PAPER_GRASPS["fig2_dexterous"]()
    bad["contacts"][1]["normal"] = [0, 0, 0]
    wrong_finger = PAPER_GRASPS["fig4_power"]()
    wrong_finger["contacts"][0]["finger"] = "pinky"
    r = client.post("/v1/batch/optimize", json={"requests": [good, bad, infeasible, wrong_finger, PAPER_GRASPS["fig4_power"]()]})
    assert r.status_code == 200
    body = r.json()
    BatchResponse.model_validate(body)
    items = body["results"]
    assert [i["index"] for i in items] == [0, 1, 2, 3, 4]
    assert [i["ok"] for i in items] == [True, False, True, False, True]
    assert items[0]["result"]["status"] == "optimal" and items[2]["result"]["status"] == "infeasible"
    assert items[1]["error"]["errors"][0]["field"] == "contacts[1].normal"
    assert items[3]["error"]["errors"][0]["field"] == "contacts[0].finger"
    assert items[4]["result"]["grasp_type"] == "power"
    single = client.post("/v1/optimize", json=good).json()
    assert items[0]["result"]["objective_value"] == pytest.approx(single["objective_value"], rel=1e-9)


def test_batch_over_the_limit_is_rejected_whole(client):
    from graspforce.app.config import get_settings

    limit = get_settings().max_batch
    r = client.post("/v1/batch/optimize", json={"requests": [PAPER_GRASPS["fig2_dexterous"]()] * (limit + 1)})
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"
    assert r.json()["errors"][0]["field"] == "requests" and str(limit) in r.json()["detail"]


@pytest.mark.parametrize("body", [
    b'{"requests": []}', b'{"requests": [{}, {"contacts": []}]}', b'{"requests": [{"a": [1, 2.5, null, "x"]}]}',
    b'{"requests": [{"a": NaN}]}', b'{"requests": 5}', b'{"requests": [1]}', b'{"requests": [], "x": 1}', b'[]',
    b'{"requests": [], "requests": [{}]}', b'{not json', b'{"requests": [{"big": 123456789012345678901234567890}]}',
])
def test_batch_bodies_are_read_as_the_batch_model_reads_them(body):
    """The batch routes parse their body once where it is {"requests": [objects]}; whatever that reads,
    BatchRequest reads to the same items, and what it does not read is BatchRequest's to accept or refuse."""
    from pydantic import ValidationError

    from graspforce.app.routes.batch import batch_items
    from graspforce.schemas.responses import BatchRequest

    try:
        expected = BatchRequest.model_validate_json(body).requests
    except ValidationError as exc:
        expected = exc
    try:
        got = batch_items(body)
    except ValidationError as exc:
        got = exc
    if isinstance(expected, ValidationError):
        assert isinstance(got, ValidationError) and got.errors() == expected.errors()
    else:
        assert repr(got) == repr(expected)


def test_batch_body_errors_read_as_the_single_routes(client):
    r = client.post("/v1/batch/optimize", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "$" and "Invalid JSON" in r.json()["detail"]
    r = client.post("/v1/batch/optimize", content=b'{"requests": []}', headers={"content-type": "text/plain"})
    assert r.status_code == 415
    r = client.post("/v1/batch/optimize", content=b"", headers={"content-type": "application/json"})
    assert r.status_code == 422 and "body is required" in r.json()["detail"]
    r = client.post("/v1/batch/optimize", json={"requests": [1]})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "requests[0]"


def test_health(client):
    r = client.get("/healthz")
    assert r.status_code == 200 and r.json()["status"] == "ok" and r.json()["version"]
