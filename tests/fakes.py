"""Small, deterministic stand-ins shared by the tests (no dm_control, no rendering).

`FakeEnvironment` is a dm_env.Environment whose observation starts with the time step t, so a transition read
back from replay tells which steps it spans; its rewards and discounts are either given per step or a simple
function of the action. Helpers below fill a Reverb table through an adder and read items back.
"""
from typing import Callable, List, Optional, Sequence

import dm_env
import numpy as np
from acme import specs, types


class FakeEnvironment(dm_env.Environment):
  """Episodic environment with known observations, rewards and discounts.

  observation: float32 `obs_shape` (or uint8 with `pixels=True`); element [0] (first pixel) holds t, the number of
    steps taken in the episode, the rest is seeded noise.
  action: int32 [num_dims] bins in [0, num_bins - 1]; with `continuous=True` a float32 box [-1, 1]^num_dims.
  reward of the k-th step (k = 0, 1, ...): `rewards[k]` if given, else `reward_fn(action)` if given, else the
    fraction of dimensions whose bin equals `good_bins` (continuous: -mean(action**2)).
  discount of the k-th step: `discounts[k]` if given, else 1. The episode lasts `episode_length` steps and ends
    with termination (discount 0) if `terminate`, else with truncation (discount 1).
  """

  def __init__(self, obs_shape: Sequence[int] = (4,), num_dims: int = 2, num_bins: int = 3,
               episode_length: int = 10, rewards: Optional[Sequence[float]] = None,
               discounts: Optional[Sequence[float]] = None, reward_fn: Optional[Callable[[np.ndarray], float]] = None,
               terminate: bool = True, pixels: bool = False, continuous: bool = False, seed: int = 0):
    self._obs_shape = tuple(obs_shape)
    self._num_dims = num_dims
    self._num_bins = num_bins
    self._length = episode_length
    self._rewards = None if rewards is None else [float(r) for r in rewards]
    self._discounts = None if discounts is None else [float(d) for d in discounts]
    if self._rewards is not None and len(self._rewards) < episode_length:
      raise ValueError(f"need {episode_length} rewards, got {len(self._rewards)}")
    if self._discounts is not None and len(self._discounts) < episode_length:
      raise ValueError(f"need {episode_length} discounts, got {len(self._discounts)}")
    self._reward_fn = reward_fn
    self._terminate = terminate
    self._pixels = pixels
    self._continuous = continuous
    self._rng = np.random.default_rng(seed)
    self._good_bins = np.arange(num_dims) % num_bins
    self._t = 0
    self._needs_reset = True
    self.num_resets = 0

  def _observation(self) -> np.ndarray:
    if self._pixels:
      obs = self._rng.integers(0, 256, self._obs_shape, dtype=np.uint8)
      obs.flat[0] = self._t % 256
      return obs
    obs = self._rng.normal(size=self._obs_shape).astype(np.float32)
    obs.flat[0] = self._t
    return obs

  def reset(self) -> dm_env.TimeStep:
    self._t = 0
    self._needs_reset = False
    self.num_resets += 1
    return dm_env.restart(self._observation())

  def step(self, action) -> dm_env.TimeStep:
    if self._needs_reset:
      return self.reset()
    action = np.asarray(action)
    if self._rewards is not None:
      reward = self._rewards[self._t]
    elif self._reward_fn is not None:
      reward = float(self._reward_fn(action))
    elif self._continuous:
      reward = -float(np.mean(np.square(action)))
    else:
      reward = float(np.mean(action == self._good_bins))
    discount = 1.0 if self._discounts is None else self._discounts[self._t]
    self._t += 1
    reward = np.float32(reward)
    observation = self._observation()
    if self._t >= self._length:
      self._needs_reset = True
      if self._terminate:
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, np.float32(0.0), observation)
      return dm_env.truncation(reward, observation, np.float32(discount))
    return dm_env.transition(reward, observation, np.float32(discount))

  def observation_spec(self):
    dtype = np.uint8 if self._pixels else np.float32
    return specs.Array(self._obs_shape, dtype, name="observation")

  def action_spec(self):
    if self._continuous:
      return specs.BoundedArray((self._num_dims,), np.float32, -1.0, 1.0, name="action")
    return specs.BoundedArray((self._num_dims,), np.int32, 0, self._num_bins - 1, name="bins")

  def reward_spec(self):
    return specs.Array((), np.float32, name="reward")

  def discount_spec(self):
    return specs.BoundedArray((), np.float32, 0.0, 1.0, name="discount")


def environment_spec(**kwargs) -> specs.EnvironmentSpec:
  """The spec of a FakeEnvironment(**kwargs) (float32 [4] observations, int32 [2] actions in 0..2 by default)."""
  return specs.make_environment_spec(FakeEnvironment(**kwargs))


def run_episodes(environment: dm_env.Environment, adder, num_episodes: int, seed: int = 0,
                 policy: Optional[Callable[[np.ndarray], np.ndarray]] = None) -> int:
  """Feeds `num_episodes` episodes of (by default uniformly random) actions to `adder`; returns the steps taken."""
  rng = np.random.default_rng(seed)
  spec = environment.action_spec()
  steps = 0
  for _ in range(num_episodes):
    timestep = environment.reset()
    adder.add_first(timestep)
    while not timestep.last():
      if policy is not None:
        action = np.asarray(policy(timestep.observation), dtype=spec.dtype)
      elif np.issubdtype(spec.dtype, np.integer):
        action = rng.integers(spec.minimum, spec.maximum + 1, spec.shape).astype(spec.dtype)
      else:
        action = rng.uniform(spec.minimum, spec.maximum, spec.shape).astype(spec.dtype)
      timestep = environment.step(action)
      adder.add(action, timestep)
      steps += 1
  return steps


def table_size(client, table: str) -> int:
  return int(client.server_info()[table].current_size)


def sample_items(client, table: str, num_samples: int) -> List:
  """`num_samples` ReplaySamples (info + Transition of numpy arrays) read with the plain Reverb client."""
  return list(client.sample(table, num_samples, emit_timesteps=False, unpack_as_table_signature=True))


def stack_transitions(samples) -> types.Transition:
  """ReplaySamples -> one Transition with a leading batch axis."""
  return types.Transition(*[np.stack([np.asarray(getattr(s.data, field)) for s in samples])
                            for field in ("observation", "action", "reward", "discount", "next_observation")],
                          extras=())
