import pytest
from fastapi.testclient import TestClient

from graspforce.app.main import app


@pytest.fixture(scope="module")
def client():
    with TestClient(app) as c:
        yield c
