"""The GPU setup path: the CUDA lock differs from the CPU lock only in accelerator packages and resolves; without
a GPU the code falls back to CPU with one line (checked here with the plugin's presence simulated: this machine has
no GPU and the CUDA wheels are ~3 GB)."""
import os
import re
import subprocess
import sys

import pytest

from decqn_acme import accelerator

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ACCELERATOR_PACKAGE = re.compile(r"^(nvidia-.*-cu12|jax-cuda12-.*)$")


def _pins(path):
  with open(os.path.join(ROOT, path)) as f:
    return dict(line.strip().split("==", 1) for line in f if re.match(r"^[A-Za-z0-9]", line))


def test_cuda_lock_differs_only_in_accelerator_packages():
  cpu, cuda = _pins("requirements/lock.txt"), _pins("requirements/lock-cuda12.txt")
  assert {name for name in cpu if cpu[name] != cuda.get(name)} == set()  # every CPU pin kept as is
  extra = set(cuda) - set(cpu)
  assert extra and all(ACCELERATOR_PACKAGE.match(name) for name in extra), sorted(extra)
  assert cuda["jax-cuda12-plugin"] == cpu["jax"]


@pytest.mark.skipif(os.environ.get("DECQN_SKIP_DOCKERFILE_CHECK") == "1", reason="needs PyPI, like the Dockerfile check")
def test_cuda_lock_resolves():
  """uv resolves the CUDA lock's exact pins for the lock's platform (metadata only, nothing is installed)."""
  uv = [sys.executable, "-m", "uv"]
  if subprocess.run(uv + ["--version"], capture_output=True).returncode != 0:
    pytest.skip("uv is not installed in this venv")
  result = subprocess.run(uv + ["pip", "compile", "--quiet", "--python-version", "3.10", "--python-platform",
                                "x86_64-manylinux_2_28", "--no-header", os.path.join(ROOT, "requirements", "lock-cuda12.txt")],
                          capture_output=True, text=True, timeout=300)
  assert result.returncode == 0, result.stderr[-2000:]
  resolved = dict(line.split("==", 1) for line in result.stdout.splitlines() if re.match(r"^[A-Za-z0-9]", line))
  assert resolved["jax-cuda12-plugin"] == "0.4.30"


def test_no_gpu_falls_back_to_cpu_with_one_line(monkeypatch):
  monkeypatch.delenv("JAX_PLATFORMS", raising=False)
  monkeypatch.setattr(accelerator, "cuda_packages_installed", lambda: True)
  monkeypatch.setattr(accelerator, "gpu_visible", lambda: False)
  notice = accelerator.choose_platform()
  assert notice and "\n" not in notice and "CPU" in notice
  assert os.environ["JAX_PLATFORMS"] == "cpu"


def test_cpu_lock_or_a_visible_gpu_says_nothing(monkeypatch):
  monkeypatch.delenv("JAX_PLATFORMS", raising=False)
  monkeypatch.setattr(accelerator, "cuda_packages_installed", lambda: False)
  assert accelerator.choose_platform() is None and "JAX_PLATFORMS" not in os.environ
  monkeypatch.setattr(accelerator, "cuda_packages_installed", lambda: True)
  monkeypatch.setattr(accelerator, "gpu_visible", lambda: True)
  assert accelerator.choose_platform() is None and "JAX_PLATFORMS" not in os.environ
