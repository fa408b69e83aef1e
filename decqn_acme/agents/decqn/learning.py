"""The DecQN learner: a jit-compiled SGD step on batches from Reverb, priority updates, target updates.

Sampling runs between SGD steps (on a helper thread, so a stop is noticed while the rate limiter holds it) and
|TD| priorities are written back to Reverb right after each step.
"""
import queue
import threading
import time
from typing import Any, Dict, Iterator, List, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
import reverb
from absl import logging
from acme import core
from acme.utils import counting, loggers

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import DecQNNetworks, Params


class TrainingState(NamedTuple):
  params: Params
  target_params: Params
  opt_state: optax.OptState
  steps: jnp.ndarray  # learner steps taken (drives the periodic target update)
  rng: jax.Array


class NonFiniteLossError(RuntimeError):
  """The loss became NaN or inf: training stops, the last good checkpoint is kept."""


def make_optimizer(config: DecQNConfig) -> optax.GradientTransformation:
  """Adam after global-norm clipping, for the critics and the (pixel) encoder separately.

  The authors' code keeps one Adam and one clip per part (critics; encoder), so a large encoder gradient never
  shrinks the critics' step; Adam is per-parameter, so only the clipping differs from one global transform.
  """
  part = lambda: optax.chain(optax.clip_by_global_norm(config.max_gradient_norm),
                             optax.adam(config.learning_rate, eps=config.adam_eps))
  return optax.multi_transform({"encoder": part(), "critics": part()}, {"encoder": "encoder", "critics": "critics"})


def init_training_state(networks: DecQNNetworks, config: DecQNConfig, key: jax.Array) -> TrainingState:
  init_key, rng = jax.random.split(key)
  params = networks.init(init_key)
  return TrainingState(params=params, target_params=params, opt_state=make_optimizer(config).init(params),
                       steps=jnp.zeros((), jnp.int32), rng=rng)


def make_sgd_step(networks: DecQNNetworks, config: DecQNConfig, loss=losses.decqn_loss):
  """(state, batch) -> (state, priorities, metrics), pure and jit-compiled. `loss`: for benchmarks only."""
  optimizer = make_optimizer(config)

  def loss_fn(params, target_params, batch, key):
    return loss(networks, config, params, target_params, batch, key)

  def sgd_step(state: TrainingState, batch: losses.Batch):
    rng, key = jax.random.split(state.rng)
    batch = batch._replace(action=networks.layout.encode(batch.action))
    grads, (priorities, metrics) = jax.grad(loss_fn, has_aux=True)(state.params, state.target_params, batch, key)
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    # Hard copy after learner steps 1, 1 + period, 1 + 2 * period, ... (the authors' `num_steps % period == 0`
    # test runs before their step counter is incremented).
    target_params = optax.periodic_update(params, state.target_params, state.steps, config.target_update_period)
    steps = state.steps + 1
    metrics["grad_norm"] = optax.global_norm(grads)
    return TrainingState(params, target_params, opt_state, steps, rng), priorities, metrics

  return jax.jit(sgd_step)


def sample_to_batch(sample: reverb.ReplaySample, importance_sampling_exponent: float,
                    prioritized: bool) -> losses.Batch:
  """Reverb sample of Acme Transitions -> Batch with normalised importance weights (1/(N p))^beta / max."""
  data = sample.data
  if prioritized:
    probabilities = np.asarray(sample.info.probability, dtype=np.float64)
    table_size = np.asarray(sample.info.table_size, dtype=np.float64)
    weights = (table_size * probabilities) ** (-importance_sampling_exponent)
    weights = (weights / weights.max()).astype(np.float32)
  else:
    weights = np.ones(np.shape(data.reward), np.float32)
  return losses.Batch(observation=data.observation, action=data.action, reward=data.reward,
                      discount=data.discount, next_observation=data.next_observation, weights=weights)


class _BatchFetcher:
  """Turns Reverb samples into device batches on a helper thread, one batch per request.

  The fetch for step k+1 is requested when step k's SGD finishes, so sampling never competes with the jit'd step
  for the CPU (measured: concurrent sampling slows XLA's multi-threaded step by more than it costs serially),
  while the learner can still wait with a timeout and notice a stop when the rate limiter holds the sampler.
  """

  def __init__(self, iterator: Iterator[reverb.ReplaySample], config: DecQNConfig):
    self._iterator = iterator
    self._config = config
    self._requests: "queue.Queue" = queue.Queue()
    self._ready: "queue.Queue" = queue.Queue()
    self._outstanding = 0
    self._thread = threading.Thread(target=self._loop, name="batch-fetcher", daemon=True)
    self._thread.start()

  def _loop(self) -> None:
    try:
      while True:
        self._requests.get()
        sample = next(self._iterator)
        batch = sample_to_batch(sample, self._config.importance_sampling_exponent, self._config.prioritized)
        self._ready.put((np.asarray(sample.info.key), jax.device_put(batch)))
    except BaseException as error:  # pylint: disable=broad-except  (handed to the learner thread)
      self._ready.put(error)

  def get(self, timeout: Optional[float] = None) -> Tuple[np.ndarray, losses.Batch]:
    """Raises queue.Empty after `timeout` seconds without a batch (e.g. the rate limiter holds the sampler)."""
    if self._outstanding == 0:
      self._requests.put(None)
      self._outstanding = 1
    item = self._ready.get(timeout=timeout)
    self._outstanding = 0
    if isinstance(item, BaseException):
      raise item
    return item


