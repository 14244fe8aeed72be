"""Test-wide settings."""
import os

# SciPy's per-triangle LAPACK calls (gridding) slow down 5-20x when OpenBLAS threads fight over
# busy cores; the farm's workers set the same.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
