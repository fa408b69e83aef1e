"""Atomic, numpy-pickled checkpoints of JAX/Python state (no TF savers: acme.jax.savers needs sonnet)."""
import glob
import os
import pickle
import re
from typing import Any, Optional, Tuple

import jax


class Checkpointer:
  """Writes `<directory>/ckpt-<step>.pkl` via a temp file + rename, keeps the newest `keep` files."""

  def __init__(self, directory: str, keep: int = 3):
    self._directory = directory
    self._keep = keep
    os.makedirs(directory, exist_ok=True)

  @property
  def directory(self) -> str:
    return self._directory

  def save(self, step: int, state: Any) -> str:
    state = jax.device_get(state)  # device arrays -> numpy; Python numbers stay Python numbers
    path = os.path.join(self._directory, f"ckpt-{step:012d}.pkl")
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
      pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
      f.flush()
      os.fsync(f.fileno())
    os.replace(tmp, path)
    for old in self._all()[:-self._keep]:
      os.remove(old)
    return path

  def _all(self):
    paths = glob.glob(os.path.join(self._directory, "ckpt-*.pkl"))
    return sorted(paths, key=lambda p: int(re.search(r"ckpt-(\d+)\.pkl$", p).group(1)))

  def latest(self) -> Optional[Tuple[int, Any]]:
    paths = self._all()
    if not paths:
      return None
    with open(paths[-1], "rb") as f:
      state = pickle.load(f)
    return int(re.search(r"ckpt-(\d+)\.pkl$", paths[-1]).group(1)), state
