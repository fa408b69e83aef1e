"""Loggers for every process: CSV under workdir/logs/<label>/logs.csv and TensorBoard under workdir/tensorboard/."""
import math
import os
import sys
import time
from typing import Optional

from acme.utils import loggers
from acme.utils.loggers import csv as csv_logger
from acme.utils.loggers import tf_summary


def make_logger(workdir: str, label: str, steps_key: Optional[str] = None,
                tensorboard: bool = True) -> loggers.Logger:
  """CSV (flushed every row, so a crash never loses a written row) plus TensorBoard scalars."""
  destinations = [csv_logger.CSVLogger(workdir, label=label, add_uid=False, flush_every=1)]
  if tensorboard:
    destinations.append(tf_summary.TFSummaryLogger(os.path.join(workdir, "tensorboard", label), label=label,
                                                   steps_key=steps_key))
  return loggers.NoneFilter(loggers.Dispatcher(destinations, serialize_fn=loggers.to_numpy))


class ProgressPrinter:
  """One terminal line at most every `every_seconds`: steps, steps/s, latest eval return, ETA."""

  def __init__(self, total_steps: int, every_seconds: float = 5.0, stream=None, start_steps: int = 0):
    self._total = total_steps
    self._every = every_seconds
    self._stream = stream or sys.stdout
    self._start_time = self._last_time = time.time()
    self._start_steps = self._last_steps = start_steps
    self._last_print = -math.inf
    self.latest_eval: Optional[float] = None

  def maybe_print(self, actor_steps: int, learner_steps: Optional[int] = None, force: bool = False) -> None:
    now = time.time()
    if not force and now - self._last_print < self._every:
      return
    rate = (actor_steps - self._last_steps) / max(now - self._last_time, 1e-9)
    overall = (actor_steps - self._start_steps) / max(now - self._start_time, 1e-9)
    eta = (self._total - actor_steps) / overall if overall > 0 else math.inf
    parts = [f"steps {actor_steps}/{self._total}", f"{rate:.0f} steps/s"]
    if learner_steps is not None:
      parts.append(f"learner {learner_steps}")
    parts.append("eval " + ("-" if self.latest_eval is None else f"{self.latest_eval:.1f}"))
    parts.append("ETA " + (_duration(eta) if math.isfinite(eta) else "-"))
    print("[decqn] " + " | ".join(parts), file=self._stream, flush=True)
    self._last_print, self._last_time, self._last_steps = now, now, actor_steps


def _duration(seconds: float) -> str:
  seconds = int(max(seconds, 0))
  return f"{seconds // 3600}h{(seconds % 3600) // 60:02d}m{seconds % 60:02d}s"
