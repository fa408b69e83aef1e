"""DecQNActor: greedy = per-dimension argmax of the max over critics; epsilon explores per dimension uniformly."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from decqn_acme.agents.decqn.actors import exploration_rate, exploration_summary
from decqn_acme.agents.decqn.actors import DecQNActor, ParameterClient
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import ActionLayout, DecQNNetworks

import fakes


class StaticSource:
  """A core.VariableSource serving fixed parameters."""

  def __init__(self, params):
    self.params = params
    self.calls = 0

  def get_variables(self, names):
    self.calls += 1
    return [self.params for _ in names]


# Hand-made utilities, 2 critics x 2 dims x 3 bins, independent of the observation.
#   dim 0: critic 0 (0, 10, 0), critic 1 (9, -10, 0): max (9, 10, 0) -> bin 1, but the mean (4.5, 0, 0) -> bin 0.
#   dim 1: critic 0 (1, 0, 0),  critic 1 (0, 0, 2):   max (1, 0, 2)  -> bin 2.
HAND_Q = np.array([[[0, 10, 0], [1, 0, 0]],
                   [[9, -10, 0], [0, 0, 2]]], np.float32)


def _hand_networks():
  def apply(params, obs):
    return jnp.broadcast_to(params["q"][:, None], (2, obs.shape[0], 2, 3))
  return DecQNNetworks(init=lambda key: {"q": jnp.asarray(HAND_Q)}, apply=apply, encode=lambda p, o: o,
                       critics=apply, layout=ActionLayout(2, 3), atoms=None, pixels=False)


def _actor(networks, params, epsilon, seed=0, exploration="per_dimension"):
  return DecQNActor(networks, ParameterClient(StaticSource(params), update_period=1, asynchronous=False),
                    epsilon=epsilon, seed=seed, exploration=exploration)


def test_greedy_is_per_dim_argmax_of_max_over_critics():
  networks = _hand_networks()
  actor = _actor(networks, networks.init(None), epsilon=0.0)
  obs = np.zeros(4, np.float32)
  for _ in range(5):
    action = actor.select_action(obs)
    assert action.dtype == np.int32 and action.shape == (2,)
    np.testing.assert_array_equal(action, [1, 2])


def test_greedy_with_real_network_and_builder():
  config = DecQNConfig(hidden_size=16, epsilon=0.5)
  spec = fakes.environment_spec(obs_shape=(4,), num_dims=3)
  builder = DecQNBuilder(config)
  networks = builder.make_networks(spec)
  params = networks.init(jax.random.PRNGKey(0))
  actor = builder.make_actor(networks, StaticSource(params), seed=0, evaluation=True, asynchronous=False)
  rng = np.random.default_rng(0)
  for _ in range(10):
    obs = rng.normal(size=4).astype(np.float32)
    q = np.asarray(networks.apply(params, obs[None]))[:, 0]  # [critics, dims, bins]
    action = actor.select_action(obs)
    np.testing.assert_array_equal(action, q.max(axis=0).argmax(axis=-1))
    spec.actions.validate(action)


@pytest.mark.parametrize("exploration", ["per_dimension", "authors"])
def test_epsilon_one_is_uniform_per_dimension(exploration):
  networks = _hand_networks()
  actor = _actor(networks, networks.init(None), epsilon=1.0, seed=123, exploration=exploration)
  actions = np.stack([actor.select_action(np.zeros(4, np.float32)) for _ in range(3000)])
  assert actions.dtype == np.int32 and actions.min() >= 0 and actions.max() <= 2
  for d in range(2):
    freq = np.bincount(actions[:, d], minlength=3) / len(actions)
    np.testing.assert_allclose(freq, 1 / 3, atol=0.04)  # ~5 standard deviations
  # Dimensions explore independently: every joint bin pair shows up about 1/9 of the time.
  joint = np.bincount(actions[:, 0] * 3 + actions[:, 1], minlength=9) / len(actions)
  np.testing.assert_allclose(joint, 1 / 9, atol=0.035)


def test_intermediate_epsilon_is_a_per_dimension_rate():
  networks = _hand_networks()
  actor = _actor(networks, networks.init(None), epsilon=0.3, seed=7)
  actions = np.stack([actor.select_action(np.zeros(4, np.float32)) for _ in range(3000)])
  # Each dimension leaves its greedy bin with probability epsilon * (bins - 1) / bins = 0.2.
  off = actions != np.array([1, 2])
  np.testing.assert_allclose(off.mean(axis=0), 0.2, atol=0.035)
  # Independently per dimension: both leave greedy with probability 0.2^2 = 0.04 (one joint coin would give
  # 0.3 * (2/3)^2 = 0.13).
  np.testing.assert_allclose(off.all(axis=1).mean(), 0.04, atol=0.015)


def test_authors_exploration_renormalises_the_per_dimension_distribution():
  """The authors' epsilon_greedy: per dimension p = eps / (bins * dims) + (1 - eps) * greedy, renormalised.

  eps 0.3, 2 dims, 3 bins: a non-greedy bin has 0.05 / 0.85 = 0.0588, so a dimension leaves its greedy bin with
  probability 2 * 0.0588 = 0.1176 (the literal per-dimension reading gives 0.2).
  """
  assert exploration_rate(0.3, 2, "authors") == pytest.approx(0.15 / 0.85)
  assert exploration_rate(0.3, 2, "per_dimension") == 0.3
  assert exploration_rate(0.1, 6, "authors") == pytest.approx((0.1 / 6) / (0.9 + 0.1 / 6))  # 0.018
  assert exploration_rate(0.5, 2, "authors") == pytest.approx(1 / 3)
  networks = _hand_networks()
  actor = _actor(networks, networks.init(None), epsilon=0.3, seed=11, exploration="authors")
  actions = np.stack([actor.select_action(np.zeros(4, np.float32)) for _ in range(6000)])
  off = actions != np.array([1, 2])
  np.testing.assert_allclose(off.mean(axis=0), 2 * 0.05 / 0.85, atol=0.02)
  np.testing.assert_allclose(off.all(axis=1).mean(), (2 * 0.05 / 0.85) ** 2, atol=0.008)  # still independent


def test_dqn_baseline_explores_jointly_under_the_authors_semantics():
  """Ordinary epsilon-greedy over bins ** dims joint actions: with prob. eps the whole action is redrawn."""
  config = DecQNConfig(hidden_size=16, algorithm="dqn", num_bins=3, epsilon=0.3)
  spec = fakes.environment_spec(num_dims=3)
  builder = DecQNBuilder(config)
  networks = builder.make_networks(spec)
  params = networks.init(jax.random.PRNGKey(0))
  greedy = builder.make_actor(networks, StaticSource(params), seed=0, evaluation=True, asynchronous=False)
  actor = builder.make_actor(networks, StaticSource(params), seed=3, asynchronous=False)
  obs = np.zeros(4, np.float32)
  best = greedy.select_action(obs)
  actions = np.stack([actor.select_action(obs) for _ in range(4000)])
  off = actions != best
  # P(fully greedy) = 1 - 0.3 * (1 - 1/27) = 0.711; P(every dim off) = 0.3 * (2/3)^3 = 0.089 (independent
  # per-dimension draws at the same marginal 0.2 would give 0.008).
  np.testing.assert_allclose((~off).all(axis=1).mean(), 1 - 0.3 * (1 - 1 / 27), atol=0.025)
  np.testing.assert_allclose(off.all(axis=1).mean(), 0.3 * (2 / 3) ** 3, atol=0.02)
  # The numbers: DecQN on 6 dims at eps 0.1 leaves the greedy bin 0.012 of the time per dimension under
  # the authors' semantics (fully greedy steps 93%), 0.067 per dimension literally (66%).
  decqn = exploration_summary(0.1, 6, 3, "authors", joint=False)
  assert decqn["per_dimension_non_greedy_rate"] == pytest.approx(0.0121, abs=1e-4)
  literal = exploration_summary(0.1, 6, 3, "per_dimension", joint=False)
  assert literal["fully_greedy_step_probability"] == pytest.approx((1 - 0.1 * 2 / 3) ** 6)
  summary = exploration_summary(0.1, 6, 3, "authors", joint=True)
  assert summary["joint"] and summary["fully_greedy_step_probability"] == pytest.approx(1 - 0.1 * (1 - 3 ** -6))


def test_actions_within_spec_for_joint_dqn_actor():
  config = DecQNConfig(hidden_size=16, algorithm="dqn", num_bins=3, epsilon=0.2)
  spec = fakes.environment_spec(num_dims=3)
  builder = DecQNBuilder(config)
  networks = builder.make_networks(spec)
  actor = builder.make_actor(networks, StaticSource(networks.init(jax.random.PRNGKey(0))), seed=0,
                             asynchronous=False)
  rng = np.random.default_rng(1)
  for _ in range(50):
    action = actor.select_action(rng.normal(size=4).astype(np.float32))
    assert action.dtype == np.int32 and action.shape == (3,)
    spec.actions.validate(action)


def test_parameter_client_refreshes_every_period():
  source = StaticSource({"q": jnp.asarray(HAND_Q)})
  client = ParameterClient(source, update_period=3, asynchronous=False)
  client.params
  assert source.calls == 1
  for _ in range(6):
    client.update()
  assert source.calls == 3  # initial fetch + at steps 3 and 6
  client.update(wait=True)
  assert source.calls == 4
