"""MetaWorld v3 MT1 tasks (`metaworld:assembly-v3`, ...) as dm_env environments, via gym_adapter.

Built with metaworld 3.1.1's gymnasium registration, `gymnasium.make('Meta-World/MT1', env_name=..., seed=...)`:
MT1 samples 50 goal positions for the task (seeded), and every reset picks one of them at random (seeded through
the env's np_random). The observation is the 39-dim goal-observable vector (hand, gripper, objects, the previous
frame's 18 dims, goal), the action 4 dims in [-1, 1]. Episodes are MetaWorld's max_path_length = 500 steps and end
by truncation (discount 1); reaching the goal does not terminate (MetaWorld's default for training).

Quirks of 3.1.1: the env's observation_space bounds the last 3 (goal) dims to [0, 0] although the goal is
observed, so gymnasium's passive env checker warns on every step; it is disabled here. Stepping past 500 steps
raises in MetaWorld; the adapter always resets after the LAST step.

Success: MetaWorld reports info['success'] per step; `MetaWorldEnvironment.episode_success` is its max over the
current episode, and `SuccessObserver` (an Acme EnvLoopObserver) reports it as the episode metric 'success'.
"""
import functools
from typing import Any, Dict, Optional, Tuple

import dm_env
import numpy as np
from acme.utils import observers

from decqn_acme.environments import check_unused_options
from decqn_acme.environments.gym_adapter import GymnasiumEnvironment
from decqn_acme.errors import ConfigError

_SUFFIX = "-v3"


@functools.lru_cache(maxsize=None)
def task_names() -> Tuple[str, ...]:
  """Every MT1 task name, e.g. 'assembly-v3' ('assembly' is accepted too, see canonical_task)."""
  from metaworld import env_dict  # pylint: disable=g-import-not-at-top  (imports mujoco; only when needed)
  return tuple(env_dict.ALL_V3_ENVIRONMENTS.keys())


def canonical_task(task: str) -> str:
  """'door-open' -> 'door-open-v3'; anything else unchanged."""
  if not task.endswith(_SUFFIX) and task + _SUFFIX in task_names():
    return task + _SUFFIX
  return task


class MetaWorldEnvironment(GymnasiumEnvironment):
  """The gymnasium adapter plus per-episode success tracking."""

  episode_success: float = 0.0

  def _observe_info(self, info: Dict[str, Any], first: bool) -> None:
    if first:
      self.episode_success = 0.0
    elif "success" in info:
      self.episode_success = max(self.episode_success, float(info["success"]))


class SuccessObserver(observers.EnvLoopObserver):
  """Episode metric {'success': 0.0 or 1.0}: did MetaWorld report success at any step of the episode.

  Reads `episode_success` from the environment the loop steps (Acme wrappers forward attribute access to the
  wrapped environment, so the discretization and noise wrappers are transparent).
  """

  def __init__(self):
    self._success = 0.0

  def observe_first(self, env: dm_env.Environment, timestep: dm_env.TimeStep) -> None:
    del timestep
    self._success = float(env.episode_success)

  def observe(self, env: dm_env.Environment, timestep: dm_env.TimeStep, action: np.ndarray) -> None:
    del timestep, action
    self._success = max(self._success, float(env.episode_success))

  def get_metrics(self) -> Dict[str, float]:
    return {"success": self._success}


def reward_scale(task: str, max_episode_steps: Optional[int] = None, **unused) -> Tuple[float, int]:
  """MetaWorld v2/v3 rewards are in [0, 10]; episodes are 500 steps unless shortened."""
  del task, unused
  return 10.0, int(max_episode_steps or 500)


def make(task: str, seed: int, obs: str = "state", max_episode_steps: Optional[int] = None,
         **unused) -> MetaWorldEnvironment:
  """`max_episode_steps` shortens episodes below MetaWorld's 500 (None = 500; more is not possible)."""
  check_unused_options("metaworld", unused)
  if obs != "state":
    raise ConfigError(f"--obs={obs!r}: the metaworld suite has state observations only")
  task = canonical_task(task)
  if task not in task_names():
    raise ConfigError(f"unknown metaworld task {task!r}; allowed: {', '.join(task_names())}")
  if max_episode_steps is not None and not 0 < int(max_episode_steps) <= 500:
    raise ConfigError(f"max_episode_steps={max_episode_steps}: MetaWorld episodes are 1..500 steps")
  import gymnasium  # pylint: disable=g-import-not-at-top
  import metaworld  # pylint: disable=g-import-not-at-top,unused-import  (registers the Meta-World/* ids)
  kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
  env = gymnasium.make("Meta-World/MT1", env_name=task, seed=int(seed), disable_env_checker=True, **kwargs)
  return MetaWorldEnvironment(env, seed=seed)


def make_observers() -> list:
  return [SuccessObserver()]
