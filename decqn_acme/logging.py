"""Loggers for every process: CSV under workdir/logs/<label>/logs.csv and TensorBoard under workdir/tensorboard/."""
import csv
import fcntl
import math
import os
import sys
import time
from typing import Any, Dict, Optional

from acme.utils import loggers
from acme.utils.loggers import tf_summary

# Training episodes reach TensorBoard at most once a second (every one still goes to the CSV), as Acme's default
# loggers do: a TensorBoard write costs ~2 ms of TF op dispatch (measured: 2.3 ms vs 0.07 ms per row), i.e. ~2 ms
# per environment step on the 1-step matrix games, where every step is an episode.
ACTOR_TENSORBOARD_EVERY_SECONDS = 1.0


class SharedCSVLogger(loggers.Logger):
  """Appends rows to `<workdir>/logs/<label>/logs.csv`, safe for several processes writing one file.

  Unlike Acme's CSVLogger, each row is written under an exclusive file lock and flushed, the header is written
  once by whoever finds the file empty, and a resumed run (or another actor process) reuses the existing header,
  so N actors and a restarted run all append to one consistent file.
  """

  def __init__(self, workdir: str, label: str, extra: Optional[Dict[str, Any]] = None):
    directory = os.path.join(workdir, "logs", label)
    os.makedirs(directory, exist_ok=True)
    self.file_path = os.path.join(directory, "logs.csv")
    self._extra = dict(extra or {})
    self._fields: Optional[list] = None

  def write(self, data: loggers.LoggingData) -> None:
    row = {**self._extra, **loggers.to_numpy(data)}
    with open(self.file_path, "a+", newline="") as f:
      fcntl.flock(f, fcntl.LOCK_EX)
      try:
        if self._fields is None:
          f.seek(0)
          header = f.readline().strip()
          self._fields = header.split(",") if header else sorted(row)
          if not header:
            csv.writer(f).writerow(self._fields)
        f.seek(0, os.SEEK_END)
        csv.DictWriter(f, fieldnames=self._fields, extrasaction="ignore").writerow(row)
        f.flush()
      finally:
        fcntl.flock(f, fcntl.LOCK_UN)

  def close(self) -> None:
    pass


def make_logger(workdir: str, label: str, steps_key: Optional[str] = None, tensorboard: bool = True,
                extra: Optional[Dict[str, Any]] = None, tensorboard_every_seconds: float = 0.0) -> loggers.Logger:
  """CSV (locked and flushed every row, so a crash never loses a written row) plus TensorBoard scalars.

  `extra` columns (e.g. actor_id) are added to every CSV row. With `tensorboard_every_seconds` > 0, TensorBoard
  gets at most one row per that many seconds (the CSV still gets every row).
  """
  destinations = [SharedCSVLogger(workdir, label, extra)]
  if tensorboard:
    suffix = "".join(f"_{k}{v}" for k, v in sorted((extra or {}).items()))
    summary: loggers.Logger = tf_summary.TFSummaryLogger(os.path.join(workdir, "tensorboard", label + suffix),
                                                         label=label, steps_key=steps_key)
    if tensorboard_every_seconds > 0:
      summary = loggers.TimeFilter(summary, tensorboard_every_seconds)
    destinations.append(summary)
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
