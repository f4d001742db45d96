"""graspforce: contact-force analysis and optimization for multifingered robot hands.

The public API (docs/library.md):

    graspforce.analyze(request) -> dict      the /v1/analyze document of one request (dict or JSON text)
    graspforce.optimize(request) -> dict     the /v1/optimize document
    graspforce.quality(request) -> dict      the /v1/quality document
    graspforce.RequestError                  a refused request: .status, .errors (JSON path + message), .problem
    graspforce.Client(base_url, timeout=...) the same calls against a running service, and .batch(kind, requests)

The typed layer is :mod:`graspforce.solver` (``analyze(Grasp)``, ``Grasp.from_geometry``,
``graspforce.solver.optimize.optimize(analysis, wrench, OptimizeOptions(...))``); the request and answer documents
are :mod:`graspforce.schemas`; the service, the command line and these functions are :mod:`graspforce.app`.
"""

import os

# Single-threaded BLAS unless the environment says otherwise, set before numpy loads: every matrix here is small,
# and OpenBLAS threads make its factorizations 2-20x slower (the service scales with worker processes instead).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.2.0"

# Run from a source checkout without installing it (the repository root on sys.path), the repository's own folders
# are the subpackages, as the packaging maps them; an installed graspforce has no pyproject.toml beside it.
_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if os.path.isfile(os.path.join(_root, "pyproject.toml")) and os.path.isdir(os.path.join(_root, "solver")):
    __path__.append(_root)

#: The public names, imported on first use: `import graspforce` stays cheap for the command line (whose workers
#: import the solver themselves) and the Client brings httpx only to those who use it.
_PUBLIC = {
    "analyze": "graspforce.app.library", "optimize": "graspforce.app.library", "quality": "graspforce.app.library",
    "RequestLimits": "graspforce.app.limits", "RequestError": "graspforce.app.problems",
    "GraspError": "graspforce.solver.errors", "SolverFailureError": "graspforce.solver.errors",
    "Client": "graspforce.app.client",
}

__all__ = ["Client", "GraspError", "RequestError", "RequestLimits", "SolverFailureError", "__version__", "analyze",
           "optimize", "quality"]


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'graspforce' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
