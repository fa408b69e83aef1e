"""Learner checkpoints that cannot run code when loaded, written so that a crash never leaves a half file.

`ckpt-<actor steps>.npz` holds the learner state's leaves as plain arrays plus one JSON entry (`__meta__`: key
paths, shapes, dtypes, the counter's state, and the settings the run was started with and their sha256
fingerprint). It is loaded with np.load(allow_pickle=False) and rebuilt into the pytree structure of a template
(a freshly built learner's state), so there is nothing in it to execute. (Before: pickles, which run code.)
"""
import dataclasses
import glob
import hashlib
import json
import os
import re
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from decqn_acme.errors import ConfigError

KEEP_CHECKPOINTS = 3
CHECKPOINT_FORMAT = 1
_META = "__meta__"
StatusCallback = Callable[[str], None]


def warn(message: str) -> None:
  print(f"[decqn] warning: {message}", file=sys.stderr, flush=True)


# --- Atomic files. ------------------------------------------------------------------------------------------------

def _fsync_directory(directory: str) -> None:
  fd = os.open(directory, os.O_RDONLY)
  try:
    os.fsync(fd)
  finally:
    os.close(fd)


def atomic_write(path: str, write: Callable[[Any], None], binary: bool = False) -> None:
  """Writes via a temporary file in the same directory, fsync, rename: readers see the old file or the new one."""
  directory = os.path.dirname(path) or "."
  fd, tmp = tempfile.mkstemp(dir=directory, prefix=os.path.basename(path) + ".", suffix=".tmp")
  try:
    os.fchmod(fd, 0o644)  # mkstemp's 0600 would make config.json and the logs' neighbours private
    with os.fdopen(fd, "wb" if binary else "w") as f:
      write(f)
      f.flush()
      os.fsync(f.fileno())
    os.replace(tmp, path)
  except BaseException:
    if os.path.exists(tmp):
      os.remove(tmp)
    raise
  _fsync_directory(directory)


def write_json(path: str, value: Any) -> None:
  atomic_write(path, lambda f: json.dump(value, f, indent=2, sort_keys=True, default=json_default))


def json_default(value: Any) -> Any:
  if isinstance(value, np.generic):
    return value.item()
  if isinstance(value, np.ndarray):
    return value.tolist()
  raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def fingerprint(settings: Dict[str, Any]) -> str:
  return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()


def differences(old: Dict[str, Any], new: Dict[str, Any]) -> List[Tuple[str, Any, Any]]:
  """(flag, old value, new value) for every setting that differs.

  Only keys present in both are compared: an option added to DecQNConfig after a run was started (absent from
  its config.json) cannot make that run unresumable, and one since removed is not reported either.
  """
  found: Dict[str, Tuple[Any, Any]] = {}
  for key in sorted(set(old) & set(new)):
    a, b = old[key], new[key]
    if key == "env.extra":
      for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
          found.setdefault(f"--{name}", (a.get(name), b.get(name)))
      continue
    if a == b:
      continue
    section, name = key.split(".", 1)
    flag = f"--{name}" if section in ("agent", "env") else f"environment {name}"
    found.setdefault(flag, (a, b))
  flags = [(flag, a, b) for flag, (a, b) in found.items() if flag.startswith("--")]
  # The environment's dims follow from the flags: they are news only when no flag explains them (another version).
  return flags or [(flag, a, b) for flag, (a, b) in found.items()]


def describe(diffs: List[Tuple[str, Any, Any]]) -> str:
  return ", ".join(f"{flag}={b!r} (the run has {a!r})" for flag, a, b in diffs)


@dataclasses.dataclass
class Checkpoint:
  """One learner checkpoint: the learner's state (None when read without a template) and the counter's state."""
  path: str
  step: int  # actor steps
  learner: Any
  counter: Dict[str, Any]
  meta: Dict[str, Any]


def checkpoint_contents(learner_state: Any, counter_state: Dict[str, Any]) -> Tuple[Any, Dict[str, Any]]:
  """The one definition of what a checkpoint holds: the learner's state pytree and the Acme counter's state."""
  return learner_state, {"counts": dict(counter_state.get("counts", {})), "cache": dict(counter_state.get("cache", {}))}


class CheckpointError(Exception):
  """A checkpoint file that cannot be read (truncated, corrupt): skipped for an older one."""


def _flatten(state: Any):
  import jax  # pylint: disable=g-import-not-at-top
  with_paths, treedef = jax.tree_util.tree_flatten_with_path(state)
  keys = [jax.tree_util.keystr(path) for path, _ in with_paths]
  return keys, [np.asarray(leaf) for _, leaf in with_paths], [leaf for _, leaf in with_paths], treedef


