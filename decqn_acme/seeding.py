"""One seed scheme for every launch type: numpy's SeedSequence, one child per role.

From the run's `--seed`: the learner's JAX key, and for each actor i and the evaluator an environment seed and an
exploration seed. A role's seeds depend only on (seed, role, index), never on the launch type or the number of
actors, so actor 0 of a `local_mp` run explores like the single-process actor, and adding actors changes no
other actor's stream. (Replaces the earlier offsets: seed + 1_000_003, seed * 1000 + actor_id, ...)
"""
import dataclasses

import numpy as np

_LEARNER, _ACTOR, _EVALUATOR = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class LoopSeeds:
  environment: int  # the task's own randomness (initial states, noise wrappers)
  actor: int  # exploration draws


def _words(seed: int, *spawn_key: int, count: int) -> np.ndarray:
  return np.random.SeedSequence(seed, spawn_key=spawn_key).generate_state(count, dtype=np.uint32)


def learner_key(seed: int):
  """The learner's jax.random key (parameter initialisation, pixel augmentation)."""
  import jax  # pylint: disable=g-import-not-at-top  (keeps this module importable before JAX starts)
  return jax.random.PRNGKey(int(_words(seed, _LEARNER, count=1)[0]))


def actor_seeds(seed: int, actor_id: int = 0) -> LoopSeeds:
  environment, actor = _words(seed, _ACTOR, actor_id, count=2)
  return LoopSeeds(int(environment), int(actor))


def evaluator_seeds(seed: int) -> LoopSeeds:
  environment, actor = _words(seed, _EVALUATOR, count=2)
  return LoopSeeds(int(environment), int(actor))
