"""The processes of the distributed program: counter, learner, actor and evaluator workers.

Each worker builds its parts from the same DecQNBuilder factories as --launch=single and only adds what a
process needs: a run loop that watches Launchpad's stop event, checkpoints, and the stop condition.
"""
import faulthandler
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, List, Optional

import jax
import launchpad as lp
import reverb
from absl import logging
from acme import core, specs
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting

from decqn_acme import environments
from decqn_acme import run_state
from decqn_acme import seeding
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import NonFiniteLossError
from decqn_acme.evaluation import Evaluator, VideoOptions
from decqn_acme.logging import ACTOR_TENSORBOARD_EVERY_SECONDS, make_logger
from launch.common import environment_factory, resolved_config
from launch.flags import RunOptions

EVALUATED_AT = "evaluator_actor_steps"  # counter key: the actor step of the newest evaluation
EVALUATIONS = "evaluator_evaluations"
COUNTER_CALL_TIMEOUT = 5.0  # seconds
# The learner's calls to the counter: a call to a peer that has stopped waits for its whole deadline (courier
# waits for the server to come back), and the learner must save and exit within Launchpad's 10 s notice.
LEARNER_COUNTER_CALL_TIMEOUT = 1.0  # seconds
STOP_GRACE_SECONDS = 4.0  # after SIGTERM/SIGINT, the learner's own stop path gets this long before the watchdog saves
EXIT_GRACE_SECONDS = 2.0  # ... and the process this much longer to exit by itself (Launchpad kills at 10 s)


# The workdir's files belong to decqn_acme.run_state (one layout for every launch type); re-exported for callers.
STATUS_FILE = run_state.STATUS_FILE
LEARNER_CHECKPOINTS = run_state.LEARNER_CHECKPOINTS
write_status = run_state.write_status
read_status = run_state.read_status


def _dump_stacks_on_sigusr2() -> None:
  """`kill -USR2 <pid>` prints every thread's Python stack to the process's log under workdir/processes/."""
  faulthandler.register(signal.SIGUSR2, all_threads=True)


def _exit_on_stop(own_process: bool) -> None:
  """Actors and evaluators hold no state worth saving and may sit in a blocking Reverb insert (the rate limiter
  holds inserts once the learner stops sampling): on the program's stop a node in its own process exits at once,
  never left behind. (Threaded launches share one process: there the stopped Reverb server unblocks them.)"""
  if own_process:
    lp.register_stop_handler(lambda: os._exit(0))  # pylint: disable=protected-access
    # SIGTERM (Launchpad's stop) and SIGINT (Ctrl-C) end this process at the OS level, even while its main
    # thread sits in a C++ call (a Reverb insert, an RPC) where Python-level signal handlers never run.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if _stopped():  # the stop came while this process was still starting up
      os._exit(0)  # pylint: disable=protected-access


def _stopped(timeout: float = 0.0) -> bool:
  return lp.wait_for_stop(timeout) if timeout > 0 else lp.stop_event().is_set()


class _DeadlineClient:
  """A courier client whose calls carry a deadline and are retried while the peer is busy or starting.

  Courier calls wait for a peer forever by default; a process blocked in such a call never runs its Python signal
  handlers, so a peer that stopped first (Ctrl-C reaches every process at once) would leave it behind. With a
  deadline the call returns control regularly, and a pending stop is acted on.
  """

  def __init__(self, client: Any, timeout: float = COUNTER_CALL_TIMEOUT, stopping: Callable[[], bool] = _stopped):
    self._client = type(client)(client.address, call_timeout=timeout)
    self._stopping = stopping

  def __getattr__(self, method: str):
    function = getattr(self._client, method)

    def call(*args, **kwargs):
      while True:
        try:
          return function(*args, **kwargs)
        except Exception as error:  # pylint: disable=broad-except
          text = str(error).upper()
          if self._stopping() or not ("DEADLINE" in text or "UNAVAILABLE" in text):
            raise
          logging.info("courier call %s timed out; retrying", method)

    return call


