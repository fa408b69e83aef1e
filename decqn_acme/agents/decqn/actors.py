"""Epsilon-greedy decoupled actor: per-dimension argmax of the max over critics, then exploration.

Exploration follows the authors' code by default (`exploration="authors"`): their `epsilon_greedy` gives each
dimension the probabilities eps / (bins * dims) + (1 - eps) * greedy and samples a Categorical, which renormalises
them, so each dimension independently takes a uniformly random bin with probability
    eps' = (eps / dims) / (1 - eps + eps / dims)
(0.018 on 6 dims at eps 0.1, 1/3 on 2 dims at eps 0.5), and the joint-action DQN baseline is ordinary
epsilon-greedy over its bins ** dims actions. `exploration="per_dimension"` reads the paper's text literally: each
dimension random with probability eps (DecQN and DQN alike). Sampling is numpy, not rlax/distrax: these are a few
random draws per step, and a second jitted call per step would cost more than they do.
"""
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


def explores_jointly(joint_layout: bool, exploration: str) -> bool:
  """The joint-action DQN baseline redraws its whole action at once under the authors' semantics."""
  return joint_layout and exploration == "authors"


def exploration_rate(epsilon: float, num_dims: int, exploration: str, joint: bool = False) -> float:
  """Probability that one dimension (joint=True: the whole joint action) is replaced by a uniform random choice."""
  if exploration == "per_dimension" or joint:
    return float(epsilon)
  if exploration != "authors":
    raise ValueError(f"unknown exploration {exploration!r}")
  share = epsilon / num_dims
  return float(share / (1.0 - epsilon + share)) if epsilon < 1.0 else 1.0


def exploration_summary(epsilon: float, num_dims: int, num_bins: int, exploration: str, joint: bool) -> dict:
  """The behaviour policy's rates for config.json: how often a dimension is random, and fully greedy steps."""
  joint_mode = explores_jointly(joint, exploration)  # the whole action is redrawn at `rate`
  rate = exploration_rate(epsilon, num_dims, exploration, joint_mode)
  random_not_greedy = (num_bins - 1) / num_bins  # a uniform draw may pick the greedy bin anyway
  if joint_mode:
    greedy_step = 1.0 - rate * (1.0 - 1.0 / num_bins ** num_dims)
  else:
    greedy_step = (1.0 - rate * random_not_greedy) ** num_dims
  return {"epsilon": epsilon, "exploration": exploration, "joint": joint_mode,
          "per_dimension_random_rate": rate, "per_dimension_non_greedy_rate": rate * random_not_greedy,
          "fully_greedy_step_probability": greedy_step}


class DecQNActor(core.Actor):
  """Acts epsilon-greedily (see the module docstring); with an adder, feeds n-step transitions to replay."""

  def __init__(self, networks: DecQNNetworks, parameters: ParameterClient, epsilon: float, seed: int,
               adder: Optional[adders.Adder] = None, exploration: str = "authors"):
    self._parameters = parameters
    self._adder = adder
    self._rng = np.random.default_rng(seed)
    self._num_dims = networks.layout.num_dims
    self._num_bins = networks.layout.num_bins
    self._joint = explores_jointly(networks.layout.joint, exploration)
    self._rate = exploration_rate(epsilon, self._num_dims, exploration, self._joint)
    # A jitted batch-1 call (0.19 ms at hidden 512 here); a numpy forward pass was measured slower (0.27 ms):
    # at this size the matmuls, not JAX's dispatch, are the cost.
    self._greedy = jax.jit(lambda params, obs: greedy_action(networks, params, obs[None])[0])

  def select_action(self, observation) -> np.ndarray:
    action = np.asarray(self._greedy(self._parameters.params, observation), dtype=np.int32)
    if self._rate <= 0:
      return action
    if self._joint:
      if self._rng.random() < self._rate:
        action = self._rng.integers(0, self._num_bins, self._num_dims).astype(np.int32)
      return action
    explore = self._rng.random(self._num_dims) < self._rate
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
