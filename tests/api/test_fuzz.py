"""Schema fuzzing with schemathesis over the ASGI app (no server): every endpoint, every check.

Deterministic (derandomized Hypothesis). GRASPFORCE_FUZZ_EXAMPLES sets Hypothesis' max_examples per operation;
schemathesis adds its example and coverage phases on top, so the default of 40 generates about 1,200 requests
across the operations (checked below); `make fuzz` runs a longer campaign. Check settings (which statuses
count as rejecting negative data) live in schemathesis.toml.
"""

import collections
import os

import schemathesis
from hypothesis import HealthCheck, settings

from graspforce.app.main import app

EXAMPLES = int(os.environ.get("GRASPFORCE_FUZZ_EXAMPLES", "40"))
MIN_REQUESTS = 1000 if EXAMPLES >= 40 else 0

schema = schemathesis.openapi.from_asgi("/openapi.json", app)
generated: collections.Counter = collections.Counter()


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
def test_api_conforms(case):
    generated[case.operation.label] += 1
    case.call_and_validate()


def test_fuzzing_volume():
    """The campaign above really ran (at least 1,000 requests with the default settings)."""
    if not generated:
        import pytest

        pytest.skip("run together with test_api_conforms")
    assert sum(generated.values()) >= MIN_REQUESTS, dict(generated)
    assert len(generated) == len(list(schema.get_all_operations()))
