"""Test-session setup: single-threaded BLAS (the matrices here are small; threads only add contention)."""

from threadpoolctl import threadpool_limits

threadpool_limits(limits=1)
