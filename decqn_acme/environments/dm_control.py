"""DeepMind Control Suite tasks as flat float32 observation vectors."""
from typing import Tuple

import dm_env
from acme import wrappers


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


def make(task: str, seed: int, obs: str = "state") -> dm_env.Environment:
  from dm_control import suite  # pylint: disable=g-import-not-at-top
  if obs != "state":
    raise NotImplementedError(f"obs={obs!r} for dm_control")  # pixels: see decqn_acme/environments/pixels.py
  domain, task_name = split_task(task)
  env = suite.load(domain, task_name, task_kwargs={"random": seed})
  env = wrappers.ConcatObservationWrapper(env)
  return wrappers.SinglePrecisionWrapper(env)
