"""Which JAX backend a run gets, decided before JAX starts, in one line instead of JAX's multi-line warnings.

With the CUDA 12 lock (`make setup ACCEL=cuda12`) on a machine without an NVIDIA GPU, JAX would try the CUDA
plugin, fail, and log a traceback-sized warning before falling back to CPU. `choose_platform()` looks for a GPU
device node first; if there is none it pins JAX_PLATFORMS=cpu and returns the one line to print.
"""
import glob
import importlib.util
import os
from typing import Optional

CUDA_PLUGIN = "jax_cuda12_plugin"


def cuda_packages_installed() -> bool:
  return importlib.util.find_spec(CUDA_PLUGIN) is not None


def gpu_visible() -> bool:
  return bool(glob.glob("/dev/nvidia[0-9]*"))


def choose_platform() -> Optional[str]:
  """Call before JAX is imported. Returns a notice to print, or None when nothing needs saying."""
  if os.environ.get("JAX_PLATFORMS") or not cuda_packages_installed():
    return None  # the user chose, or the CPU lock: JAX's default is right
  if gpu_visible():
    return None
  os.environ["JAX_PLATFORMS"] = "cpu"
  return "[decqn] the CUDA packages are installed but no NVIDIA GPU is visible: running on CPU"
