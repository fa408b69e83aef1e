"""gymnasium MuJoCo tasks (`gym:HalfCheetah-v5`, ...) as dm_env environments, via gym_adapter.

task_names() lists the MuJoCo ids registered in gymnasium whose entry point lives under gymnasium.envs.mujoco,
without the -v2/-v3 versions: those need the old `mujoco-py` bindings, which this stack does not have. Episode
length is the registered max_episode_steps (1000 for HalfCheetah), which ends episodes by truncation (discount 1).
"""
import functools
from typing import Optional, Tuple

import dm_env

from decqn_acme.environments import check_unused_options
from decqn_acme.environments.gym_adapter import GymnasiumEnvironment
from decqn_acme.errors import ConfigError

_MUJOCO_PY_VERSIONS = (2, 3)  # need mujoco-py (not installed)


@functools.lru_cache(maxsize=None)
def task_names() -> Tuple[str, ...]:
  import gymnasium  # pylint: disable=g-import-not-at-top
  names = []
  for env_id, spec in gymnasium.registry.items():
    entry_point = spec.entry_point if isinstance(spec.entry_point, str) else ""
    if entry_point.startswith("gymnasium.envs.mujoco") and spec.version not in _MUJOCO_PY_VERSIONS:
      names.append(env_id)
  return tuple(names)


def make(task: str, seed: int, obs: str = "state", max_episode_steps: Optional[int] = None,
         **unused) -> dm_env.Environment:
  """`max_episode_steps` overrides the registered time limit (None = gymnasium's default)."""
  import gymnasium  # pylint: disable=g-import-not-at-top
  check_unused_options("gym", unused)
  if obs != "state":
    raise ConfigError(f"--obs={obs!r}: the gym suite has state observations only")
  if task not in task_names():
    raise ConfigError(f"unknown gym task {task!r}; allowed: {', '.join(task_names())}")
  kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
  return GymnasiumEnvironment(gymnasium.make(task, **kwargs), seed=seed)
