"""Epsilon-greedy decoupled actor: per-dimension argmax of the max over critics, per-dimension exploration."""
import concurrent.futures
from typing import Optional

import dm_env
import jax
import numpy as np
from acme import adders, core

from decqn_acme.agents.decqn.networks import DecQNNetworks, Params, greedy_action


class ParameterClient:
  """Pulls the learner's parameters every `update_period` actor steps, in a background thread.

  Like Acme's VariableClient (acme.jax is not importable with this jax): the actor keeps acting on the params it
  has while a fetch is in flight, so a remote learner never stalls the environment loop.
  """

  def __init__(self, source: core.VariableSource, update_period: int, asynchronous: bool = True):
    self._source = source
    self._period = update_period
    self._steps = 0
    self._executor = concurrent.futures.ThreadPoolExecutor(max_workers=1) if asynchronous else None
    self._future: Optional[concurrent.futures.Future] = None
    self._params = None

  def _fetch(self) -> Params:
    return self._source.get_variables(["params"])[0]

  @property
  def params(self) -> Params:
    if self._params is None:
      self._params = self._fetch()
    return self._params

  def update(self, wait: bool = False) -> None:
    self._steps += 1
    if self._future is not None and self._future.done():
      self._params, self._future = self._future.result(), None
    if wait or self._executor is None:
      if wait or self._steps % self._period == 0:
        self._params = self._fetch()
      return
    if self._steps % self._period == 0 and self._future is None:
      self._future = self._executor.submit(self._fetch)


class DecQNActor(core.Actor):
  """Acts epsilon-greedily per dimension; with an adder, feeds n-step transitions to replay."""

  def __init__(self, networks: DecQNNetworks, parameters: ParameterClient, epsilon: float, seed: int,
               adder: Optional[adders.Adder] = None):
    self._parameters = parameters
    self._epsilon = epsilon
    self._adder = adder
    self._rng = np.random.default_rng(seed)
    self._num_dims = networks.layout.num_dims
    self._num_bins = networks.layout.num_bins
    self._greedy = jax.jit(lambda params, obs: greedy_action(networks, params, obs[None])[0])

  def select_action(self, observation) -> np.ndarray:
    action = np.asarray(self._greedy(self._parameters.params, observation), dtype=np.int32)
    if self._epsilon > 0:
      explore = self._rng.random(self._num_dims) < self._epsilon
      if explore.any():
        action = np.where(explore, self._rng.integers(0, self._num_bins, self._num_dims), action).astype(np.int32)
    return action

  def observe_first(self, timestep: dm_env.TimeStep) -> None:
    if self._adder is not None:
      self._adder.add_first(timestep)

  def observe(self, action, next_timestep: dm_env.TimeStep) -> None:
    if self._adder is not None:
      self._adder.add(action, next_timestep)

  def update(self, wait: bool = False) -> None:
    self._parameters.update(wait)
