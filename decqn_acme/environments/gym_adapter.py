"""A gymnasium (1.x) environment as a dm_env.Environment, shared by the `gym` and `metaworld` suites.

- reset(): the first reset passes `seed` to gymnasium (later resets continue the seeded generator).
- step(): `terminated` -> dm_env termination (discount 0); `truncated` (time limit) -> dm_env truncation
  (discount 1, the learner bootstraps); if both are set, termination wins. After a LAST step, the next step()
  resets, as dm_env requires.
- observations: flat float32 vectors; rewards and discounts float32 (like dm_control behind Acme's
  SinglePrecisionWrapper); actions: a float32 BoundedArray with the per-dimension bounds of the gymnasium Box.
- `last_info` holds the info dict of the latest reset/step; subclasses override `_observe_info` to track more.
"""
from typing import Any, Dict, Optional

import dm_env
import gymnasium
import numpy as np
from acme import specs


class GymnasiumEnvironment(dm_env.Environment):
  """Adapts a gymnasium.Env with 1-d Box observation and action spaces to dm_env."""

  def __init__(self, env: gymnasium.Env, seed: Optional[int] = None):
    observation_space, action_space = env.observation_space, env.action_space
    if not isinstance(observation_space, gymnasium.spaces.Box) or len(observation_space.shape) != 1:
      raise ValueError(f"need a 1-d Box observation space, got {observation_space}")
    if not isinstance(action_space, gymnasium.spaces.Box) or len(action_space.shape) != 1:
      raise ValueError(f"need a 1-d Box action space, got {action_space}")
    self._env = env
    self._seed = seed
    self._seeded = False
    self._reset_next_step = True
    self._action_dtype = action_space.dtype
    self.last_info: Dict[str, Any] = {}
    self._observation_spec = specs.Array(shape=observation_space.shape, dtype=np.float32, name="observation")
    self._action_spec = specs.BoundedArray(
        shape=action_space.shape, dtype=np.float32, name="action",
        minimum=np.asarray(action_space.low, dtype=np.float32),
        maximum=np.asarray(action_space.high, dtype=np.float32))
    if seed is not None:
      action_space.seed(seed)

  @property
  def gym_env(self) -> gymnasium.Env:
    return self._env

  def _observe_info(self, info: Dict[str, Any], first: bool) -> None:
    """Hook: called with every reset (first=True) and step info dict."""

  def reset(self) -> dm_env.TimeStep:
    seed = None
    if not self._seeded:
      seed, self._seeded = self._seed, True
    observation, info = self._env.reset(seed=seed)
    self._reset_next_step = False
    self.last_info = info
    self._observe_info(info, first=True)
    return dm_env.TimeStep(dm_env.StepType.FIRST, None, None, np.asarray(observation, dtype=np.float32))

  def step(self, action) -> dm_env.TimeStep:
    if self._reset_next_step:
      return self.reset()
    action = np.asarray(action, dtype=self._action_dtype)
    observation, reward, terminated, truncated, info = self._env.step(action)
    self.last_info = info
    self._observe_info(info, first=False)
    observation = np.asarray(observation, dtype=np.float32)
    reward = np.float32(reward)
    if terminated:
      self._reset_next_step = True
      return dm_env.TimeStep(dm_env.StepType.LAST, reward, np.float32(0.0), observation)
    if truncated:
      self._reset_next_step = True
      return dm_env.TimeStep(dm_env.StepType.LAST, reward, np.float32(1.0), observation)
    return dm_env.TimeStep(dm_env.StepType.MID, reward, np.float32(1.0), observation)

  def observation_spec(self):
    return self._observation_spec

  def action_spec(self):
    return self._action_spec

  def reward_spec(self):
    return specs.Array(shape=(), dtype=np.float32, name="reward")

  def discount_spec(self):
    return specs.BoundedArray(shape=(), dtype=np.float32, minimum=0.0, maximum=1.0, name="discount")

  def close(self):
    self._env.close()
