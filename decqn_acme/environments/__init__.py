"""make_environment("suite:task", ...) -> dm_env.Environment with a discrete per-dimension action spec.

Each suite is a module with `task_names()` (what `--env` allows) and `make(task, seed, **options)` returning a
continuous-action dm_env environment; this module adds the shared wrappers (noise, discretization) on top.
"""
import dataclasses
import importlib
from typing import Callable, Dict, Optional, Tuple

import dm_env

from decqn_acme.environments import wrappers
from decqn_acme.errors import ConfigError

# suite name -> module path. Suites are imported lazily: dm_control, MetaWorld and gymnasium are slow to import.
SUITES: Dict[str, str] = {
    "dmc": "decqn_acme.environments.dm_control",
}


@dataclasses.dataclass(frozen=True)
class EnvironmentOptions:
  """Options shared by every suite; suite-specific ones travel in `extra`."""
  obs: str = "state"
  obs_noise: float = 0.0
  reward_noise: float = 0.0
  extra: Tuple[Tuple[str, object], ...] = ()


def split_name(name: str) -> Tuple[str, str]:
  """'dmc:walker_walk' -> ('dmc', 'walker_walk'), with one clear error for anything else."""
  suite, sep, task = name.partition(":")
  if not sep or not task:
    raise ConfigError(f"--env={name!r}: expected SUITE:TASK, e.g. dmc:walker_walk; suites: {', '.join(SUITES)}")
  if suite not in SUITES:
    raise ConfigError(f"--env={name!r}: unknown suite {suite!r}; allowed suites: {', '.join(SUITES)}")
  return suite, task


def _suite_module(suite: str):
  return importlib.import_module(SUITES[suite])


def check_name(name: str) -> None:
  """Raises ConfigError unless `name` is a task this project can build."""
  suite, task = split_name(name)
  allowed = _suite_module(suite).task_names()
  if task not in allowed:
    shown = ", ".join(f"{suite}:{t}" for t in allowed)
    raise ConfigError(f"--env={name!r}: unknown {suite} task {task!r}; allowed: {shown}")


def make_environment(name: str, seed: int, num_bins: int,
                     options: Optional[EnvironmentOptions] = None) -> dm_env.Environment:
  """Builds the task with a `[dims]` int action spec of `num_bins` choices per dimension."""
  options = options or EnvironmentOptions()
  check_name(name)
  suite, task = split_name(name)
  env = _suite_module(suite).make(task, seed=seed, obs=options.obs, **dict(options.extra))
  if options.obs_noise > 0 or options.reward_noise > 0:
    env = wrappers.GaussianNoiseWrapper(env, options.obs_noise, options.reward_noise, seed=seed + 7919)
  return wrappers.DiscretizeActionWrapper(env, num_bins)


EnvironmentFactory = Callable[[int], dm_env.Environment]
