"""Test-session setup: single-threaded BLAS, set before numpy loads (OpenBLAS reads it once, at load).

The matrices here are small; OpenBLAS threads only add contention on a 2-core machine (a 60 x 60 SVD is
2x slower with them). The Makefile exports the same variable.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


# Property tests draw the same examples on every run (CI included): a failure is reproducible, never a coin toss.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("graspforce", derandomize=True, database=None)
_hypothesis_settings.load_profile("graspforce")