class _StopWatchdog:
  """Sees SIGTERM/SIGINT the moment they arrive and guarantees the process ends inside Launchpad's notice.

  Python runs signal handlers only on the main thread between bytecodes, so a learner whose main thread sits in a
  long C++ call (XLA compiling the first step under load, an RPC to a peer that already stopped) learns of the stop
  late, and Launchpad SIGKILLs whatever has not ended 10 s after the stop. `signal.set_wakeup_fd` has the C-level
  handler write the signal number to a pipe at once; this thread reads it, gives the main thread's own stop path
  `grace` seconds, then calls `on_timeout` (an emergency save) and ends the process.
  """

  def __init__(self, on_timeout: Callable[[], None], grace: float = STOP_GRACE_SECONDS,
               exit_grace: float = EXIT_GRACE_SECONDS):
    self.signalled = threading.Event()
    self.done = threading.Event()  # set by the main thread once its stop path has saved and written the status
    self._on_timeout, self._grace, self._exit_grace = on_timeout, grace, exit_grace
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)  # main thread only: raises ValueError elsewhere
    threading.Thread(target=self._watch, args=(read_fd,), name="stop-watchdog", daemon=True).start()

  def _watch(self, read_fd: int) -> None:
    while True:
      data = os.read(read_fd, 64)  # one byte per signal caught (Launchpad's SIGALRM countdown included)
      if signal.SIGTERM in data or signal.SIGINT in data:
        break
    self.signalled.set()
    if not self.done.wait(self._grace):
      logging.warning("stop path still busy %.0f s after the signal; saving from the watchdog", self._grace)
      try:
        self._on_timeout()
      except Exception:  # pylint: disable=broad-except
        logging.exception("emergency save failed; the previous checkpoint stays the latest")
    self.done.wait(self._exit_grace)
    time.sleep(0.2 if self.done.is_set() else 0.0)  # a normal exit in progress usually completes in this time
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # pylint: disable=protected-access


class CounterNode(counting.Counter):
  """The program's Acme Counter, restored from the newest learner checkpoint so counts continue on resume."""

  def __init__(self, workdir: str):
    super().__init__()
    latest = run_state.learner_checkpointer(workdir).latest()  # the launcher validated it before the start
    if latest is not None:
      self.restore(latest.counter)
      logging.info("counter restored: %s", self.get_counts())


