"""Shared test settings: small thread counts so the suite behaves on a 2-core machine."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "2")
