"""Measurement helpers shared by the benchmark commands (no flags here: each command defines its own)."""
import json
import os
import time
from typing import Any, Callable, Dict

import numpy as np
import reverb
from acme import specs

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.builder import DecQNBuilder


def rate(fn: Callable[[], int], seconds: float, warmup: int = 3) -> float:
  """Calls fn (returns the units of work it did) for `seconds` after `warmup` calls; returns units per second."""
  for _ in range(warmup):
    fn()
  done, start = 0, time.perf_counter()
  while time.perf_counter() - start < seconds:
    done += fn()
  return done / (time.perf_counter() - start)


def write_report(results: Dict[str, Any], out: str) -> None:
  """Prints a benchmark's results as JSON and writes them to `out` (its folder created if needed)."""
  text = json.dumps(results, indent=2)
  print(text)
  os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
  with open(out, "w") as f:
    f.write(text + "\n")


def random_batch(spec: specs.EnvironmentSpec, batch_size: int, rng: np.random.Generator) -> losses.Batch:
  obs_shape = (batch_size,) + spec.observations.shape
  return losses.Batch(
      observation=rng.normal(size=obs_shape).astype(np.float32),
      action=rng.integers(0, spec.actions.maximum + 1, (batch_size,) + spec.actions.shape).astype(np.int32),
      reward=rng.normal(size=batch_size).astype(np.float32),
      discount=np.full(batch_size, 0.99 ** 2, np.float32),
      next_observation=rng.normal(size=obs_shape).astype(np.float32),
      weights=np.ones(batch_size, np.float32))


def fill_replay(env, builder: DecQNBuilder, client: reverb.Client, num_steps: int, rng: np.random.Generator) -> None:
  adder = builder.make_adder(client)
  spec = env.action_spec()
  timestep = env.reset()
  adder.add_first(timestep)
  for _ in range(num_steps):
    action = rng.integers(0, spec.maximum + 1, spec.shape).astype(np.int32)
    timestep = env.step(action)
    adder.add(action, timestep)
    if timestep.last():
      timestep = env.reset()
      adder.add_first(timestep)
