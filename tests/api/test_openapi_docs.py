"""The OpenAPI schema validates, carries the paper's grasps as examples, and the docs need no internet."""

import re

from openapi_spec_validator import validate

from graspforce.schemas.examples import MODEL_HAND_EXAMPLES, REQUEST_EXAMPLES
from graspforce.schemas.scene_examples import SCENE_EXAMPLES


def test_schema_is_valid_openapi_31(client):
    spec = client.get("/openapi.json").json()
    assert spec["openapi"].startswith("3.1")
    validate(spec)


def test_paper_grasps_are_named_examples(client):
    spec = client.get("/openapi.json").json()
    for path in ("/v1/analyze", "/v1/optimize"):
        examples = spec["paths"][path]["post"]["requestBody"]["content"]["application/json"]["examples"]
        assert set(examples) == set(REQUEST_EXAMPLES) | set(MODEL_HAND_EXAMPLES) | set(SCENE_EXAMPLES)
        for name, example in examples.items():
            r = client.post(path, json=example["value"])
            assert r.status_code == 200, (path, name)


def test_schema_describes_conventions(client):
    text = client.get("/openapi.json").text
    assert "W f + w = 0" in text and "J^T f" in text and "on the object" in text.lower()


def test_docs_reference_no_external_host(client):
    for page in ("/docs", "/redoc"):
        html = client.get(page).text
        assert client.get(page).status_code == 200
        hosts = re.findall(r"(?:src|href)=[\"'](https?://[^\"']+)", html)
        assert hosts == [], hosts
        for asset in re.findall(r"(?:src|href)=[\"'](/[^\"']+)", html):
            assert client.get(asset).status_code == 200, asset
        assert "fonts.googleapis" not in html and "cdn.jsdelivr" not in html
