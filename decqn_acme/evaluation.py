"""Greedy evaluation: N episodes with epsilon 0, logged as one row (mean and std of the return)."""
from typing import Dict, Optional, Sequence

import dm_env
import numpy as np
from acme import core
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting, loggers
from acme.utils.observers import EnvLoopObserver


class Evaluator:
  """Runs `num_episodes` greedy episodes with Acme's EnvironmentLoop and logs their mean and std."""

  def __init__(self, environment: dm_env.Environment, actor: core.Actor, counter: counting.Counter,
               logger: loggers.Logger, num_episodes: int, observers: Sequence[EnvLoopObserver] = ()):
    self._loop = EnvironmentLoop(environment, actor, counter=counting.Counter(), logger=loggers.NoOpLogger(),
                                 should_update=False, label="evaluator", observers=observers)
    self._actor = actor
    self._counter = counter
    self._logger = logger
    self._num_episodes = num_episodes

  def evaluate(self, actor_steps: Optional[int] = None) -> Dict[str, float]:
    self._actor.update(wait=True)  # evaluate the newest parameters
    results = [self._loop.run_episode() for _ in range(self._num_episodes)]
    returns = np.array([float(r["episode_return"]) for r in results])
    counts = self._counter.get_counts()
    row = {
        "actor_steps": actor_steps if actor_steps is not None else counts.get("actor_steps", 0),
        "learner_steps": counts.get("learner_steps", 0),
        "episode_return": float(returns.mean()),
        "episode_return_std": float(returns.std()),
        "episode_return_min": float(returns.min()),
        "episode_return_max": float(returns.max()),
        "episode_length": float(np.mean([r["episode_length"] for r in results])),
        "eval_episodes": len(results),
    }
    extra_keys = set(results[0]) - {"episode_return", "episode_length", "steps_per_second", "episodes", "steps"}
    for key in sorted(extra_keys):  # e.g. MetaWorld 'success' from an observer
      row[key] = float(np.mean([r[key] for r in results]))
    self._logger.write(row)
    return row
