"""The processes of the distributed program: counter, learner, actor and evaluator workers.

Each worker builds its parts from the same DecQNBuilder factories as --launch=single and only adds what a
process needs: a run loop that watches Launchpad's stop event, checkpoints, and the stop condition.
"""
import json
import os
import signal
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
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import NonFiniteLossError
from decqn_acme.checkpointing import Checkpointer
from decqn_acme.evaluation import Evaluator
from decqn_acme.logging import make_logger
from launch.common import environment_factory, workdir_paths
from launch.flags import RunOptions

STATUS_FILE = "status.json"
LEARNER_CHECKPOINTS = os.path.join("checkpoints", "learner")
REPLAY_CHECKPOINTS = os.path.join("checkpoints", "replay")
EVALUATED_AT = "evaluator_actor_steps"  # counter key: the actor step of the newest evaluation
EVALUATIONS = "evaluator_evaluations"
COUNTER_CALL_TIMEOUT = 5.0  # seconds


def write_status(workdir: str, **status: Any) -> None:
  path = os.path.join(workdir, STATUS_FILE)
  with open(path + ".tmp", "w") as f:
    json.dump({**status, "time": time.time()}, f)
  os.replace(path + ".tmp", path)


def read_status(workdir: str) -> dict:
  try:
    with open(os.path.join(workdir, STATUS_FILE)) as f:
      return json.load(f)
  except (OSError, ValueError):
    return {}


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

  def __init__(self, client: Any, timeout: float = COUNTER_CALL_TIMEOUT):
    self._client = type(client)(client.address, call_timeout=timeout)

  def __getattr__(self, method: str):
    function = getattr(self._client, method)

    def call(*args, **kwargs):
      while True:
        try:
          return function(*args, **kwargs)
        except Exception as error:  # pylint: disable=broad-except
          text = str(error).upper()
          if _stopped() or not ("DEADLINE" in text or "UNAVAILABLE" in text):
            raise
          logging.info("courier call %s timed out; retrying", method)

    return call


class CounterNode(counting.Counter):
  """The program's Acme Counter, restored from the newest learner checkpoint so counts continue on resume."""

  def __init__(self, workdir: str):
    super().__init__()
    latest = Checkpointer(os.path.join(workdir, LEARNER_CHECKPOINTS)).latest()
    if latest is not None:
      self.restore(latest[1]["counter"])
      logging.info("counter restored: %s", self.get_counts())


class LearnerNode:
  """Steps the learner on Reverb batches, serves parameters, checkpoints, and stops the program at num_steps."""

  def __init__(self, config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec,
               replay: reverb.Client, counter: counting.Counter, stop_program: Callable[[], None]):
    self._config, self._options = config, options
    # Our own client to the counter with a call deadline: on Ctrl-C the counter process may be gone before the
    # learner's last calls, and a call without a deadline would wait for it forever (and lose the checkpoint).
    counter = _DeadlineClient(counter)
    self._replay, self._counter, self._stop_program = replay, counter, stop_program
    self._last_counts: dict = {}
    builder = DecQNBuilder(config)
    networks = builder.make_networks(spec)
    self._learner = builder.make_learner(
        networks, builder.make_dataset_iterator(replay.server_address), replay, jax.random.PRNGKey(config.seed),
        counter=counting.Counter(counter, "learner", time_delta=1.0),
        logger=make_logger(options.workdir, "learner", "learner_steps"),
        log_every_seconds=options.learner_log_every_seconds)
    self._checkpointer = Checkpointer(os.path.join(options.workdir, LEARNER_CHECKPOINTS))
    latest = self._checkpointer.latest()
    if latest is not None:
      self._learner.restore(latest[1]["learner"])

  def get_variables(self, names: List[str]) -> List[Any]:
    return jax.device_get(self._learner.get_variables(names))

  def save(self, replay: bool = True) -> None:
    """Learner state + counter state in one file, then (unless `replay=False`) Reverb's checkpoint of the table."""
    state = self._learner.save()
    try:
      counts = self._counter.save()
    except Exception:  # pylint: disable=broad-except
      if not _stopped():
        raise
      counts = {"counts": dict(self._last_counts), "cache": {}}  # the counter stopped first: newest counts seen
    steps = int(counts["counts"].get("actor_steps", 0))
    self._checkpointer.save(steps, {"learner": state, "counter": counts})
    if not replay:
      return
    try:
      self._replay.checkpoint()
    except Exception as error:  # pylint: disable=broad-except
      if not _stopped():
        raise
      # On Ctrl-C the replay process stops alongside us: the previous replay checkpoint stays the latest.
      logging.warning("replay checkpoint skipped while stopping: %s", error)
    logging.info("checkpoint at actor step %d, learner step %d", steps, self._learner.num_steps)

  def run(self) -> None:
    last_checkpoint = last_check = time.time()
    status = "stopped"
    try:
      while not _stopped():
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
      if not _stopped():
        raise
      # A counter or replay call failed because the program is stopping: save what we have below.
    # On Ctrl-C / SIGTERM the replay process is stopping too: save the learner at once, keep the last replay
    # checkpoint (Launchpad kills what has not stopped within its termination notice).
    self.save(replay=status == "finished")
    if status == "finished":
      self._drain(until=lambda: self._counter.get_counts().get(EVALUATED_AT, -1) >= self._config.num_steps,
                  timeout=600.0)
    write_status(self._options.workdir, status=status, learner_steps=self._learner.num_steps,
                 actor_steps=int(self._counts().get("actor_steps", 0)))
    self._stop_program()
    if status == "finished":
      # Threaded launches: actor threads leave at their next step once they see the stop; keep them unblocked.
      self._drain(until=lambda: False, timeout=3.0)

  def _counts(self) -> dict:
    """The counter's counts, or the newest ones seen when the counter has already stopped."""
    try:
      self._last_counts = self._counter.get_counts()
    except Exception:  # pylint: disable=broad-except
      if not _stopped():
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
    self._own_process = own_process
    _exit_on_stop(own_process)  # first: a stop during start-up must not leave this process behind
    learner, counter = _DeadlineClient(learner), _DeadlineClient(counter)
    builder = DecQNBuilder(config)
    seed = config.seed * 1000 + actor_id
    self._config, self._counter = config, counter
    actor = builder.make_actor(builder.make_networks(spec), learner, seed=seed, adder=builder.make_adder(replay))
    self._logger = make_logger(options.workdir, "actor", "actor_steps", extra={"actor_id": actor_id})
    self._loop = EnvironmentLoop(
        environment_factory(config, options)(seed), _StopAwareActor(actor),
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
    self._own_process = own_process
    _exit_on_stop(own_process)  # first: a stop during start-up must not leave this process behind
    learner, counter = _DeadlineClient(learner), _DeadlineClient(counter)
    builder = DecQNBuilder(config)
    seed = config.seed * 1000 + 999_983
    self._config, self._counter = config, counter
    actor = builder.make_actor(builder.make_networks(spec), learner, seed=seed, evaluation=True)
    self._evaluator = Evaluator(environment_factory(config, options)(seed), actor, counter,
                                make_logger(options.workdir, "evaluator", "actor_steps"), config.eval_episodes,
                                observers=environments.make_observers(config.env))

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
