"""DecQNLearner through a real in-process Reverb table: TD error goes down, priorities are written back, the target
network is a periodic hard copy, and save()/restore() round-trips."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reverb
from acme import specs, types

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.builder import TABLE, DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.checkpointing import Checkpointer

import fakes

CONFIG = DecQNConfig(hidden_size=32, batch_size=32, min_replay_size=64, max_replay_size=10_000,
                     learning_rate=1e-3, target_update_period=5, prefetch_size=1, n_step=3)
ENV_KWARGS = dict(obs_shape=(4,), num_dims=2, num_bins=3, episode_length=25)


class Setup:
  """Replay server filled with fake-environment transitions, and a learner reading from it."""

  def __init__(self, config: DecQNConfig, num_episodes: int = 6):
    self.config = config.validate(num_action_dims=2)
    self.env = fakes.FakeEnvironment(**ENV_KWARGS)
    self.spec = specs.make_environment_spec(self.env)
    self.builder = DecQNBuilder(self.config)
    self.server = reverb.Server([self.builder.make_replay_table(self.spec, rate_limited=False)], port=None)
    self.address = f"localhost:{self.server.port}"
    self.client = reverb.Client(self.address)
    adder = self.builder.make_adder(self.client)
    fakes.run_episodes(self.env, adder, num_episodes=num_episodes, seed=0)
    adder.reset()
    self.networks = self.builder.make_networks(self.spec)
    self.sampled_batches = []  # key arrays of the batches the learner pulled from the dataset, in order

  def make_learner(self, seed: int = 0):
    def recording(iterator):
      for sample in iterator:
        self.sampled_batches.append(np.asarray(sample.info.key).tolist())
        yield sample
    iterator = recording(self.builder.make_dataset_iterator(self.address))
    return self.builder.make_learner(self.networks, iterator, self.client, jax.random.PRNGKey(seed))

  def priorities(self, num_samples: int = 600):
    """key -> priority for the items seen in `num_samples` plain-client samples."""
    return {s.info.key: s.info.priority for s in fakes.sample_items(self.client, TABLE, num_samples)}

  def fixed_batch(self, num_samples: int = 64) -> losses.Batch:
    tr = fakes.stack_transitions(fakes.sample_items(self.client, TABLE, num_samples))
    return losses.Batch(observation=tr.observation, action=self.networks.layout.encode(tr.action), reward=tr.reward,
                        discount=tr.discount, next_observation=tr.next_observation,
                        weights=np.ones(num_samples, np.float32))

  def close(self):
    self.server.stop()


@pytest.fixture
def setup():
  s = Setup(CONFIG)
  yield s
  s.close()


def _mean_abs_td(setup, state, batch):
  _, (priorities, metrics) = losses.decqn_loss(setup.networks, setup.config, state.params, state.target_params,
                                               batch, jax.random.PRNGKey(0))
  return float(np.mean(priorities))


def _tree_equal(a, b):
  la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
  return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def test_replay_holds_adder_transitions(setup):
  size = fakes.table_size(setup.client, TABLE)
  # 25-step episodes with n = 3: 25 + (n - 1) items per episode (two short ones at the start).
  assert size == 6 * 27
  assert set(setup.priorities(300).values()) == {1.0}  # the adder inserts with priority 1


def test_learner_updates_priorities_of_sampled_items(setup):
  before = setup.priorities()
  assert set(before.values()) == {1.0}
  learner = setup.make_learner()
  states = []  # the training state each step started from
  for _ in range(6):
    states.append(learner.state)
    learner.step()
  samples = fakes.sample_items(setup.client, TABLE, 1500)
  after = {s.info.key: s.info.priority for s in samples}
  changed = {k for k, p in after.items() if p != 1.0}
  assert changed, "no priority was written back to the table"
  # The learner may prefetch batches ahead (FIFO); the first 6 pulled batches are the ones it trained on.
  assert len(setup.sampled_batches) >= 6
  trained = set().union(*map(set, setup.sampled_batches[:6]))
  # Exactly the items the learner trained on changed priority (among the items we saw again).
  assert changed <= trained
  seen_trained = set(after) & trained
  assert len(seen_trained) > 20 and seen_trained <= changed
  assert all(np.isfinite(p) and p >= 0 for p in after.values())
  assert learner.num_steps == 6 and int(learner.state.steps) == 6

  # Each written priority is the item's mean |TD| over the critics under the params of the last step that used it.
  last_use = {k: i for i, keys in enumerate(setup.sampled_batches[:6]) for k in keys}
  by_key = {s.info.key: s for s in samples}
  keys = sorted(seen_trained)
  tr = fakes.stack_transitions([by_key[k] for k in keys])
  batch = losses.Batch(tr.observation, tr.action, tr.reward, tr.discount, tr.next_observation,
                       np.ones(len(keys), np.float32))
  td_of = jax.jit(lambda state: losses.decqn_loss(setup.networks, setup.config, state.params, state.target_params,
                                                  batch, jax.random.PRNGKey(0))[1][0])
  expected = np.stack([np.asarray(td_of(state)) for state in states])  # [step, item]
  np.testing.assert_allclose([after[k] for k in keys], expected[[last_use[k] for k in keys], np.arange(len(keys))],
                             rtol=1e-4, atol=1e-6)


def test_uniform_replay_leaves_priorities_alone():
  s = Setup(dataclasses.replace(CONFIG, prioritized=False), num_episodes=3)
  try:
    learner = s.make_learner()
    for _ in range(3):
      learner.step()
    assert set(s.priorities(300).values()) == {1.0}
  finally:
    s.close()


def test_learner_reduces_td_error_on_a_fixed_batch():
  config = dataclasses.replace(CONFIG, target_update_period=1000)  # fixed target: pure regression
  s = Setup(config)
  try:
    batch = s.fixed_batch()
    learner = s.make_learner()
    initial = learner.state
    before = _mean_abs_td(s, initial, batch)
    learner.step()
    first_copy = learner.state.target_params  # the hard copy after learner step 1 (the authors' timing)
    for _ in range(59):
      learner.step()
    assert _tree_equal(learner.state.target_params, first_copy)
    after = _mean_abs_td(s, learner.state, batch)
    assert after < 0.7 * before, (before, after)
    assert np.isfinite(learner.last_metrics["loss"])
  finally:
    s.close()


def test_target_params_are_a_periodic_hard_copy(setup):
  period = setup.config.target_update_period  # 5
  learner = setup.make_learner()
  assert _tree_equal(learner.state.target_params, learner.state.params)  # step 0: target = online
  last_copy = learner.state.params
  for step in range(1, 2 * period + 2):
    learner.step()
    state = learner.state
    assert int(state.steps) == step
    if (step - 1) % period == 0:  # steps 1, 1 + period, ...: the authors copy when num_steps % period == 0
      # before incrementing their counter
      assert _tree_equal(state.target_params, state.params), f"target != online right after step {step}"
      assert not _tree_equal(state.target_params, last_copy)
      last_copy = state.params
    else:
      assert not _tree_equal(state.target_params, state.params), f"target == online after step {step}"
      assert _tree_equal(state.target_params, last_copy), f"target moved between copies at step {step}"


def test_save_restore_round_trip(setup, tmp_path):
  learner = setup.make_learner(seed=0)
  for _ in range(7):
    learner.step()
  saved = learner.save()
  assert int(saved.steps) == 7

  path = Checkpointer(str(tmp_path)).save(learner.num_steps, saved, {"counts": {"learner_steps": 7}})
  assert path.endswith(".npz")  # no pickles: loading cannot run code
  latest = Checkpointer(str(tmp_path)).latest(template=setup.make_learner(seed=2).save())
  assert latest.step == 7 and latest.counter["counts"] == {"learner_steps": 7}
  loaded = latest.learner

  fresh = setup.make_learner(seed=1)
  assert not _tree_equal(fresh.state.params, saved.params)
  fresh.restore(loaded)
  assert fresh.num_steps == 7 and int(fresh.state.steps) == 7
  for field in ("params", "target_params", "opt_state", "rng"):
    assert _tree_equal(getattr(fresh.state, field), getattr(saved, field)), field

  # The restored learner continues from there: one step on the same batch gives identical results.
  batch = setup.fixed_batch(32)
  from decqn_acme.agents.decqn.learning import make_sgd_step
  sgd_step = make_sgd_step(setup.networks, setup.config)
  a, pa, _ = sgd_step(learner.state, batch)
  b, pb, _ = sgd_step(fresh.state, batch)
  assert _tree_equal(a.params, b.params) and np.array_equal(pa, pb) and int(b.steps) == 8


def test_sample_to_batch_importance_weights():
  from decqn_acme.agents.decqn.learning import sample_to_batch
  data = types.Transition(observation=np.zeros((4, 4), np.float32), action=np.zeros((4, 2), np.int32),
                                reward=np.arange(4, dtype=np.float32), discount=np.ones(4, np.float32),
                                next_observation=np.ones((4, 4), np.float32), extras=())
  info = reverb.SampleInfo(key=np.arange(4, dtype=np.uint64), probability=np.array([0.25, 0.5, 0.125, 0.125]),
                           table_size=np.full(4, 4, np.int64), priority=np.ones(4))
  batch = sample_to_batch(reverb.ReplaySample(info=info, data=data), importance_sampling_exponent=0.5,
                          prioritized=True)
  # (N p)^-0.5 = (1, 2, 0.5, 0.5)^-0.5 = (1, 0.7071, 1.4142, 1.4142); normalised by the max: (0.7071, 0.5, 1, 1).
  np.testing.assert_allclose(batch.weights, [np.sqrt(0.5), 0.5, 1.0, 1.0], rtol=1e-6)
  assert batch.weights.dtype == np.float32
  np.testing.assert_array_equal(batch.reward, data.reward)
  np.testing.assert_array_equal(batch.next_observation, data.next_observation)
  uniform = sample_to_batch(reverb.ReplaySample(info=info, data=data), 0.5, prioritized=False)
  np.testing.assert_array_equal(uniform.weights, np.ones(4, np.float32))


@pytest.mark.parametrize("overrides", [{"algorithm": "dqn"}, {"head": "c51", "num_atoms": 11, "v_min": -10.0,
                                                                "v_max": 10.0}])
def test_sgd_step_encodes_env_actions_for_the_network_layout(overrides):
  from decqn_acme.agents.decqn.learning import init_training_state, make_sgd_step
  from decqn_acme.agents.decqn.networks import make_networks
  config = dataclasses.replace(CONFIG, **overrides).validate(num_action_dims=2)
  networks = make_networks(config, (4,), num_dims=2)
  rng = np.random.default_rng(0)
  batch = losses.Batch(observation=rng.normal(size=(8, 4)).astype(np.float32),
                       action=rng.integers(0, 3, (8, 2)).astype(np.int32),  # env bins [B, dims]
                       reward=rng.normal(size=8).astype(np.float32), discount=np.full(8, 0.98, np.float32),
                       next_observation=rng.normal(size=(8, 4)).astype(np.float32), weights=np.ones(8, np.float32))
  state = init_training_state(networks, config, jax.random.PRNGKey(0))
  new_state, priorities, metrics = make_sgd_step(networks, config)(state, batch)
  assert priorities.shape == (8,) and np.isfinite(float(metrics["loss"])) and int(new_state.steps) == 1
  assert not _tree_equal(new_state.params, state.params)
  encoded = batch._replace(action=networks.layout.encode(batch.action))
  if config.algorithm == "dqn":
    assert encoded.action.shape == (8, 1)
    np.testing.assert_array_equal(encoded.action[:, 0], batch.action[:, 0] * 3 + batch.action[:, 1])
  loss, (expected, _) = losses.decqn_loss(networks, config, state.params, state.target_params, encoded,
                                          jax.random.PRNGKey(0))
  np.testing.assert_allclose(float(metrics["loss"]), float(loss), rtol=1e-5)
  np.testing.assert_allclose(priorities, expected, rtol=1e-5)
