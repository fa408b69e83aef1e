"""Factories for every DecQN component: replay table, adder, dataset, learner, actors.

The launch layer (launch/) calls these and wires the results into processes; nothing here knows whether it
runs in one process or in a Launchpad program.
"""
from typing import Iterator, Optional

import jax
import reverb
from acme import adders, specs
from acme.adders import reverb as adders_reverb
from acme.datasets import make_reverb_dataset
from acme.utils import counting, loggers

from decqn_acme.agents.decqn.actors import DecQNActor, ParameterClient
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import DecQNLearner
from decqn_acme.agents.decqn.networks import DecQNNetworks, make_networks

TABLE = adders_reverb.DEFAULT_PRIORITY_TABLE


class DecQNBuilder:
  """Builds the agent's parts from one config and the environment spec."""

  def __init__(self, config: DecQNConfig):
    self.config = config

  def make_networks(self, environment_spec: specs.EnvironmentSpec) -> DecQNNetworks:
    return make_networks(self.config, environment_spec.observations.shape, environment_spec.actions.shape[0])

  def make_replay_table(self, environment_spec: specs.EnvironmentSpec, rate_limited: bool) -> reverb.Table:
    """Prioritized (or uniform) FIFO table of n-step transitions.

    rate_limited=True (distributed): Reverb keeps samples-per-insert at the configured ratio once the table holds
    `min_replay_size` items, with an error buffer so actors and learner run without lock-step stalls.
    rate_limited=False (single process): only a minimum size; the single-process loop paces the learner itself,
    since a blocking ratio limiter would deadlock a process that both inserts and samples.
    """
    c = self.config
    sampler = reverb.selectors.Prioritized(c.priority_exponent) if c.prioritized else reverb.selectors.Uniform()
    if rate_limited:
      error_buffer = max(c.min_replay_size * c.samples_per_insert * c.samples_per_insert_tolerance,
                         2.0 * c.samples_per_insert, 2.0 * c.batch_size)
      limiter = reverb.rate_limiters.SampleToInsertRatio(
          samples_per_insert=c.samples_per_insert, min_size_to_sample=c.min_replay_size, error_buffer=error_buffer)
    else:
      limiter = reverb.rate_limiters.MinSize(c.min_replay_size)
    return reverb.Table(
        name=TABLE, sampler=sampler, remover=reverb.selectors.Fifo(), max_size=c.max_replay_size,
        rate_limiter=limiter, signature=adders_reverb.NStepTransitionAdder.signature(environment_spec))

  def make_adder(self, client: reverb.Client) -> adders.Adder:
    return adders_reverb.NStepTransitionAdder(client=client, n_step=self.config.n_step, discount=self.config.discount)

  def make_dataset_iterator(self, server_address: str) -> Iterator[reverb.ReplaySample]:
    # Two parallel sampling workers: Acme's default of 12 costs ~60% more CPU per batch on a 2-core machine,
    # CPU the jit'd SGD step needs (measured with launch/bench.py).
    dataset = make_reverb_dataset(server_address=server_address, batch_size=self.config.batch_size,
                                  prefetch_size=self.config.prefetch_size, table=TABLE,
                                  num_parallel_calls=self.config.dataset_parallel_calls)
    return dataset.as_numpy_iterator()

  def make_learner(self, networks: DecQNNetworks, iterator: Iterator[reverb.ReplaySample],
                   replay_client: Optional[reverb.Client], random_key: jax.Array,
                   counter: Optional[counting.Counter] = None, logger: Optional[loggers.Logger] = None,
                   log_every_seconds: float = 10.0) -> DecQNLearner:
    return DecQNLearner(networks, self.config, iterator, random_key, replay_client=replay_client, table_name=TABLE,
                        counter=counter, logger=logger, log_every_seconds=log_every_seconds)

  def make_actor(self, networks: DecQNNetworks, variable_source, seed: int, adder: Optional[adders.Adder] = None,
                 evaluation: bool = False, update_period: Optional[int] = None,
                 asynchronous: bool = True) -> DecQNActor:
    period = update_period or self.config.variable_update_period
    parameters = ParameterClient(variable_source, period, asynchronous=asynchronous)
    epsilon = 0.0 if evaluation else self.config.epsilon
    return DecQNActor(networks, parameters, epsilon=epsilon, seed=seed, adder=adder,
                      exploration=self.config.exploration)