class DecQNLearner(core.Learner):
  """Consumes Reverb samples, steps the jit'd update, writes |TD| priorities back, serves its parameters."""

  def __init__(self, networks: DecQNNetworks, config: DecQNConfig, iterator: Iterator[reverb.ReplaySample],
               random_key: jax.Array, replay_client: Optional[reverb.Client] = None, table_name: str = "priority_table",
               counter: Optional[counting.Counter] = None, logger: Optional[loggers.Logger] = None,
               log_every_seconds: float = 10.0):
    self._config = config
    self._batches = _BatchFetcher(iterator, config)
    self._client = replay_client
    self._table = table_name
    self._counter = counter or counting.Counter()
    self._logger = logger or loggers.NoOpLogger()
    self._log_every = log_every_seconds
    self._sgd_step = make_sgd_step(networks, config)
    self._state = init_training_state(networks, config, random_key)
    self._device_metrics: Optional[Dict[str, jnp.ndarray]] = None
    self._last_log_time = time.time()
    self._steps_at_last_log = 0
    self._host_steps = 0

  @property
  def state(self) -> TrainingState:
    return self._state

  @property
  def num_steps(self) -> int:
    """Learner steps taken, counted on the host (no device sync)."""
    return self._host_steps

  def step(self, timeout: Optional[float] = None) -> bool:
    """One SGD step; with a timeout, returns False when no batch arrived in time (nothing was done)."""
    try:
      keys, batch = self._batches.get(timeout)
    except queue.Empty:
      return False
    state, priorities, metrics = self._sgd_step(self._state, batch)
    # One host transfer per step: the priorities Reverb needs and the loss (the non-finite check). The other
    # metrics stay on the device until a log row needs them (on an accelerator every fetch is a sync).
    priorities, loss = jax.device_get((priorities, metrics["loss"]))
    if not np.isfinite(loss):
      raise NonFiniteLossError(f"non-finite loss {loss} at learner step {self._host_steps + 1}; "
                               "stopping and keeping the last good checkpoint")
    self._state = state
    self._host_steps += 1
    if self._config.prioritized and self._client is not None:
      self._write_priorities(keys, priorities)
    counts = self._counter.increment(steps=1)
    self._device_metrics = metrics
    now = time.time()
    if now - self._last_log_time >= self._log_every:
      rate = (self._host_steps - self._steps_at_last_log) / (now - self._last_log_time)
      self._logger.write({"actor_steps": 0, **counts, **self.last_metrics,
                          "learner_steps": counts.get("learner_steps", self._host_steps),
                          "sgd_steps_per_s": rate, **self._replay_stats()})
      self._last_log_time, self._steps_at_last_log = now, self._host_steps
    return True

  def _replay_stats(self) -> Dict[str, float]:
    """Replay size and the samples-per-insert actually achieved (logged with each learner row)."""
    if self._client is None:
      return {}
    info = self._client.server_info(timeout=1)[self._table]
    inserts = max(int(info.rate_limiter_info.insert_stats.completed), 1)
    samples = int(info.rate_limiter_info.sample_stats.completed)
    return {"replay_size": int(info.current_size), "samples_per_insert_achieved": samples / inserts}

  def discard_batch(self, timeout: Optional[float] = None) -> bool:
    """Consumes one batch without learning: keeps a ratio-limited table open to inserts while the program winds
    down (actors finishing an episode must not block on the rate limiter). False if none arrived in time."""
    try:
      self._batches.get(timeout)
    except queue.Empty:
      return False
    return True

  def _write_priorities(self, keys: np.ndarray, priorities: np.ndarray) -> None:
    # Synchronous on purpose: ~0.4 ms per batch, and measured faster end to end than a writer thread, whose
    # wake-ups compete with XLA's multi-threaded step for the two cores.
    self._client.mutate_priorities(self._table, updates=dict(zip(keys.tolist(), priorities.tolist())))

  @property
  def last_metrics(self) -> Dict[str, float]:
    """The newest step's metrics (fetched from the device on demand)."""
    if self._device_metrics is None:
      return {}
    return {k: float(v) for k, v in jax.device_get(self._device_metrics).items()}

  def get_variables(self, names: List[str]) -> List[Any]:
    return [self._state.params for _ in names]

  def save(self) -> TrainingState:
    return jax.device_get(self._state)

  def restore(self, state: TrainingState) -> None:
    self._state = jax.tree_util.tree_map(jnp.asarray, TrainingState(*state))
    self._host_steps = int(self._state.steps)
    self._steps_at_last_log = self._host_steps
    logging.info("learner restored at step %d", self._host_steps)
