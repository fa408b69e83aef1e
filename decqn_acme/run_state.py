"""A run's state on disk: the workdir layout, config.json, the lock, status.json and the learner checkpoints.

Every launch type (launch/single.py, the Launchpad nodes in launch/nodes.py, decqn-video) reads and writes the
workdir only through this module, so the guarantees hold for all of them:

  * a crash or a full disk never leaves a half-written file that is read later: every file is written to a
    temporary name, fsync'd and renamed; a checkpoint that is truncated anyway is skipped for the newest valid one;
  * a rerun with flags that change what the agent computes is refused before config.json is overwritten;
  * two runs never share a workdir: the launcher holds an OS lock (flock) on `.lock` for the run's life, which
    the kernel releases when the process ends, crashed or not;
  * a checkpoint cannot execute code when loaded: arrays in an `.npz` (loaded with allow_pickle=False) plus JSON
    (the format is decqn_acme/checkpointing.py).

Nothing here imports JAX at module level: the sweep runner imports this module for `read_status`.
"""
import datetime
import fcntl
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from typing import Any, Dict, Optional, Tuple

from decqn_acme.checkpointing import (Checkpoint, Checkpointer, describe, differences, json_default, warn,
                                      write_json)
from decqn_acme.errors import ConfigError

CONFIG_FILE = "config.json"
STATUS_FILE = "status.json"
LOCK_FILE = ".lock"
LEARNER_CHECKPOINTS = os.path.join("checkpoints", "learner")
REPLAY_CHECKPOINTS = os.path.join("checkpoints", "replay")
# Reverb restores a table with the rate limiter it was checkpointed with, so the in-process table of
# --launch=single (a min-size limiter) and the distributed table (a samples-per-insert ratio, which would deadlock
# a process that both inserts and samples) keep separate checkpoints under checkpoints/replay/.
REPLAY_FAMILIES = {False: "single", True: "distributed"}

# Agent fields that may change when a run is resumed: they change how long or how often, not what is computed.
# Every "run" field (workdir, launch, num_actors, cadences, video_every) may change too, except env_options.
RESUMABLE_AGENT_FIELDS = frozenset({"num_steps", "eval_every", "eval_episodes", "variable_update_period"})


def read_json(path: str) -> dict:
  """A JSON object file's content; {} when it is missing, unreadable or not an object."""
  try:
    with open(path) as f:
      value = json.load(f)
    return value if isinstance(value, dict) else {}
  except (OSError, ValueError):
    return {}


# --- The workdir. -------------------------------------------------------------------------------------------------

def prepare_workdir(workdir: str) -> None:
  """Creates the workdir and proves it is writable by writing a file there (permission bits say nothing for
  root, and a read-only mount ignores them): ConfigError with the OS's reason otherwise."""
  try:
    os.makedirs(workdir, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=workdir, prefix=".write-test-"):
      pass
  except OSError as error:
    raise ConfigError(f"--workdir={workdir} cannot be used: {error.strerror or error} "
                      f"({error.filename or workdir}); pass a directory you can write to") from error


class WorkdirLock:
  """An exclusive flock on `workdir/.lock`, held by the launching process for the run's life.

  The kernel drops it when the process ends (also on a crash or SIGKILL), so a stale lock cannot block a resume.
  The descriptor is not inherited by child processes, so Launchpad's local_mp nodes are never blocked by it.
  """

  def __init__(self, workdir: str):
    self.path = os.path.join(workdir, LOCK_FILE)
    self._fd: Optional[int] = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
      fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      holder = read_json(self.path)
      os.close(self._fd)
      self._fd = None
      raise ConfigError(
          f"--workdir={workdir} is in use by another run (pid {holder.get('pid', '?')}, started "
          f"{holder.get('started', '?')}); wait for it to end or stop it, or pass another --workdir") from None
    holder = {"pid": os.getpid(), "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
              "command": sys.argv}
    os.ftruncate(self._fd, 0)
    os.pwrite(self._fd, json.dumps(holder).encode(), 0)

  def release(self) -> None:
    if self._fd is not None:
      os.close(self._fd)  # closing the descriptor releases the flock
      self._fd = None


