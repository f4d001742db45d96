"""graspforce HTTP service (FastAPI)."""

import os

# Single-threaded BLAS before numpy loads: the matrices are small and OpenBLAS threads only add contention
# (the service scales with uvicorn worker processes instead).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