class LearnerNode:
  """Steps the learner on Reverb batches, serves parameters, checkpoints, and stops the program at num_steps."""

  def __init__(self, config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec,
               replay: reverb.Client, counter: counting.Counter, stop_program: Callable[[], None],
               own_process: bool = True):
    _dump_stacks_on_sigusr2()
    self._finish_lock = threading.Lock()
    self._status_written = False
    self._config, self._options = config, options
    self._last_counts: dict = {}
    self._built = False
    self._watchdog = _StopWatchdog(self._emergency_save) if own_process else None
    # Our own client to the counter with a short call deadline: on Ctrl-C the counter process may stop before
    # the learner, and a call in flight then returns only at its deadline; the stop path itself makes no calls.
    counter = _DeadlineClient(counter, timeout=LEARNER_COUNTER_CALL_TIMEOUT, stopping=self._stopping)
    self._replay, self._counter, self._stop_program = replay, counter, stop_program
    builder = DecQNBuilder(config)
    networks = builder.make_networks(spec)
    self._learner = builder.make_learner(
        networks, builder.make_dataset_iterator(replay.server_address), replay, seeding.learner_key(config.seed),
        counter=counting.Counter(counter, "learner", time_delta=1.0),
        logger=make_logger(options.workdir, "learner", "learner_steps"),
        log_every_seconds=options.learner_log_every_seconds)
    self._checkpointer = run_state.learner_checkpointer(options.workdir, resolved_config(config, options, spec))
    latest = self._checkpointer.latest(template=self._learner.save())
    if latest is not None:
      self._learner.restore(latest.learner)
    self._built = True

  def get_variables(self, names: List[str]) -> List[Any]:
    return jax.device_get(self._learner.get_variables(names))

  def _stopping(self) -> bool:
    """Launchpad's stop event, or a stop signal the watchdog saw before the main thread could handle it."""
    return _stopped() or (self._watchdog is not None and self._watchdog.signalled.is_set())

  def _finish(self, status: str, save: bool) -> None:
    """Saves (if `save`) and writes the final status, once: from the main thread or, late, from the watchdog."""
    with self._finish_lock:
      if self._status_written:
        return
      if save:
        self.save(replay=False)
      write_status(self._options.workdir, status=status, learner_steps=self._learner.num_steps,
                   actor_steps=int(self._counts().get("actor_steps", 0)))
      self._status_written = True

  def _emergency_save(self) -> None:
    if not self._built:  # stopped while still being built (or restored): nothing new to save
      write_status(self._options.workdir, status="stopped", learner_steps=0, actor_steps=0)
      return
    if self._finish_lock.acquire(timeout=2.0):  # else the main thread is saving right now: leave it be
      self._finish_lock.release()
      self._finish("stopped", save=True)

  def save(self, replay: bool = True) -> None:
    """Learner state + counter state in one file, then (unless `replay=False`) Reverb's checkpoint of the table."""
    state = self._learner.save()
    if self._stopping():  # the counter may be gone already: keep the newest counts seen (at most ~1 s old)
      counts = {"counts": dict(self._last_counts), "cache": {}}
    else:
      try:
        counts = self._counter.save()
      except Exception:  # pylint: disable=broad-except
        if not self._stopping():
          raise
        counts = {"counts": dict(self._last_counts), "cache": {}}
    steps = int(counts["counts"].get("actor_steps", 0))
    self._checkpointer.save(steps, state, counts)
    if not replay:
      return
    try:
      self._replay.checkpoint()
      run_state.drop_other_replay(self._options.workdir, rate_limited=True)
    except Exception as error:  # pylint: disable=broad-except
      if not self._stopping():
        raise
      # On Ctrl-C the replay process stops alongside us: the previous replay checkpoint stays the latest.
      logging.warning("replay checkpoint skipped while stopping: %s", error)
    logging.info("checkpoint at actor step %d, learner step %d", steps, self._learner.num_steps)

  def run(self) -> None:
    last_checkpoint = last_check = time.time()
    status = "stopped"
    try:
      while not self._stopping():
        self._learner.step(timeout=1.0)
        now = time.time()
        if now - last_check >= 1.0:
          last_check = now
          self._last_counts = self._counter.get_counts()
          if self._last_counts.get("actor_steps", 0) >= self._config.num_steps:
            status = "finished"
            break
        if now - last_checkpoint >= self._options.checkpoint_every_seconds:
          self.save()
          last_checkpoint = now
    except NonFiniteLossError as error:
      logging.error("%s", error)
      print(f"[decqn] error: {error}", flush=True)
      write_status(self._options.workdir, status="non_finite_loss", message=str(error))
      self._stop_program()
      return
    except Exception:  # pylint: disable=broad-except
      if not self._stopping():
        raise
      # A counter or replay call failed because the program is stopping: save what we have below.
    if status == "finished":
      self.save(replay=True)
      self._drain(until=lambda: self._counter.get_counts().get(EVALUATED_AT, -1) >= self._config.num_steps,
                  timeout=600.0)
      self._finish(status, save=False)
    else:
      # On Ctrl-C / SIGTERM the replay process is stopping too: save the learner at once, keep the last replay
      # checkpoint (Launchpad kills what has not stopped within its termination notice).
      self._finish(status, save=True)
    if self._watchdog is not None:
      self._watchdog.done.set()
    self._stop_program()
    if status == "finished":
      # Threaded launches: actor threads leave at their next step once they see the stop; keep them unblocked.
      self._drain(until=lambda: False, timeout=3.0)

  def _counts(self) -> dict:
    """The counter's counts, or the newest ones seen when the program is stopping (the counter may be gone)."""
    if self._stopping():
      return self._last_counts
    try:
      self._last_counts = self._counter.get_counts()
    except Exception:  # pylint: disable=broad-except
      if not self._stopping():
        raise
    return self._last_counts

  def _drain(self, until: Callable[[], bool], timeout: float) -> None:
    """Consumes (and drops) batches until `until()` or `timeout`, so rate-limited inserts never block."""
    deadline = time.time() + timeout
    while time.time() < deadline and not until():
      self._learner.discard_batch(timeout=0.2)