def resolved_config(agent: Dict[str, Any], run: Dict[str, Any], observation_shape, num_action_dims: int,
                    num_bins: int) -> Dict[str, Any]:
  """config.json's content: the agent config, the run options and the environment's dims (JSON types only)."""
  resolved = {"agent": agent, "run": run,
              "environment": {"observation_shape": list(observation_shape), "num_action_dims": int(num_action_dims),
                              "num_bins": int(num_bins)}}
  return json.loads(json.dumps(resolved, default=json_default))


def read_config(workdir: str) -> Optional[Dict[str, Any]]:
  path = os.path.join(workdir, CONFIG_FILE)
  if not os.path.exists(path):
    return None
  try:
    with open(path) as f:
      return json.load(f)
  except ValueError as error:
    raise ConfigError(f"{path} is not valid JSON ({error}); pass a new --workdir, or delete the file to "
                      "resume with the current flags") from error


def write_config(workdir: str, resolved: Dict[str, Any]) -> str:
  path = os.path.join(workdir, CONFIG_FILE)
  write_json(path, resolved)
  return path


def identity(resolved: Dict[str, Any]) -> Dict[str, Any]:
  """The settings that change what the agent computes, flattened to 'section.name' -> value.

  Everything in config.json except the run's cadences and sizes (RESUMABLE_AGENT_FIELDS and every 'run' field
  other than env_options). Suite-specific environment options (`extra`) are one dict entry, compared key by key.
  """
  out: Dict[str, Any] = {}
  for name, value in resolved.get("agent", {}).items():
    if name not in RESUMABLE_AGENT_FIELDS:
      out[f"agent.{name}"] = value
  for name, value in resolved.get("run", {}).get("env_options", {}).items():
    out[f"env.{name}"] = {str(k): v for k, v in value} if name == "extra" else value
  for name, value in resolved.get("environment", {}).items():
    out[f"environment.{name}"] = value
  return json.loads(json.dumps(out, default=json_default))


def check_same_run(workdir: str, resolved: Dict[str, Any]) -> None:
  """ConfigError naming the flags that differ from the workdir's config.json (if it has one)."""
  old = read_config(workdir)
  if old is None:
    return
  diffs = differences(identity(old), identity(resolved))
  if diffs:
    raise ConfigError(f"--workdir={workdir} holds a run with other settings: {describe(diffs)}; rerun with that "
                      "run's flags to resume it, or pass a new --workdir to start another run")


# --- status.json. -------------------------------------------------------------------------------------------------

def write_status(workdir: str, **status: Any) -> None:
  """The run's final status: finished | stopped | non_finite_loss, with learner and actor steps."""
  write_json(os.path.join(workdir, STATUS_FILE), {**status, "time": time.time()})


def read_status(workdir: str) -> dict:
  return read_json(os.path.join(workdir, STATUS_FILE))


def clear_status(workdir: str) -> None:
  """A running (or crashed) run has no status: a stale 'finished' must not describe it."""
  try:
    os.remove(os.path.join(workdir, STATUS_FILE))
  except FileNotFoundError:
    pass


# --- Checkpoints. -------------------------------------------------------------------------------------------------

def learner_checkpointer(workdir: str, resolved: Optional[Dict[str, Any]] = None) -> Checkpointer:
  """The learner checkpoints of a workdir; with `resolved` (config.json's content) saves carry its settings'
  fingerprint and loads refuse checkpoints of other settings."""
  return Checkpointer(os.path.join(workdir, LEARNER_CHECKPOINTS), identity(resolved) if resolved else None)


def learner_template(config: Any, spec: Any) -> Any:
  """A freshly initialised learner state for `config` (a DecQNConfig) and an environment spec: the structure,
  shapes and dtypes a checkpoint must match to be loaded (cheap: initialises the parameters, compiles nothing)."""
  import jax  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import DecQNBuilder  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.learning import init_training_state  # pylint: disable=g-import-not-at-top
  networks = DecQNBuilder(config).make_networks(spec)
  from decqn_acme import seeding  # pylint: disable=g-import-not-at-top
  return jax.device_get(init_training_state(networks, config, seeding.learner_key(config.seed)))


