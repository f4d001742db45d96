"""Batch answers against single answers on a large mix, byte for byte, and what the mix's answers came to.

Six grasp kinds (Fig. 2, 3 and 4, compliant Fig. 2, four fingertips of mixed contact models, six fingertips) under
random rigid motions and loads, each under nine option variants (every objective, normal-force bounds, a loose cap, an
infeasible minimum, a minimum margin, pyramids; torque limits on a fifth of the lines), shuffled and answered in
a run's slices (app.datasets.stack_slices, services.run_items, as `graspforce run` does) and one line at a time.
Prints how many differ (the wall-clock fields aside: they must all be equal), the statuses, and each uncertified
answer (solver_error).

Run: python -m bench.batch_check [--seed N] [--count N]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import orjson

from bench.datasets import dataset
from graspforce.app.config import Settings
from graspforce.app.datasets import stack_slices, strip_timings
from graspforce.app.services import run_items
from graspforce.schemas.examples import fig2_compliant, fig2_dexterous, fig3_intermediate, fig4_power, fingertip_grasp

MODELS = ["point_frictionless", "point_friction", "soft_finger", "soft_rolling", "line", "plane"]
VARIANTS = [{}, {"objective": "min_force"}, {"objective": "max_margin", "max_normal_force": 30.0},
            {"min_normal_force": 0.5}, {"max_normal_force": 40.0}, {"min_friction_margin": 0.02},
            {"max_normal_force": 1e5}, {"min_normal_force": 500.0}, {"friction_cone": "pyramid"}]


def lines_of(seed: int, count: int) -> list[bytes]:
    rng = np.random.default_rng(seed)
    mixed = list(rng.choice(MODELS, 4))
    makers = [fig2_dexterous, fig3_intermediate, fig4_power, fig2_compliant, lambda: fingertip_grasp(4, models=mixed),
              lambda: fingertip_grasp(6)]
    lines = []
    for make in makers:
        for variant in VARIANTS:
            for line in dataset(make, count, seed=int(rng.integers(1 << 30))):
                doc = json.loads(line)
                joints = sum(len(f["joints"]) for f in doc["hand"]["fingers"])
                options = {**doc.get("options", {}), **variant}
                if rng.random() < 0.2:
                    options["torque_limits"] = [float(rng.uniform(0.05, 2.0))] * joints
                doc["options"] = options
                lines.append(json.dumps(doc).encode())
    return [lines[i] for i in rng.permutation(len(lines))]


def _bytes(item: dict) -> bytes:
    if item["result"] is not None:
        strip_timings(item["result"])
    return orjson.dumps(item, option=orjson.OPT_SERIALIZE_NUMPY)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--count", type=int, default=40, help="lines per grasp kind and option variant")
    args = parser.parse_args()
    lines = lines_of(args.seed, args.count)
    settings = Settings()
    together = []
    for first, end in stack_slices(lines):
        together += run_items("optimize", lines[first:end], settings, start=first)
    alone = [run_items("optimize", [line], settings, start=i)[0] for i, line in enumerate(lines)]
    differ = sum(_bytes(a) != _bytes(b) for a, b in zip(together, alone))
    statuses: dict[str, int] = {}
    for item in alone:
        key = item["result"]["status"] if item["ok"] else f"error {item['error']['status']}"
        statuses[key] = statuses.get(key, 0) + 1
    print(f"{len(lines)} lines (seed {args.seed}): {differ} differ between a run's slices and one at a time; "
          f"{statuses}")
    for line, item in zip(lines, alone):
        if item["ok"] and item["result"]["status"] == "solver_error":
            doc = json.loads(line)
            print("  solver_error:", [c["model"] for c in doc["contacts"]], doc["options"].get("objective"),
                  item["result"]["message"][:200])
    if differ:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
