"""Contact-force optimization restricted to the controllable internal forces (see problem.py)."""

from .problem import ForceProblem, ForceSolution, FrictionCone, Objective, OptimizeOptions, SolverInfo, Status
from .solve import available_solvers, optimize, resolve_backend

__all__ = ["ForceProblem", "ForceSolution", "FrictionCone", "Objective", "OptimizeOptions", "SolverInfo", "Status",
           "available_solvers", "optimize", "resolve_backend"]