# --- Replay checkpoints. ------------------------------------------------------------------------------------------

def replay_checkpoint_dir(workdir: str, rate_limited: bool) -> str:
  """Reverb's checkpoint directory for the single-process table (rate_limited=False) or the distributed one."""
  return os.path.join(workdir, REPLAY_CHECKPOINTS, REPLAY_FAMILIES[rate_limited])


def replay_checkpointer(workdir: str, rate_limited: bool):
  """Reverb's own checkpointer: the server loads the newest checkpoint there on start, client.checkpoint() saves.

  A workdir whose replay was saved by the other launch family keeps that checkpoint untouched but starts with an
  empty table (the checkpoint carries the other family's rate limiter), with one line saying so.
  """
  import reverb  # pylint: disable=g-import-not-at-top
  other = replay_checkpoint_dir(workdir, not rate_limited)
  directory = replay_checkpoint_dir(workdir, rate_limited)
  if _has_entries(other) and not _has_entries(directory):
    warn(f"the replay checkpoint in {other} was written by a "
          f"{'distributed' if not rate_limited else 'single-process'} launch (another rate limiter): this launch "
          "starts with an empty replay table")
  return reverb.checkpointers.DefaultCheckpointer(path=directory)


def _has_entries(directory: str) -> bool:
  return os.path.isdir(directory) and bool(os.listdir(directory))


def drop_other_replay(workdir: str, rate_limited: bool) -> None:
  """After this family's first replay checkpoint, the other family's one is older than the learner: remove it, so
  a later launch of that family cannot resume a replay that no longer matches the learner."""
  shutil.rmtree(replay_checkpoint_dir(workdir, not rate_limited), ignore_errors=True)


class ReplaySaver:
  """Reverb checkpoints of a table on a helper thread, at most one at a time.

  Saving the table takes minutes at 1e6 items on a 2-core machine (README: What a workdir guarantees); the
  training loop keeps running meanwhile. Reverb marks a checkpoint complete only once fully written, so one cut
  short by the process ending is never loaded: the previous one stays the latest.
  """

  def __init__(self, client: Any, workdir: str, rate_limited: bool):
    self._client, self._workdir, self._rate_limited = client, workdir, rate_limited
    self._thread: Optional[threading.Thread] = None
    self.error: Optional[BaseException] = None

  @property
  def busy(self) -> bool:
    return self._thread is not None and self._thread.is_alive()

  def start(self) -> bool:
    """Starts a checkpoint unless one is in flight; True if one started."""
    if self.busy:
      return False
    self._thread = threading.Thread(target=self._save, name="replay-checkpoint", daemon=True)
    self._thread.start()
    return True

  def _save(self) -> None:
    try:
      self._client.checkpoint()
      drop_other_replay(self._workdir, self._rate_limited)
    except Exception as error:  # pylint: disable=broad-except  (reported by wait(); the last checkpoint stays)
      self.error = error

  def wait(self) -> None:
    """Waits for the checkpoint in flight; a KeyboardInterrupt (a second Ctrl-C) still interrupts the wait."""
    while self.busy:
      self._thread.join(timeout=0.5)
    if self.error is not None:
      error, self.error = self.error, None
      warn(f"replay checkpoint failed ({type(error).__name__}: {error}); the previous one stays the latest")


# --- Starting a run. ----------------------------------------------------------------------------------------------

def start(workdir: str, resolved: Dict[str, Any], template: Any = None) -> Tuple[WorkdirLock, Optional[Checkpoint]]:
  """Everything a launcher does to the workdir before a process starts, in an order that writes nothing a
  refused run could damage: create and probe the directory, take the lock, compare with config.json, find the
  newest readable checkpoint (matching settings and, given `template`, the learner's arrays), and only then
  clear the old status and write config.json. Returns the held lock and the checkpoint to resume from."""
  prepare_workdir(workdir)
  lock = WorkdirLock(workdir)
  try:
    check_same_run(workdir, resolved)
    checkpoint = learner_checkpointer(workdir, resolved).latest(template)
    clear_status(workdir)
    write_config(workdir, resolved)
  except BaseException:
    lock.release()
    raise
  return lock, checkpoint
