"""Shared fixtures: one BLAS thread (faster on these small solves, and deterministic)."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
