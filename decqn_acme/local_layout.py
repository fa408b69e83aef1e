"""Single-process pacing: the actor steps the learner so samples-per-insert holds without a blocking limiter.

After `min_replay_size` environment steps, the learner takes one SGD step per `batch_size / samples_per_insert`
environment steps (8 at the paper's 256 / 32), exactly the ratio the distributed rate limiter enforces.

The SGD steps run on a learner thread (XLA releases the GIL), so the environment loop acts on the parameters of
the last finished step while the next one computes: acting and learning overlap instead of adding up, and the
ratio still holds because the loop waits for step k before it asks for step k+1.
"""
import concurrent.futures
from typing import Callable, Optional

import dm_env
from acme import core

from decqn_acme.agents.decqn.config import DecQNConfig


class LearningActor(core.Actor):
  """Wraps an actor; its `update()` (called by EnvironmentLoop after every step) also drives the learner."""

  def __init__(self, actor: core.Actor, learner: core.Learner, config: DecQNConfig, start_env_steps: int = 0,
               start_learner_steps: int = 0, on_step: Optional[Callable[[int, int], None]] = None,
               overlap: bool = True):
    self._actor = actor
    self._learner = learner
    # Items reach the table a few steps behind the adder (n-step window, in-flight writes): start a bit later.
    self._warmup = config.min_replay_size + config.n_step + 8
    self._sgd_per_env_step = config.samples_per_insert / config.batch_size
    self.env_steps = start_env_steps
    self.learner_steps = start_learner_steps  # SGD steps requested (the in-flight ones included)
    self._inserts_this_process = 0  # replay is refilled after a restart before learning resumes
    self._learner_base = start_learner_steps
    self._on_step = on_step
    self._executor = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="learner") if overlap else None
    self._in_flight: Optional[concurrent.futures.Future] = None

  def select_action(self, observation):
    return self._actor.select_action(observation)

  def observe_first(self, timestep: dm_env.TimeStep) -> None:
    self._actor.observe_first(timestep)

  def observe(self, action, next_timestep: dm_env.TimeStep) -> None:
    self._actor.observe(action, next_timestep)

  def _learn(self, num_steps: int) -> None:
    for _ in range(num_steps):
      self._learner.step()

  def wait(self) -> None:
    """Blocks until the in-flight SGD steps are done (re-raising their error, e.g. a non-finite loss)."""
    if self._in_flight is not None:
      future, self._in_flight = self._in_flight, None
      future.result()

  def update(self, wait: bool = False) -> None:
    self.env_steps += 1
    self._inserts_this_process += 1
    if self._inserts_this_process >= self._warmup:
      owed = int((self._inserts_this_process - self._warmup + 1) * self._sgd_per_env_step) + self._learner_base
      if owed > self.learner_steps:
        self.wait()
        todo, self.learner_steps = owed - self.learner_steps, owed
        if self._executor is None:
          self._learn(todo)
        else:
          self._in_flight = self._executor.submit(self._learn, todo)
    else:
      self._learner_base = self.learner_steps
    self._actor.update(wait)
    if self._on_step is not None:
      self._on_step(self.env_steps, self.learner_steps)
