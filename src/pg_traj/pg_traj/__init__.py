"""Trajectory and skeleton co-optimization."""

from pg_core.cache import configure_numba

configure_numba()  # before any module with cached numba kernels is imported
