"""A URDF hand request beside the same grasp in joint-chain form (in-process, the model already parsed).

Both: validate the request, build the grasp, analyze and optimize. Target: URDF at most 2x the chain form.
Run: make bench-models  (or: python -m bench.bench_models)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bench.timing import fmt_us, median_seconds
from graspforce.schemas.to_solver import to_grasp, to_options
from graspforce.schemas.examples import fig2_dexterous
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.optimize import optimize

DATA = Path(__file__).parent.parent / "tests" / "data"


def serve(body: bytes) -> float:
    request = GraspRequest.model_validate_json(body)
    solution = optimize(analyze(to_grasp(request)), np.array(request.wrench), to_options(request, 1.0))
    return solution.objective_value


def main() -> None:
    chain = fig2_dexterous()
    results = {"joint chains": json.dumps(chain).encode()}
    for kind, name in (("urdf", "three_finger.urdf"), ("mjcf", "three_finger.xml")):
        doc = fig2_dexterous()
        doc["hand"] = {kind: (DATA / name).read_text()}
        for c in doc["contacts"]:
            c["link"] = f"{c.pop('finger')}_link3"
        results[kind] = json.dumps(doc).encode()
    base = None
    for label, body in results.items():
        value = serve(body)  # the first call parses and caches the model
        seconds = median_seconds(lambda: serve(body), min_time=0.5)
        base = base or seconds
        print(f"Fig. 2 hand as {label:12s}: {fmt_us(seconds)} per request ({seconds / base:.2f}x the chain form), "
              f"objective {value:.9g}")
    # a model seen for the first time: parsed (URDF) or compiled (MJCF) before it is cached
    from graspforce.solver import hand_models
    for kind, name in (("urdf", "three_finger.urdf"), ("mjcf", "three_finger.xml")):
        text = (DATA / name).read_text()

        def cold():
            hand_models._cache.clear()
            hand_models.load_hand_model(kind, text)
        print(f"first request with a new {kind} model: {fmt_us(median_seconds(cold, min_time=0.5))} to parse it")


if __name__ == "__main__":
    main()
