"""What the grasp routers share: documented error responses and the paper's grasps as request examples."""

from typing import Any

from graspforce.schemas.examples import MODEL_HAND_EXAMPLES, PAPER_GRASPS, REQUEST_EXAMPLES
from graspforce.schemas.scene_examples import SCENE_EXAMPLES
from graspforce.schemas.responses import Problem

PROBLEM_CONTENT = {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"description": "Malformed JSON", "content": PROBLEM_CONTENT},
    413: {"description": "Body over the size limit", "content": PROBLEM_CONTENT},
    415: {"description": "Body not declared as application/json", "content": PROBLEM_CONTENT},
    422: {"model": Problem, "description": "Invalid or inconsistent request; `errors` names each bad field",
          "content": PROBLEM_CONTENT},
}


#: The task wrench of the quality examples: gravity on the object, 1 N along -z.
GRAVITY_TASK = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]


def paper_examples(objective: bool, quality: bool = False) -> dict[str, dict[str, Any]]:
    examples = {}
    for name, make in (PAPER_GRASPS if quality else {**REQUEST_EXAMPLES, **MODEL_HAND_EXAMPLES,
                                                     **SCENE_EXAMPLES}).items():
        value = make()
        if not objective:
            value.pop("options", None)
        if quality:
            value["options"] = {"quality": {"task_wrenches": [GRAVITY_TASK]}}
        examples[name] = {"summary": (make.__doc__ or name).strip().splitlines()[0], "value": value}
    return examples
