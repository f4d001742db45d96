"""What the grasp routers share: documented error responses and the paper's grasps as request examples."""

from typing import Any

from schemas.examples import REQUEST_EXAMPLES
from schemas.responses import Problem

PROBLEM_CONTENT = {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"description": "Malformed JSON", "content": PROBLEM_CONTENT},
    413: {"description": "Body over the size limit", "content": PROBLEM_CONTENT},
    415: {"description": "Body not declared as application/json", "content": PROBLEM_CONTENT},
    422: {"model": Problem, "description": "Invalid or inconsistent request; `errors` names each bad field",
          "content": PROBLEM_CONTENT},
}


def paper_examples(objective: bool) -> dict[str, dict[str, Any]]:
    examples = {}
    for name, make in REQUEST_EXAMPLES.items():
        value = make()
        if not objective:
            value.pop("options", None)
        examples[name] = {"summary": (make.__doc__ or name).strip().splitlines()[0], "value": value}
    return examples
