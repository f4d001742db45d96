"""graspforce's own interior-point solve of small dense force programs: the first solve of solver "auto" where a form
is narrow enough that a dense method beats Clarabel's sparse one.

    results = interior_point_many(forms)   # a ConicResult each, forms of one structure solved in one compiled call

A Fig. 2 form is 3 variables and 9 rows (three friction cones), Fig. 3's 9 and 15. Clarabel takes about 10 iterations
on them, as this method does, but each of its iterations goes through a sparse LDL factorization, its equilibration
bookkeeping and a Python call: 55-60 us for Fig. 2 against 12 us here, 135 us for Fig. 3 against 40. The method is
the textbook one for cone programs (conic._interior_point: Nesterov-Todd scaling, Mehrotra's predictor-corrector,
the reduced system of the scaled normal equations), dense and compiled, every form by the same loops, so that a batch
and a single request get the same bits.

Its answer is a candidate like Clarabel's: conic.polish takes it to the KKT point to rounding and conic.certificate
judges it. Where the certificate does not pass (the method stalled, hit its iteration limit, or the polish did not
reach rounding) Clarabel solves the form as it would have without this method (optimize.clarabel_), so the answers
that reach a user are certified either way and the retries after a failed quick solve are Clarabel's, as before.

Only the force programs the polish takes (conic.polish.polishable) go here: a quadratic objective (min_force,
min_torque, and max_margin's least-squares stage: strictly convex on the controllable subspace, so that the optimum is
unique and the same to rounding whichever solver found it) or max_margin's best margin (a linear objective: the
margin is unique, its forces are not, and the least-squares stage that follows makes them so), of order one by
construction (ConicForm.well_scaled: this method has no equilibration), kept dense, and at most
INTERIOR_POINT_MAX_WIDTH wide (variables plus rows). Beyond that width a dense step's cubic cost passes Clarabel's
sparse one. On 100 max_margin forms each of Fig. 2-, Fig. 3- and Fig. 4-like grasps (a 30 N cap) every best-margin
solve converged in 12-13 iterations, 23, 68 and 62 us against Clarabel's 83, 195 and 176, and the polished margins
equal Clarabel's polished ones to 7e-16 relative.
"""

from __future__ import annotations

import time

from . import _interior_point
from .certificate import cone_plan
from .form import ConicForm, ConicResult
from ..linalg import contiguous_stack

#: SolverInfo.name of an answer this method found.
INTERIOR_POINT = "interior-point"
#: The method stops when the primal and dual residuals (relative to max(1, max|b|) and max(1, max|q|)) and the gap
#: (relative to max(1, |objective|)) are below this: inside the region where the polish's Newton steps converge
#: quadratically (its answers certify to rounding there); tighter only adds iterations that stall near the edge of
#: double precision (1e-10: 62 of 200 Fig. 3 forms stalled, at 1e-9 3 of 200, all certified after the polish).
INTERIOR_POINT_TOLERANCE = 1e-9
#: Iterations at most: the service's forms converge in 7-21, and an answer still short after this many goes to
#: Clarabel (an infeasible form's iterations only delay Clarabel's verdict: 20 of the 92 infeasible lines of 4,000
#: mixed ones took the method first, 17 iterations and 65 us on average, before Clarabel's 95 us; at 50 iterations
#: 24 and 80 us).
INTERIOR_POINT_MAX_ITERATIONS = 30
#: The widest form (variables plus rows) solved here. Measured against Clarabel on fingertip grasps' forms: 15 + 21
#: (7 fingertips, reduced) 97 us against 267; 24 + 30 (8 fingertips, full: its equality rows widen the system)
#: 244 us against 176.
INTERIOR_POINT_MAX_WIDTH = 40

_MESSAGES = {_interior_point.CONVERGED: "converged", _interior_point.ITERATION_LIMIT: "iteration limit",
             _interior_point.STALLED: "stalled", _interior_point.FAILED: "failed"}


def takes_interior_point(form: ConicForm) -> bool:
    """Whether ``form`` is solved here first (module docstring)."""
    return ((form.quadratic or form.margin_index is not None) and form.well_scaled and form.A_dense is not None
            and form.A_dense.shape[0] + form.A_dense.shape[1] <= INTERIOR_POINT_MAX_WIDTH)


def interior_point_many(forms: list[ConicForm]) -> list[ConicResult]:
    """This method's answer to each of ``forms`` (each :func:`takes_interior_point`): kind "solved" when it
    converged, "error" with its last iterate when it stalled or hit its iteration limit (the certificate decides
    either way), "error" without one when its start failed. Forms of one structure are solved in one call."""
    out: list[ConicResult | None] = [None] * len(forms)
    groups: dict[tuple, list[int]] = {}
    for index, form in enumerate(forms):
        groups.setdefault((form.A_dense.shape, tuple(form.cones)), []).append(index)
    stack = contiguous_stack
    for (_, cones), members in groups.items():
        started = time.perf_counter()
        X, S, Z, iterations, status = _interior_point.solve_stack(
            stack([forms[i].A_dense for i in members]), stack([forms[i].P_dense for i in members]),
            stack([forms[i].q for i in members]), stack([forms[i].b for i in members]), *cone_plan(cones),
            INTERIOR_POINT_MAX_ITERATIONS, INTERIOR_POINT_TOLERANCE)
        seconds = (time.perf_counter() - started) / len(members)
        for k, index in enumerate(members):
            code = int(status[k])
            if code == _interior_point.FAILED:
                out[index] = ConicResult("error", None, None, None, int(iterations[k]), seconds, _MESSAGES[code])
            else:
                out[index] = ConicResult("solved" if code == _interior_point.CONVERGED else "error", X[k], S[k], Z[k],
                                         int(iterations[k]), seconds, _MESSAGES[code])
    return out
