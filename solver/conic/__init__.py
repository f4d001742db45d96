"""The conic layer: one standard form, one Clarabel call and one KKT certificate for every program graspforce solves
(force optimization, friction margins, infeasibility diagnosis, quality measures).

    ConicForm, plain_form, ConeRows     form.py: the data of min 1/2 x'Px + q'x s.t. Ax + s = b, s in K
    add_friction_rows, pyramid_facets   friction_rows.py: contact forces kept in their friction sets (or pyramids)
    solve_conic -> ConicResult          clarabel_.py: the call (settings, per-thread solver reuse)
    unconstrained_optimum(s)            unconstrained.py: the optimum where no constraint is active, no iteration
    interior_point_many                 interior_point.py: small dense force programs, graspforce's own solve
    certificate                         certificate.py: optimality from (x, s, z), relative KKT residuals
"""

from .certificate import CERTIFICATE_RTOL, DIVERGED, GAP_FLOOR, certificate
from .clarabel_ import TOL_FEAS, TOL_GAP, ConicResult, solve_conic
from .form import ConeRows, ConicForm, plain_form
from .friction_rows import add_cone_rows, add_friction_rows, pyramid_facets

__all__ = ["CERTIFICATE_RTOL", "DIVERGED", "GAP_FLOOR", "TOL_FEAS", "TOL_GAP", "ConeRows", "ConicForm", "ConicResult",
           "add_cone_rows", "add_friction_rows", "certificate", "plain_form", "pyramid_facets", "solve_conic"]