class _ProgramStopping(Exception):
  """Raised inside an episode when the program stops (threaded launches: the thread then returns)."""


class _StopAwareActor(core.Actor):
  """Forwards to the actor; leaves the episode at the first step after the program's stop."""

  def __init__(self, actor: core.Actor):
    self._actor = actor

  def select_action(self, observation):
    return self._actor.select_action(observation)

  def observe_first(self, timestep) -> None:
    self._actor.observe_first(timestep)

  def observe(self, action, next_timestep) -> None:
    if _stopped():
      raise _ProgramStopping()
    self._actor.observe(action, next_timestep)

  def update(self, wait: bool = False) -> None:
    self._actor.update(wait)


class ActorNode:
  """An environment loop with its own seed and environment, inserting n-step transitions into Reverb."""

  def __init__(self, config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec, actor_id: int,
               replay: reverb.Client, learner: Any, counter: counting.Counter, own_process: bool = True):
    _exit_on_stop(own_process)  # first: a stop during start-up must not leave this process behind
    _dump_stacks_on_sigusr2()
    learner, counter = _DeadlineClient(learner), _DeadlineClient(counter)
    builder = DecQNBuilder(config)
    seeds = seeding.actor_seeds(config.seed, actor_id)
    self._config, self._counter = config, counter
    actor = builder.make_actor(builder.make_networks(spec), learner, seed=seeds.actor, adder=builder.make_adder(replay))
    self._logger = make_logger(options.workdir, "actor", "actor_steps", extra={"actor_id": actor_id},
                               tensorboard_every_seconds=ACTOR_TENSORBOARD_EVERY_SECONDS)
    self._loop = EnvironmentLoop(
        environment_factory(config, options)(seeds.environment), _StopAwareActor(actor),
        counter=counting.Counter(counter, "actor", time_delta=0.0), logger=self._logger,
        label=f"actor_{actor_id}", observers=environments.make_observers(config.env))

  def run(self) -> None:
    try:
      while not _stopped():
        if self._counter.get_counts().get("actor_steps", 0) >= self._config.num_steps:
          lp.wait_for_stop()  # done acting: the learner stops the program after the final evaluation
          return
        self._logger.write(self._loop.run_episode())
    except _ProgramStopping:
      return


class EvaluatorNode:
  """Greedy episodes every eval_every actor steps, on the learner's newest parameters."""

  def __init__(self, config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec, learner: Any,
               counter: counting.Counter, own_process: bool = True):
    _exit_on_stop(own_process)  # first: a stop during start-up must not leave this process behind
    _dump_stacks_on_sigusr2()
    learner, counter = _DeadlineClient(learner), _DeadlineClient(counter)
    builder = DecQNBuilder(config)
    seeds = seeding.evaluator_seeds(config.seed)
    self._config, self._counter = config, counter
    actor = builder.make_actor(builder.make_networks(spec), learner, seed=seeds.actor, evaluation=True)
    self._evaluator = Evaluator(environment_factory(config, options)(seeds.environment), actor, counter,
                                make_logger(options.workdir, "evaluator", "actor_steps"), config.eval_episodes,
                                observers=environments.make_observers(config.env),
                                video=VideoOptions.for_workdir(options.workdir, options.video_every))

  def run(self) -> None:
    counts = self._counter.get_counts()
    evaluated_at: Optional[int] = counts.get(EVALUATED_AT) if counts.get(EVALUATIONS, 0) else None
    every = self._config.eval_every
    next_eval = 0 if evaluated_at is None else (evaluated_at // every + 1) * every
    while not _stopped(0.5):
      steps = int(self._counter.get_counts().get("actor_steps", 0))
      if steps >= next_eval or steps >= self._config.num_steps and (evaluated_at or -1) < self._config.num_steps:
        self._evaluator.evaluate(steps)
        self._counter.increment(**{EVALUATED_AT: steps - (evaluated_at or 0), EVALUATIONS: 1})
        evaluated_at = steps
        next_eval = (steps // every + 1) * every
