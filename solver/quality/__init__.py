"""Grasp quality for ranking candidate grasps (POST /v1/quality).

Measures, each in its module:
    closure.py     force closure on the exact friction sets and its margin (an SOCP)
    hull.py        Ferrari-Canny epsilon and the hull volume of the primitive wrenches (scipy's Qhull)
    singular.py    singular-value measures of W, and SynGrasp's manipulability indices of HO = Gc^T J_S
    resistance.py  the largest load along each task wrench (an SOCP; fh2 held, torque limits when given)
    primitives.py  the primitive contact forces and wrenches the hull is made of

Moments are compared with forces through the torque scale rho [m]: moment rows of W are divided by rho. The
default rho is the largest distance from the object origin to a contact, so epsilon does not change with the
length unit (scaling every length by s scales rho by s).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidOptionsError
from ..optimize.problem import MIN_SOLVE_BUDGET, checked_torque_limits, nominal_uncontrollable
from .closure import closure_margin
from .hull import HullMeasures, hull_measures
from .primitives import primitive_wrenches
from .resistance import Resistance, task_resistance
from .singular import grasp_matrix_measures, manipulability

#: force_closure needs closure_margin above this fraction of the unit total normal force [N].
CLOSURE_MARGIN_TOL = 1e-7
MAX_TASK_WRENCHES = 32
CONE_EDGES_RANGE = (3, 64)


@dataclass(frozen=True)
class QualityOptions:
    """torque_scale rho [m] (None: the largest distance from the origin to a contact); cone_edges per friction cone
    for the hull; max_normal_force [N] the normal-force budget of the resistance measure; task_wrenches (k, 6);
    time_limit [s]: one budget for every cone program of the report (closure, hull distance, each task)."""

    torque_scale: float | None = None
    cone_edges: int = 8
    max_normal_force: float = 1.0
    task_wrenches: tuple[tuple[float, ...], ...] = ()
    torque_limits: tuple[float, ...] | None = None
    uncontrollable_internal: tuple[float, ...] | None = None
    time_limit: float = 1.0


@dataclass
class QualityReport:
    torque_scale: float
    cone_edges: int
    force_closure: bool
    closure_margin: float | None
    hull: HullMeasures
    min_singular_value: float
    isotropy: float
    wrench_ellipsoid_volume: float
    manipulability: dict | None
    task_resistance: list[Resistance]
    timings: dict[str, float] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)


def default_torque_scale(grasp) -> float | None:
    """The largest distance [m] from the object origin to a contact (None for raw matrices or all at the origin)."""
    if grasp.positions is None or grasp.origin is None:
        return None
    rho = float(np.max(np.linalg.norm(grasp.positions - grasp.origin, axis=1)))
    return rho if rho > 0.0 else None


def evaluate_quality(analysis, options: QualityOptions | None = None) -> QualityReport:
    """Every measure of the module docstring for one analyzed grasp."""
    options = options or QualityOptions()
    grasp = analysis.grasp
    rho = options.torque_scale if options.torque_scale is not None else default_torque_scale(grasp)
    if rho is None or not (rho > 0 and math.isfinite(rho)):
        raise InvalidOptionsError("is required when the request has no contact positions (raw matrices) or every "
                                  "contact is at the origin: a length [m] that converts moments into forces",
                                  field="options.quality.torque_scale")
    if not CONE_EDGES_RANGE[0] <= options.cone_edges <= CONE_EDGES_RANGE[1]:
        raise InvalidOptionsError(f"must be between {CONE_EDGES_RANGE[0]} and {CONE_EDGES_RANGE[1]}",
                                  field="options.quality.cone_edges")
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    # one time budget for the request: each cone program gets what the ones before it left (at least
    # MIN_SOLVE_BUDGET, so the whole report takes at most the limit plus a millisecond per program)
    deadline = clock + options.time_limit

    def remaining() -> float:
        return max(deadline - time.perf_counter(), MIN_SOLVE_BUDGET)

    margin, _ = closure_margin(analysis, remaining())
    timings["closure_ms"] = (time.perf_counter() - clock) * 1e3
    clock = time.perf_counter()
    hull = hull_measures(primitive_wrenches(grasp, rho, options.cone_edges), remaining)
    timings["hull_ms"] = (time.perf_counter() - clock) * 1e3
    clock = time.perf_counter()
    sigma_min, isotropy, volume = grasp_matrix_measures(grasp.W, rho, grasp.moment_mask)
    manip = manipulability(grasp.W, grasp.J_act, analysis.rank_W)
    timings["singular_ms"] = (time.perf_counter() - clock) * 1e3
    clock = time.perf_counter()
    fh2 = nominal_uncontrollable(analysis, options.uncontrollable_internal)
    limits = checked_torque_limits(grasp, options.torque_limits)
    resistance = [task_resistance(analysis, np.asarray(d, dtype=float), max_normal_force=options.max_normal_force,
                                  fh2_nominal=fh2, torque_limits=limits, time_limit=remaining())
                  for d in options.task_wrenches]
    timings["resistance_ms"] = (time.perf_counter() - clock) * 1e3
    closure = analysis.rank_W == 6 and margin is not None and margin > CLOSURE_MARGIN_TOL
    messages = [hull.message] if hull.message else []
    if margin is None:
        messages.append("no internal force has a positive total normal force: closure_margin is null")
    return QualityReport(torque_scale=rho, cone_edges=options.cone_edges, force_closure=bool(closure),
                         closure_margin=margin, hull=hull, min_singular_value=sigma_min, isotropy=isotropy,
                         wrench_ellipsoid_volume=volume, manipulability=manip, task_resistance=resistance,
                         timings=timings, messages=messages)


__all__ = ["QualityOptions", "QualityReport", "closure_margin", "default_torque_scale", "evaluate_quality"]
