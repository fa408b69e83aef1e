"""Session-wide test setup: a shared XLA compilation cache, and batched single-process decqn-train runs.

XLA compilation cache. Every test process (this one and each `python -m launch.train` / Launchpad node it starts,
which inherit os.environ) uses one persistent compilation cache directory for the session, so a computation compiled
by one run (the same learner and policy of a resumed run, of the two actors of a local_mp program, ...) is loaded by
the next. JAX itself reads JAX_COMPILATION_CACHE_DIR and JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS from the
environment (jax 0.4.30; 0 makes CPU compiles, most under a second, cacheable); nothing in the product changes. The
directory is fresh per session and removed at its end; an explicitly set JAX_COMPILATION_CACHE_DIR is left alone.

Batched training runs. A test module lists short `decqn-train` command lines in a module-level dict
`TRAIN_RUNS = {name: [flags...]}` (no --workdir, each run gets its own; modules using the same name must give the
same flags, and share that one run) and marks the
tests that read one with `@pytest.mark.train_runs(name, ...)`. Once collection is done, every run a selected test
needs starts in ONE background subprocess (tests/train_batch.py: one after the other, each through decqn-train's own
parse -> main path), which pays the imports once instead of once per run and trains while the tests before them run.
The `train_runs` fixture's `get(name)` waits for that run and returns its exit code, output and workdir.
"""
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BATCH_TIMEOUT = 1800  # seconds a test waits for its batched run (the batch trains while earlier tests run)

_XLA_CACHE: Optional[str] = None


def pytest_configure(config):
  global _XLA_CACHE
  config.addinivalue_line("markers", "train_runs(*names): the test reads these runs of a module's TRAIN_RUNS "
                          "(trained in one background subprocess, see tests/conftest.py)")
  if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _XLA_CACHE = tempfile.mkdtemp(prefix="decqn-test-xla-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _XLA_CACHE
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


@dataclasses.dataclass
class RunResult:
  returncode: int
  stdout: str
  stderr: str
  workdir: str


class TrainBatch:
  """The background subprocess of tests/train_batch.py that trains the selected TRAIN_RUNS one after the other."""

  def __init__(self, runs: Dict[str, List[str]]):
    self.base = tempfile.mkdtemp(prefix="decqn-test-runs-")
    self.runs = runs
    self.process: Optional[subprocess.Popen] = None
    self._log = os.path.join(self.base, "batch.log")

  def _dirs(self, name: str):
    return os.path.join(self.base, name, "run"), os.path.join(self.base, name, "log")

  def start(self) -> None:
    plan = []
    for name, argv in self.runs.items():
      workdir, log = self._dirs(name)
      plan.append({"name": name, "argv": [f"--workdir={workdir}", *argv], "log": log})
    plan_path = os.path.join(self.base, "plan.json")
    with open(plan_path, "w") as f:
      json.dump(plan, f, indent=1)
    with open(self._log, "w") as log:
      self.process = subprocess.Popen([sys.executable, "-m", "tests.train_batch", plan_path], cwd=ROOT,
                                      env=dict(os.environ, JAX_PLATFORMS="cpu"), stdout=log,
                                      stderr=subprocess.STDOUT, start_new_session=True)

  def get(self, name: str, timeout: float = BATCH_TIMEOUT) -> RunResult:
    if name not in self.runs:
      raise KeyError(f"{name!r} is not a run of a selected test's train_runs marker")
    workdir, log = self._dirs(name)
    code_path = os.path.join(log, "returncode")
    deadline = time.time() + timeout
    while not os.path.exists(code_path):
      if self.process.poll() is not None and not os.path.exists(code_path):
        pytest.fail(f"the training batch exited {self.process.returncode} before run {name} ended:\n"
                    f"{self._tail(self._log)}\n{self._tail(os.path.join(log, 'stderr'))}")
      if time.time() > deadline:
        pytest.fail(f"run {name} of the training batch did not end within {timeout} s")
      time.sleep(0.2)
    with open(code_path) as f:
      code = int(f.read())
    return RunResult(code, self._read(os.path.join(log, "stdout")), self._read(os.path.join(log, "stderr")), workdir)

  @staticmethod
  def _read(path: str) -> str:
    with open(path, errors="replace") as f:
      return f.read()

  def _tail(self, path: str, size: int = 4000) -> str:
    return self._read(path)[-size:] if os.path.exists(path) else ""

  def close(self) -> None:
    if self.process is not None and self.process.poll() is None:
      os.killpg(self.process.pid, signal.SIGKILL)
      self.process.wait()
    shutil.rmtree(self.base, ignore_errors=True)


_BATCH: Optional[TrainBatch] = None


def pytest_collection_finish(session):
  """Starts the batch with every TRAIN_RUNS entry a selected test needs, in the order the tests need them."""
  global _BATCH
  runs: Dict[str, List[str]] = {}
  owners: Dict[str, str] = {}  # run name -> the module that listed it first
  for item in session.items:
    for marker in item.iter_markers("train_runs"):
      table = getattr(item.module, "TRAIN_RUNS", {})
      for name in marker.args:
        if name not in table:
          raise pytest.UsageError(f"{item.nodeid}: train_runs({name!r}) is not in its module's TRAIN_RUNS")
        if runs.setdefault(name, list(table[name])) != list(table[name]):  # one run may serve several modules
          raise pytest.UsageError(f"TRAIN_RUNS {name!r} of {item.module.__name__} differs from that of "
                                  f"{owners[name]}")
        owners.setdefault(name, item.module.__name__)
  if runs and not session.config.option.collectonly:
    _BATCH = TrainBatch(runs)
    _BATCH.start()


@pytest.fixture(scope="session")
def train_runs():
  if _BATCH is None:
    pytest.fail("no train_runs marker on this test: its runs were not started")
  return _BATCH


def pytest_unconfigure(config):
  del config
  if _BATCH is not None:
    _BATCH.close()
  if _XLA_CACHE is not None:
    shutil.rmtree(_XLA_CACHE, ignore_errors=True)
