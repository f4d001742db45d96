"""Benchmarks (not part of the test suite). Single-threaded BLAS, as the service runs it."""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