class Checkpointer:
  """`ckpt-<actor steps>.npz` files: the learner state's leaves as arrays plus a JSON `__meta__` entry (key
  paths, shapes, dtypes, counter state, the settings' fingerprint). Written atomically; the newest 3 are kept.

  Loading uses np.load(allow_pickle=False) and rebuilds the pytree from a template (a freshly built learner's
  state), so a checkpoint can hold nothing but numbers and cannot run code.
  """

  def __init__(self, directory: str, settings: Optional[Dict[str, Any]] = None, keep: int = KEEP_CHECKPOINTS,
               report: StatusCallback = warn):
    self.directory = directory
    self._settings = settings
    self._keep = keep
    self._report = report

  def save(self, step: int, learner_state: Any, counter_state: Dict[str, Any]) -> str:
    learner_state, counter_state = checkpoint_contents(learner_state, counter_state)
    import jax  # pylint: disable=g-import-not-at-top
    keys, arrays, _, _ = _flatten(jax.device_get(learner_state))
    meta = {"format": CHECKPOINT_FORMAT, "step": int(step), "time": time.time(), "keys": keys,
            "shapes": [list(a.shape) for a in arrays], "dtypes": [a.dtype.str for a in arrays],
            "counter": counter_state, "settings": self._settings,
            "fingerprint": fingerprint(self._settings) if self._settings is not None else None}
    entries = {f"leaf_{i:05d}": array for i, array in enumerate(arrays)}
    entries[_META] = np.array(json.dumps(meta, default=json_default))
    os.makedirs(self.directory, exist_ok=True)
    path = os.path.join(self.directory, f"ckpt-{int(step):012d}.npz")
    atomic_write(path, lambda f: np.savez(f, **entries), binary=True)
    for old in self._paths()[:-self._keep]:
      os.remove(old)
    return path

  def _paths(self) -> List[str]:
    paths = glob.glob(os.path.join(self.directory, "ckpt-*.npz"))
    return sorted(paths, key=lambda p: int(re.search(r"ckpt-(\d+)\.npz$", p).group(1)))

  def _check_format(self) -> None:
    if glob.glob(os.path.join(self.directory, "*.pkl")):
      raise ConfigError(
          f"{self.directory} holds checkpoints in the old pickle format, which this version does not load "
          "(unpickling a file runs code from it); start over with a new --workdir, or delete the workdir's "
          "checkpoints/ directory to train from scratch there")

  def _read(self, path: str, template: Any) -> Checkpoint:
    try:
      with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data[_META][()]))
        leaves = [data[f"leaf_{i:05d}"] for i in range(len(meta["keys"]))]  # reading checks each entry's CRC
    except Exception as error:  # pylint: disable=broad-except  (truncated zip, bad CRC, missing entry, bad JSON)
      raise CheckpointError(f"{type(error).__name__}: {error}") from error
    if meta.get("format") != CHECKPOINT_FORMAT:
      raise ConfigError(f"{path}: checkpoint format {meta.get('format')!r}, this version reads "
                        f"{CHECKPOINT_FORMAT}; start over with a new --workdir")
    self._check_settings(path, meta)
    learner = None
    if template is not None:
      learner = self._unflatten(path, meta, leaves, template)
    return Checkpoint(path=path, step=int(meta["step"]), learner=learner, counter=meta["counter"], meta=meta)

  def _check_settings(self, path: str, meta: Dict[str, Any]) -> None:
    if self._settings is None or meta.get("settings") is None or meta.get("fingerprint") == fingerprint(self._settings):
      return
    diffs = differences(meta["settings"], self._settings)
    if diffs:
      raise ConfigError(f"{path} was written by a run with other settings: {describe(diffs)}; use that run's "
                        "flags, or pass a new --workdir to start another run")

  @staticmethod
  def _unflatten(path: str, meta: Dict[str, Any], leaves: List[np.ndarray], template: Any) -> Any:
    import jax  # pylint: disable=g-import-not-at-top
    keys, arrays, originals, treedef = _flatten(template)
    if keys != meta["keys"]:
      missing = sorted(set(keys) - set(meta["keys"]))[:3]
      extra = sorted(set(meta["keys"]) - set(keys))[:3]
      raise ConfigError(f"{path} does not fit this learner ({len(meta['keys'])} arrays, {len(keys)} expected; "
                        f"missing {missing}, unexpected {extra}): it comes from another agent or code version; "
                        "pass a new --workdir")
    restored = []
    for key, leaf, expected, original in zip(keys, leaves, arrays, originals):
      if leaf.shape != expected.shape or leaf.dtype != expected.dtype:
        raise ConfigError(f"{path} does not fit this learner: {key} is {leaf.dtype}{list(leaf.shape)}, expected "
                          f"{expected.dtype}{list(expected.shape)}; pass a new --workdir")
      restored.append(leaf.item() if isinstance(original, (int, float, bool)) else leaf)
    return jax.tree_util.tree_unflatten(treedef, restored)

  def latest(self, template: Any = None) -> Optional[Checkpoint]:
    """The newest checkpoint that reads back; each skipped file gets one reported line.

    None when there is no checkpoint; ConfigError when there are checkpoints but none is readable, when they are
    old pickles, or when one belongs to other settings or another learner (`template` given).
    """
    self._check_format()
    paths = self._paths()
    skipped = []
    for path in reversed(paths):
      try:
        checkpoint = self._read(path, template)
      except CheckpointError as error:
        self._report(f"skipped checkpoint {path}: unreadable ({error}); trying the previous one")
        skipped.append(os.path.basename(path))
        continue
      return checkpoint
    if skipped:
      raise ConfigError(f"no readable learner checkpoint in {self.directory} (unreadable: {', '.join(skipped)}); "
                        "delete them to train from scratch in this workdir, or pass a new --workdir")
    return None
