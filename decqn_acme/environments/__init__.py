"""make_environment("suite:task", ...) -> dm_env.Environment with a discrete per-dimension action spec.

Each suite is a module with `task_names()` (what `--env` allows) and `make(task, seed, obs=..., **extra)` returning
a continuous-action dm_env environment with float32 flat observations (uint8 frames for obs='pixels'); this module
adds the shared wrappers (noise, discretization) on top.

Suite-specific options (e.g. the matrix games' `variant`, `k`, `reward_space`) travel in
`EnvironmentOptions.extra` as (key, value) pairs and reach the suite's `make()` as keyword arguments. A suite
ignores an option it does not use only when its value is None; anything else is a ConfigError
(`check_unused_options`), so a flag never silently does nothing.
"""
import os

# Headless rendering for pixel observations; must be set before mujoco / dm_control are first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses  # pylint: disable=g-import-not-at-top,wrong-import-position
import importlib  # pylint: disable=wrong-import-position
from typing import Any, Dict, Mapping, Optional, Tuple  # pylint: disable=wrong-import-position

import dm_env  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from decqn_acme.environments import wrappers  # pylint: disable=wrong-import-position
from decqn_acme.errors import ConfigError  # pylint: disable=wrong-import-position

# suite name -> module path. Suites are imported lazily: dm_control, MetaWorld and gymnasium are slow to import.
SUITES: Dict[str, str] = {
    "dmc": "decqn_acme.environments.dm_control",
    "metaworld": "decqn_acme.environments.metaworld",
    "gym": "decqn_acme.environments.gymnasium",
    "matrix": "decqn_acme.environments.matrix_games",
}


@dataclasses.dataclass(frozen=True)
class EnvironmentOptions:
  """Options shared by every suite; suite-specific ones travel in `extra` as sorted (key, value) pairs."""
  obs: str = "state"
  obs_noise: float = 0.0
  reward_noise: float = 0.0
  extra: Tuple[Tuple[str, object], ...] = ()

  @classmethod
  def create(cls, obs: str = "state", obs_noise: float = 0.0, reward_noise: float = 0.0,
             **extra: Any) -> "EnvironmentOptions":
    """EnvironmentOptions.create(variant='1kstep', k=None) keeps only the extras that are set (not None)."""
    pairs = tuple(sorted((key, value) for key, value in extra.items() if value is not None))
    return cls(obs=obs, obs_noise=obs_noise, reward_noise=reward_noise, extra=pairs)


def check_unused_options(suite: str, options: Mapping[str, Any]) -> None:
  """Suites call this with the keyword arguments they do not use: None is fine, a value is a ConfigError."""
  used = {key: value for key, value in options.items() if value is not None}
  if used:
    shown = ", ".join(f"{key}={value!r}" for key, value in sorted(used.items()))
    raise ConfigError(f"option(s) {shown} do not apply to the {suite} suite; leave them unset")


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
  """Raises ConfigError unless `name` is a task this project can build.

  A suite may define `canonical_task(task) -> task` for aliases (MetaWorld: 'door-open' = 'door-open-v3').
  """
  suite, task = split_name(name)
  module = _suite_module(suite)
  allowed = module.task_names()
  if getattr(module, "canonical_task", lambda t: t)(task) not in allowed:
    shown = ", ".join(f"{suite}:{t}" for t in allowed)
    raise ConfigError(f"--env={name!r}: unknown {suite} task {task!r}; allowed: {shown}")


def make_environment(name: str, seed: int, num_bins: int,
                     options: Optional[EnvironmentOptions] = None) -> dm_env.Environment:
  """Builds the task with a `[dims]` int action spec of `num_bins` choices per dimension."""
  options = options or EnvironmentOptions()
  check_name(name)
  suite, task = split_name(name)
  env = _suite_module(suite).make(task, seed=seed, obs=options.obs, **dict(options.extra))
  if options.obs_noise > 0 and not np.issubdtype(env.observation_spec().dtype, np.floating):
    raise ConfigError(f"--obs_noise={options.obs_noise}: observation noise needs float observations, "
                      f"{name} with obs={options.obs!r} has {env.observation_spec().dtype} observations")
  if options.obs_noise > 0 or options.reward_noise > 0:
    env = wrappers.GaussianNoiseWrapper(env, options.obs_noise, options.reward_noise, seed=seed + 7919)
  return wrappers.DiscretizeActionWrapper(env, num_bins)


def reward_scale(name: str, options: Optional[EnvironmentOptions] = None) -> Optional[Tuple[float, int]]:
  """(max |reward| per step, episode steps) of a task, or None where the suite cannot bound its rewards.

  Suites say it with `reward_scale(task, **extra)`; agents use it to size value supports (a C51 head).
  """
  options = options or EnvironmentOptions()
  suite, task = split_name(name)
  scale = getattr(_suite_module(suite), "reward_scale", None)
  return None if scale is None else scale(task, **dict(options.extra))


def make_observers(name: str) -> list:
  """Acme EnvLoopObservers adding suite-specific episode metrics (MetaWorld: 'success')."""
  suite, _ = split_name(name)
  return list(getattr(_suite_module(suite), "make_observers", lambda: [])())

