"""Will the replay buffer fit in RAM? A conservative estimate, checked before a run starts.

estimate_replay_bytes is an upper bound: every replay item (an n-step transition) is counted as holding its own
copy of the observation o_t and the next observation o_{t+n}, i.e. 2 * observation bytes per item. Reverb's
chunked trajectory writer can share steps between neighbouring items, so the real footprint is usually lower
(down to about 1x), but never meaningfully higher; action, reward and discount bytes are negligible next to
pixels and are ignored. The n-step length does not change the bound (it only changes how much sharing is possible).
"""
from typing import Optional, Sequence

import numpy as np
import psutil
import tree

from decqn_acme.errors import ConfigError

GIB = 1024 ** 3
DEFAULT_FRACTION = 0.8


def estimate_replay_bytes(observation_shape: Sequence[int], dtype, max_replay_size: int) -> int:
  """Upper bound on the bytes of `max_replay_size` transitions: 2 * prod(shape) * itemsize * size."""
  observation_bytes = int(np.prod(observation_shape, dtype=np.int64)) * np.dtype(dtype).itemsize
  return 2 * observation_bytes * int(max_replay_size)


def check_replay_fits(observation_spec, max_replay_size: int, available_bytes: Optional[int] = None, fraction: float = DEFAULT_FRACTION) -> int:
  """Raises ConfigError if the replay estimate exceeds `fraction` of the available RAM; returns the estimate.

  `observation_spec` may be a nest of specs (all leaves count). `available_bytes` defaults to
  psutil.virtual_memory().available.
  """
  leaves = tree.flatten(observation_spec)
  needed = sum(estimate_replay_bytes(spec.shape, spec.dtype, max_replay_size) for spec in leaves)
  available = psutil.virtual_memory().available if available_bytes is None else int(available_bytes)
  budget = fraction * available
  if needed > budget:
    per_item = max(1, needed // max(1, int(max_replay_size)))
    largest = int(budget // per_item)
    shapes = ", ".join(f"{tuple(spec.shape)} {np.dtype(spec.dtype).name}" for spec in leaves)
    raise ConfigError(
        f"--max_replay_size={max_replay_size}: a replay of {shapes} observations needs up to "
        f"{needed / GIB:.1f} GiB (2 x observation bytes x size) but only {available / GIB:.1f} GiB RAM is "
        f"available; the largest --max_replay_size that fits in {fraction:.0%} of it is {largest}")
  return needed
