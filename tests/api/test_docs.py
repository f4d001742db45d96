"""The project's own documentation: every relative link resolves inside the repository, nothing links outside,
and docs/api.md documents exactly the fields the answers carry (a walk over real answers of the examples)."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fig2_compliant

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
#: free-form maps whose keys are documented in words (wall-clock times), or elsewhere (a scene's contacts are
#: request contacts, documented with the request fields)
OPAQUE = ("timing", "quality.timing", "scene.contacts[].contact")


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_links_resolve_inside_the_repository(document):
    text = document.read_text()
    assert "../shared" not in text
    for target in LINK.findall(text):
        assert not re.match(r"^[a-z]+:", target), f"{document.name} links outside the project: {target}"
        path = target.split("#", 1)[0]
        if path:
            resolved = (document.parent / path).resolve()
            assert resolved.exists(), f"{document.name}: {target} does not exist"
            assert ROOT in resolved.parents or resolved == ROOT, f"{document.name}: {target} leaves the repository"


def _documented() -> dict[str, set[str]]:
    sections, current = {}, None
    for line in (ROOT / "docs" / "api.md").read_text().splitlines():
        heading = re.match(r"^## (/v1/\w+) response", line)
        if heading:
            current = heading.group(1).rsplit("/", 1)[1]
            sections[current] = set()
        elif line.startswith("## "):
            current = None
        elif current and line.startswith("| `"):
            sections[current].add(line.split("`")[1])
    sections["optimize"] |= sections["analyze"]
    sections["quality"] |= {f for f in sections["analyze"] if f.startswith("scene.")}  # "as in /v1/analyze"
    return sections


def _walk(value, path: str, out: set[str]) -> None:
    if path:
        out.add(path)
    if any(path == p or path.startswith(p + ".") for p in OPAQUE):
        return
    if isinstance(value, dict):
        for key, item in value.items():
            _walk(item, f"{path}.{key}" if path else key, out)
    elif isinstance(value, list) and value and all(isinstance(item, dict) for item in value):
        for item in value:
            _walk(item, path + "[]", out)


def _requests() -> list[dict]:
    docs = [make() for make in PAPER_GRASPS.values()] + [fig2_compliant()]
    limited = PAPER_GRASPS["fig2_dexterous"]()
    limited["options"]["torque_limits"] = [1e-4] * 9  # infeasible: torque limits block
    from tests.api.test_ergonomics import _jaw
    flipped = _jaw(flip_right=True)  # infeasible: a friction set blocks
    model = {"hand": {"mjcf": "<mujoco><compiler angle='radian'/><worldbody><body name='b'><joint name='j' "
                              "axis='0 0 1' range='-1 1'/></body></worldbody></mujoco>"},
             "joint_positions": {"j": 2.0},
             "contacts": [{"model": "point_friction", "mu": 0.5, "link": "b", "position": [0.02, 0, 0],
                           "normal": [-1, 0, 0]}]}
    pyramid_qp = PAPER_GRASPS["fig2_dexterous"]()  # a QP backend: its residuals carry objective_gap
    pyramid_qp["options"].update(friction_cone="pyramid", solver="osqp")
    from graspforce.schemas.scene_examples import jaw_box
    return docs + [limited, flipped, model, pyramid_qp, jaw_box()]


def test_api_md_documents_every_answer_field_and_only_those(client):
    documented = _documented()
    seen: dict[str, set[str]] = {"analyze": set(), "optimize": set(), "quality": set()}
    for request in _requests():
        r = client.post("/v1/optimize", json=request)
        assert r.status_code == 200, r.text
        _walk(r.json(), "", seen["optimize"])
        split = dict(request, contact_forces=r.json()["contact_forces"]) if r.json()["contact_forces"] else request
        r = client.post("/v1/analyze", json=split)
        assert r.status_code == 200, r.text
        _walk(r.json(), "", seen["analyze"])
        quality = copy.deepcopy(request)
        quality["options"] = {"quality": {"task_wrenches": [[0, 0, -1, 0, 0, 0]]}}
        r = client.post("/v1/quality", json=quality)
        assert r.status_code == 200, r.text
        _walk(r.json(), "", seen["quality"])
    for operation, fields in seen.items():
        undocumented = {f for f in fields if f.rstrip("[]") not in documented[operation] and f not in documented[operation]}
        undocumented = {f for f in undocumented if not f.endswith("[]")}
        assert not undocumented, f"/v1/{operation} answers carry fields docs/api.md does not describe: {sorted(undocumented)}"
        missing = {f for f in documented[operation] if f not in fields}
        assert not missing, f"docs/api.md describes /v1/{operation} fields no answer carries: {sorted(missing)}"


def python_snippets(document: Path, after: str | None = None) -> list[str]:
    """The ```python blocks of a document (from the heading ``after`` on, when given)."""
    text = document.read_text()
    if after is not None:
        text = text.split(after, 1)[1]
    return re.findall(r"```python\n(.*?)```", text, re.S)


def run_snippet(code: str, name: str, namespace: dict | None = None) -> str:
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, name, "exec"), {} if namespace is None else namespace)
    return out.getvalue()


def test_readme_library_snippet_prints_the_independent_optimum():
    """The README's library example, run as written; its numbers against the cvxpy statement of the same problem."""
    from tests.helpers import grasp_of
    from tests.reference_socp import reference_solve

    printed = run_snippet(python_snippets(ROOT / "README.md", "## Library use")[0], "README.md").splitlines()
    assert printed[0].split() == ["dexterous", "optimal", "6"]
    torques = np.array(eval(printed[1].split(":", 1)[1]))  # the printed list, rounded to 1e-5 N·m
    objective = float(printed[2].split(":", 1)[1])
    doc = PAPER_GRASPS["fig2_dexterous"]()
    grasp = grasp_of(doc)
    status, value, f = reference_solve(grasp, np.array(doc["wrench"]), objective="min_torque")
    assert status == "optimal"
    assert objective == pytest.approx(value, rel=1e-7)  # the sum of squared torques, not some other objective
    # min_torque's optimum is unique in tau: the reference's J^T f, to the printed rounding
    np.testing.assert_allclose(torques, grasp.J.T @ f, atol=1e-5)
    assert float(torques @ torques) == pytest.approx(objective, rel=1e-3)


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_api_md_worked_model_examples_are_the_openapi_examples_and_are_answered(client, kind):
    """The worked URDF and MJCF requests of api.md are the examples /openapi.json carries, and they are answered:
    the pad's slide force is what the hand-solved grasp needs (each side carries half the load: fn = 1 N / (2 mu))."""
    import json
    from graspforce.schemas.examples import MODEL_HAND_EXAMPLES

    text = (ROOT / "docs" / "api.md").read_text().split(f"### A worked {kind.upper()} hand", 1)[1]
    documented = json.loads(text.split("```json", 1)[1].split("```", 1)[0])
    assert documented == MODEL_HAND_EXAMPLES[f"{kind}_finger"]()
    examples = client.get("/openapi.json").json()["paths"]["/v1/optimize"]["post"]["requestBody"]["content"][
        "application/json"]["examples"]
    assert examples[f"{kind}_finger"]["value"] == documented
    answer = client.post("/v1/optimize", json=documented).json()
    assert answer["status"] == "optimal" and answer["joint_names"] == ["slide"]
    assert answer["joint_torques"][0] == pytest.approx(1.0 / (2 * 0.5), rel=1e-6)
