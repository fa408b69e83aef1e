"""Benchmarks (`make bench`): measurement code, kept out of the launch layer."""
import os as _os

_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as launch/__init__.py: the same process setup as a run
