"""Environment wrappers that know nothing of agents: per-dimension discretization, noise."""
from typing import Optional

import dm_env
import numpy as np
from acme import specs
from acme.wrappers import base


def bin_values(minimum: np.ndarray, maximum: np.ndarray, num_bins: int) -> np.ndarray:
  """[dims, bins] evenly spaced values per dimension, bounds included (2 = bang-bang, 3 = bang-off-bang)."""
  minimum = np.asarray(minimum, dtype=np.float64)
  maximum = np.asarray(maximum, dtype=np.float64)
  fractions = np.linspace(0.0, 1.0, num_bins)
  return minimum[:, None] + (maximum - minimum)[:, None] * fractions[None, :]


class DiscretizeActionWrapper(base.EnvironmentWrapper):
  """Exposes a continuous box action space as `num_bins` integer choices per dimension.

  The agent acts with an int array `[dims]` of bin indices; each dimension is mapped with its own bounds, so
  asymmetric or per-dimension bounds (MetaWorld, gymnasium) are respected.
  """

  def __init__(self, environment: dm_env.Environment, num_bins: int):
    super().__init__(environment)
    spec = environment.action_spec()
    if not isinstance(spec, specs.BoundedArray) or len(spec.shape) != 1:
      raise ValueError(f"DiscretizeActionWrapper needs a 1-d bounded action spec, got {spec}")
    minimum = np.broadcast_to(spec.minimum, spec.shape)
    maximum = np.broadcast_to(spec.maximum, spec.shape)
    if not (np.all(np.isfinite(minimum)) and np.all(np.isfinite(maximum))):
      raise ValueError(f"cannot discretize unbounded action dimensions: {spec}")
    self._values = bin_values(minimum, maximum, num_bins).astype(spec.dtype)
    self._dims = np.arange(spec.shape[0])
    self._action_spec = specs.BoundedArray(
        shape=spec.shape, dtype=np.int32, minimum=0, maximum=num_bins - 1, name="bins")

  @property
  def bin_values(self) -> np.ndarray:
    return self._values

  def continuous_action(self, bins: np.ndarray) -> np.ndarray:
    return self._values[self._dims, np.asarray(bins, dtype=np.int64)]

  def step(self, action) -> dm_env.TimeStep:
    return self._environment.step(self.continuous_action(action))

  def action_spec(self):
    return self._action_spec


class GaussianNoiseWrapper(base.EnvironmentWrapper):
  """Additive Gaussian white noise on observations and/or rewards (the paper's stochastic environments)."""

  def __init__(self, environment: dm_env.Environment, obs_sigma: float = 0.0, reward_sigma: float = 0.0,
               seed: Optional[int] = None):
    super().__init__(environment)
    self._obs_sigma = obs_sigma
    self._reward_sigma = reward_sigma
    self._rng = np.random.default_rng(seed)

  def _noisy(self, timestep: dm_env.TimeStep) -> dm_env.TimeStep:
    observation = timestep.observation
    if self._obs_sigma > 0:
      observation = (observation + self._rng.normal(0.0, self._obs_sigma, np.shape(observation))).astype(
          np.asarray(timestep.observation).dtype)
    reward = timestep.reward
    if self._reward_sigma > 0 and reward is not None:
      reward = (reward + self._rng.normal(0.0, self._reward_sigma, np.shape(reward))).astype(np.asarray(reward).dtype)
    return timestep._replace(observation=observation, reward=reward)

  def reset(self) -> dm_env.TimeStep:
    return self._noisy(self._environment.reset())

  def step(self, action) -> dm_env.TimeStep:
    return self._noisy(self._environment.step(action))
