"""Test-session setup: single-threaded BLAS, set before numpy loads (OpenBLAS reads it once, at load).

The matrices here are small; OpenBLAS threads only add contention on a 2-core machine (a 60 x 60 SVD is
2x slower with them). The Makefile exports the same variable.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
