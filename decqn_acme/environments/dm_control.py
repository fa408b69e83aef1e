"""DeepMind Control Suite tasks: flat float32 observation vectors (obs='state') or stacked frames (obs='pixels').

obs='pixels' is built by decqn_acme/environments/pixels.py: uint8 [84, 84, 9] (3 stacked 84x84 RGB renders).
"""
from typing import Tuple

import dm_env
from acme import wrappers

from decqn_acme.environments import check_unused_options
from decqn_acme.errors import ConfigError

OBS_TYPES = ("state", "pixels")


def task_names() -> Tuple[str, ...]:
  from dm_control import suite  # pylint: disable=g-import-not-at-top  (heavy import, only when needed)
  return tuple(f"{domain}_{task}" for domain, task in suite.ALL_TASKS)


def split_task(name: str) -> Tuple[str, str]:
  """'ball_in_cup_catch' -> ('ball_in_cup', 'catch'): domain names contain underscores, so match the suite."""
  from dm_control import suite  # pylint: disable=g-import-not-at-top
  matches = [(d, t) for d, t in suite.ALL_TASKS if f"{d}_{t}" == name]
  if not matches:
    raise KeyError(name)
  return matches[0]


def reward_scale(task: str, **unused) -> Tuple[float, int]:
  """Every Control Suite reward is in [0, 1] and every episode is 1000 steps."""
  del task, unused
  return 1.0, 1000


def make(task: str, seed: int, obs: str = "state", **unused) -> dm_env.Environment:
  from dm_control import suite  # pylint: disable=g-import-not-at-top
  check_unused_options("dmc", unused)
  if obs not in OBS_TYPES:
    raise ConfigError(f"--obs={obs!r}: the dmc suite allows {', '.join(OBS_TYPES)}")
  domain, task_name = split_task(task)
  if obs == "pixels":
    from decqn_acme.environments import pixels  # pylint: disable=g-import-not-at-top
    return pixels.make(domain, task_name, seed)
  env = suite.load(domain, task_name, task_kwargs={"random": seed})
  env = wrappers.ConcatObservationWrapper(env)
  return wrappers.SinglePrecisionWrapper(env)
