"""The request-path bench times the solve the service makes: its forms are the service's own, solved as the service
solves them (the unconstrained optimum where no constraint is active, else the interior-point method on a small dense
form, else Clarabel, whose answer the service then polishes: the polish is the service's cost, not the timed
call's)."""

import numpy as np
import orjson
import pytest

from graspforce.app.config import Settings
from graspforce.app.services import optimize_json
from bench import bench_http
from bench.scenes import benchmark_documents
from bench.targets import IN_PROCESS_TARGETS, service_forms
from graspforce.solver.conic.polish import certified_answers
from graspforce.solver.optimize.clarabel_ import first_solve


@pytest.mark.parametrize("name", [name for name, _ in IN_PROCESS_TARGETS])
def test_the_timed_forms_give_the_service_answers_bit_for_bit(name):
    bodies = bench_http.load_variants(benchmark_documents()[name], count=3)
    settings = Settings()
    for body, form in zip(bodies, service_forms(bodies)):
        answer = orjson.loads(orjson.dumps(optimize_json(body, settings), option=orjson.OPT_SERIALIZE_NUMPY))
        result, name = first_solve(form, settings.solver_time_limit)
        result, _ = certified_answers([form], [result])[0]
        forces = form.force_map @ result.x + form.force_offset
        assert answer["status"] == "optimal"
        assert (answer["solver"]["name"], answer["solver"]["iterations"]) == (name, result.iterations)
        np.testing.assert_array_equal(forces, np.array(answer["contact_forces"]))
