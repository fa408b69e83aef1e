"""The DecQN losses against hand-computed examples, end to end with real networks, and Acme's n-step semantics.

Every expected number below was worked out by hand (the arithmetic is in the comments); the tests do not
re-implement the functions they check.
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reverb
from acme import specs
from acme.adders import reverb as adders_reverb

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.builder import TABLE, DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import ActionLayout, DecQNNetworks, make_networks

import fakes

# ---------------------------------------------------------------------------------------------------------------
# Scalar head: 2 critics, batch 2, 2 dims, 3 bins, gamma = 0.5, n = 3.
#
# Sample 0: n-step rewards (1, 2, 4) -> R = 1 + 0.5*2 + 0.25*4 = 3; env discounts 1 -> Acme's D = gamma^2 = 0.25;
#           the learner's bootstrap discount = gamma * D = 0.125 (= gamma^3).
# Sample 1: terminal inside the n steps: R = 2, D = 0 -> bootstrap discount 0 (next-state values must not matter).
# ---------------------------------------------------------------------------------------------------------------
GAMMA = 0.5
REWARD = np.array([3.0, 2.0], np.float32)
BOOTSTRAP = np.array([0.125, 0.0], np.float32)
WEIGHTS = np.array([1.0, 0.5], np.float32)
ACTION = np.array([[0, 2], [1, 1]], np.int32)  # [B, dims]

# q_tm1[c, b, dim, bin]; the taken bins are ACTION.
Q_TM1 = np.array([
    [  # critic 0
        [[2, 9, 9], [9, 9, 4]],  # sample 0: taken (2, 4): mean 3, sum 6
        [[0, 5, 0], [0, 1, 0]],  # sample 1: taken (5, 1): mean 3, sum 6
    ],
    [  # critic 1
        [[1, 0, 0], [0, 0, 2]],  # sample 0: taken (1, 2): mean 1.5, sum 3
        [[0, 2, 0], [0, -2, 0]],  # sample 1: taken (2, -2): mean 0, sum 0
    ],
], np.float32)

# Online critics at s_{t+n}: each critic selects its OWN next bin per dimension (the authors' q1/q2_t_selector).
# The two critics disagree on sample 0: critic 0 picks bins (1, 2), critic 1 picks bins (0, 0). (Their average,
# dim0 (1, 1.75, 0) and dim1 (1, 0, 2), would pick (1, 2) for both: what a shared argmax computes.)
Q_ONLINE_T = np.array([
    [
        [[1, 3, 0], [0, 0, 4]],
        [[7, 0, 0], [0, 7, 0]],
    ],
    [
        [[1, 0.5, 0], [2, 0, 0]],
        [[7, 0, 0], [0, 7, 0]],
    ],
], np.float32)

# Target critics at s_{t+n}: their average evaluates. Sample 0 average: dim0 (8, 4, 0), dim1 (0, 8, 6).
#   critic 0 (bins 1, 2): values (4, 6) -> mean 5, sum 10
#   critic 1 (bins 0, 0): values (8, 0) -> mean 4, sum 8
Q_TARGET_T = np.array([
    [
        [[8, 2, 0], [0, 10, 4]],
        [[50, 50, 50], [50, 50, 50]],
    ],
    [
        [[8, 6, 0], [0, 6, 8]],
        [[50, 50, 50], [50, 50, 50]],
    ],
], np.float32)


def _td(aggregation="mean", **kw):
  args = dict(q_tm1=Q_TM1, q_online_t=Q_ONLINE_T, q_target_t=Q_TARGET_T, action=ACTION, reward=REWARD,
              bootstrap_discount=BOOTSTRAP)
  args.update(kw)
  args = {k: jnp.asarray(v) for k, v in args.items()}
  return losses.scalar_td_errors(aggregation=aggregation, **args)


def test_scalar_td_errors_and_loss_hand_example():
  assert BOOTSTRAP[0] == GAMMA ** 3
  td = _td()
  # Critic 0: y0 = 3 + 0.125 * mean(4, 6) = 3.625; critic 1: y0 = 3 + 0.125 * mean(8, 0) = 3.5; y1 = 2.
  # critic 0: 3.625 - 3 = 0.625, 2 - 3 = -1;  critic 1: 3.5 - 1.5 = 2.0, 2 - 0 = 2.
  # (A shared argmax of the critics' average would give critic 1 3.625 - 1.5 = 2.125.)
  np.testing.assert_allclose(np.asarray(td), [[[0.625], [-1.0]], [[2.0], [2.0]]], rtol=1e-6)

  loss, priorities = losses.scalar_loss(td, jnp.asarray(WEIGHTS), huber_delta=1.0, optimistic=False)
  # Huber(delta 1): h(0.625) = 0.5*0.390625 = 0.1953125; h(-1) = 0.5; h(2) = 0.5 + 1 = 1.5.
  # critic 0: (1 * 0.1953125 + 0.5 * 0.5) / 2 = 0.22265625;  critic 1: (1 * 1.5 + 0.5 * 1.5) / 2 = 1.125.
  # loss = sum over critics = 1.34765625.
  np.testing.assert_allclose(float(loss), 1.34765625, rtol=1e-6)
  # priorities = mean over critics of |td|: (0.625 + 2.0) / 2 = 1.3125, (1 + 2) / 2 = 1.5.
  np.testing.assert_allclose(np.asarray(priorities), [1.3125, 1.5], rtol=1e-6)
  assert priorities.shape == (2,)


def test_huber_delta_is_used():
  loss, _ = losses.scalar_loss(_td(), jnp.asarray(WEIGHTS), huber_delta=3.0, optimistic=False)
  # delta 3: all |td| <= 3 -> 0.5 td^2: h = 0.1953125, 0.5, 2, 2.
  # critic 0: (0.1953125 + 0.25) / 2 = 0.22265625; critic 1: (2 + 1.0) / 2 = 1.5.
  np.testing.assert_allclose(float(loss), 1.72265625, rtol=1e-6)


def test_one_critic_selects_online_and_evaluates_with_its_target():
  """--nodouble_q (the authors' use_double_q=False): one critic, still online-select / target-evaluate."""
  td = _td(q_tm1=Q_TM1[:1], q_online_t=Q_ONLINE_T[:1], q_target_t=Q_TARGET_T[:1])
  # Online critic 0 picks bins (1, 2); target critic 0 alone evaluates: dim0 (8, 2, 0) -> 2, dim1 (0, 10, 4) -> 4.
  # y0 = 3 + 0.125 * mean(2, 4) = 3.375 -> td 0.375; y1 = 2 -> td -1.
  np.testing.assert_allclose(np.asarray(td), [[[0.375], [-1.0]]], rtol=1e-6)


def test_terminal_sample_ignores_next_state():
  q_target_t = Q_TARGET_T.copy()
  q_target_t[:, 1] = -1e3  # sample 1 has bootstrap discount 0
  td = _td(q_target_t=q_target_t)
  np.testing.assert_allclose(np.asarray(td)[:, 1, 0], [-1.0, 2.0], rtol=1e-6)
  np.testing.assert_allclose(np.asarray(td)[:, 0, 0], [0.625, 2.0], rtol=1e-6)


def test_aggregation_sum_hand_example():
  td = _td(aggregation="sum")
  # critic 0: y0 = 3 + 0.125 * (4 + 6) = 4.25 -> 4.25 - 6 = -1.75, 2 - 6 = -4;
  # critic 1: y0 = 3 + 0.125 * (8 + 0) = 4 -> 4 - 3 = 1, 2 - 0 = 2.
  np.testing.assert_allclose(np.asarray(td), [[[-1.75], [-4.0]], [[1.0], [2.0]]], rtol=1e-6)


def test_aggregation_none_hand_example():
  td = _td(aggregation="none")
  # Per-dimension targets: critic 0 y0 = (3 + 0.125*4, 3 + 0.125*6) = (3.5, 3.75); critic 1 y0 = (3 + 0.125*8,
  # 3 + 0.125*0) = (4, 3); y1 = (2, 2).
  # critic 0: s0 (3.5-2, 3.75-4) = (1.5, -0.25), s1 (2-5, 2-1) = (-3, 1)
  # critic 1: s0 (4-1, 3-2) = (3, 1),            s1 (2-2, 2+2) = (0, 4)
  expected = [[[1.5, -0.25], [-3.0, 1.0]], [[3.0, 1.0], [0.0, 4.0]]]
  np.testing.assert_allclose(np.asarray(td), expected, rtol=1e-6)
  loss, priorities = losses.scalar_loss(td, jnp.asarray(WEIGHTS), huber_delta=1.0, optimistic=False)
  # Huber averaged over dims: c0 s0 (1.0 + 0.03125)/2 = 0.515625, c0 s1 (2.5 + 0.5)/2 = 1.5,
  #                           c1 s0 (2.5 + 0.5)/2 = 1.5,          c1 s1 (0 + 3.5)/2 = 1.75.
  # critic 0: (0.515625 + 0.5*1.5)/2 = 0.6328125; critic 1: (1.5 + 0.5*1.75)/2 = 1.1875; total 1.8203125.
  np.testing.assert_allclose(float(loss), 1.8203125, rtol=1e-6)
  # priorities: mean |td| over critics and dims: (1.5+0.25+3+1)/4 = 1.4375, (3+1+0+4)/4 = 2.
  np.testing.assert_allclose(np.asarray(priorities), [1.4375, 2.0], rtol=1e-6)


def test_aggregate_helper():
  x = jnp.array([[1.0, 2.0, 6.0]])
  np.testing.assert_allclose(losses.aggregate(x, "mean"), [[3.0]])
  np.testing.assert_allclose(losses.aggregate(x, "sum"), [[9.0]])
  np.testing.assert_allclose(losses.aggregate(x, "none"), [[1.0, 2.0, 6.0]])


def test_optimistic_ignores_negative_td_in_loss_but_not_in_priorities():
  td = _td()
  loss, priorities = losses.scalar_loss(td, jnp.asarray(WEIGHTS), huber_delta=1.0, optimistic=True)
  # critic 0 sample 1 (td -1) drops out: critic 0: 0.1953125 / 2 = 0.09765625; critic 1: 1.125; total 1.22265625.
  np.testing.assert_allclose(float(loss), 1.22265625, rtol=1e-6)
  # Priorities keep the unclipped |td| (a sample the optimistic loss ignores can still be surprising).
  np.testing.assert_allclose(np.asarray(priorities), [1.3125, 1.5], rtol=1e-6)


def _loss_of_q_tm1(q_tm1, optimistic):
  td = _td(q_tm1=q_tm1)
  return losses.scalar_loss(td, jnp.asarray(WEIGHTS), 1.0, optimistic)[0]


def test_gradients_only_through_taken_q_and_not_through_target():
  grad = np.asarray(jax.grad(_loss_of_q_tm1)(jnp.asarray(Q_TM1), False))
  taken = np.zeros_like(Q_TM1, bool)
  for b in range(2):
    for d in range(2):
      taken[:, b, d, ACTION[b, d]] = True
  assert np.all(grad[~taken] == 0.0)
  assert np.all(grad[taken] != 0.0)
  # d loss / d Q_j(s, a_j) for critic 0 sample 0: td 0.625 (quadratic), weight 1, batch mean 1/2, dims mean 1/2:
  #   -0.625 * 1 * 1/2 * 1/2 = -0.15625
  np.testing.assert_allclose(grad[0, 0, 0, 0], -0.15625, rtol=1e-6)
  # critic 1 sample 1: td 2 (linear part, slope 1), weight 0.5: -1 * 0.5 * 1/2 * 1/2 = -0.125
  np.testing.assert_allclose(grad[1, 1, 1, 1], -0.125, rtol=1e-6)
  # Optimistic: critic 0 sample 1 has td -1 -> no gradient at all.
  grad_opt = np.asarray(jax.grad(_loss_of_q_tm1)(jnp.asarray(Q_TM1), True))
  assert np.all(grad_opt[0, 1] == 0.0)
  assert grad_opt[0, 0, 0, 0] != 0.0

  def loss_of_next(q_online_t, q_target_t):
    return losses.scalar_loss(_td(q_online_t=q_online_t, q_target_t=q_target_t), jnp.asarray(WEIGHTS), 1.0,
                              False)[0]
  g_online, g_target = jax.grad(loss_of_next, argnums=(0, 1))(jnp.asarray(Q_ONLINE_T), jnp.asarray(Q_TARGET_T))
  assert np.all(np.asarray(g_online) == 0.0) and np.all(np.asarray(g_target) == 0.0)


# ---------------------------------------------------------------------------------------------------------------
# C51 head: atoms z = (-1, 0, 1).
# ---------------------------------------------------------------------------------------------------------------
ATOMS = jnp.array([-1.0, 0.0, 1.0])
LOG = lambda *p: np.log(np.array(p, np.float32))


def test_c51_projection_and_cross_entropy_hand_example():
  """1 critic, 1 dim, 2 bins, batch 2."""
  # s_t logits per bin (taken bins: sample 0 -> bin 0, sample 1 -> bin 1).
  logits_tm1 = np.stack([
      np.stack([LOG(0.25, 0.25, 0.5), LOG(0.6, 0.2, 0.2)]),  # sample 0: taken bin 0 predicts (.25, .25, .5)
      np.stack([LOG(0.6, 0.2, 0.2), LOG(0.5, 0.25, 0.25)]),  # sample 1: taken bin 1 predicts (.5, .25, .25)
  ])[None, :, None]  # [C=1, B=2, D=1, bins=2, atoms=3]
  # s_{t+n}: online logits prefer bin 1 (E = +0.7 vs -0.7); the target's own expectation prefers bin 0 (0.7 > 0.3).
  online_t = np.stack([LOG(0.8, 0.1, 0.1), LOG(0.1, 0.1, 0.8)])
  target_t = np.stack([LOG(0.1, 0.1, 0.8), LOG(0.2, 0.3, 0.5)])
  logits_online_t = np.stack([online_t, online_t])[None, :, None]
  logits_target_t = np.stack([target_t, target_t])[None, :, None]
  action = np.array([[0], [1]], np.int32)
  reward = np.array([0.5, -1.0], np.float32)
  discount = np.array([0.5, 0.9], np.float32)

  out = np.asarray(losses.c51_losses(jnp.asarray(logits_tm1), jnp.asarray(logits_online_t),
                                     jnp.asarray(logits_target_t), ATOMS, jnp.asarray(action),
                                     jnp.asarray(reward), jnp.asarray(discount), "mean"))
  assert out.shape == (1, 2, 1)
  # Double Q: bootstrap the target's bin-1 distribution p = (0.2, 0.3, 0.5).
  # Sample 0: support 0.5 + 0.5*z = (0, 0.5, 1): 0.2 -> atom 0; 0.3 split 0.15/0.15 onto atoms 0 and 1;
  #   0.5 -> atom 1. Projected onto (-1, 0, 1): (0, 0.35, 0.65).
  ce0 = -(0.35 * np.log(0.25) + 0.65 * np.log(0.5))
  # Sample 1: support -1 + 0.9*z = (-1.9, -1, -0.1): -1.9 clips to -1 (0.2), -1 (0.3), -0.1 -> 0.1*0.5 = 0.05 on
  #   -1 and 0.9*0.5 = 0.45 on 0. Projected: (0.55, 0.45, 0). Prediction of taken bin 1: (0.5, 0.25, 0.25).
  ce1 = -(0.55 * np.log(0.5) + 0.45 * np.log(0.25))
  np.testing.assert_allclose(out[0, :, 0], [ce0, ce1], rtol=1e-5)


def test_c51_bootstraps_from_the_critics_average_distribution():
  """2 critics: the target distribution is the mixture of the target critics' distributions."""
  logits_tm1 = np.stack([
      np.stack([LOG(0.25, 0.25, 0.5), LOG(1, 1, 1)])[None, None],  # critic 0 predicts (.25, .25, .5)
      np.stack([LOG(0.5, 0.25, 0.25), LOG(1, 1, 1)])[None, None],  # critic 1 predicts (.5, .25, .25)
  ])  # [2, 1, 1, 2, 3]
  online = np.stack([LOG(1, 1, 1), LOG(0.1, 0.1, 0.8)])[None, None]
  target = np.stack([
      np.stack([LOG(0.8, 0.1, 0.1), LOG(0.2, 0.3, 0.5)])[None, None],
      np.stack([LOG(0.8, 0.1, 0.1), LOG(0.4, 0.3, 0.3)])[None, None],
  ])
  out = losses.c51_losses(jnp.asarray(logits_tm1), jnp.asarray(np.stack([online, online])), jnp.asarray(target),
                          ATOMS, jnp.zeros((1, 1), jnp.int32), jnp.array([0.0]), jnp.array([1.0]), "mean")
  # Online selects bin 1 (E = 0.7 vs 0). Mixture of (0.2, 0.3, 0.5) and (0.4, 0.3, 0.3) = (0.3, 0.3, 0.4);
  # reward 0, discount 1: support unchanged, projection is the identity.
  expected = [-(0.3 * np.log(0.25) + 0.3 * np.log(0.25) + 0.4 * np.log(0.5)),
              -(0.3 * np.log(0.5) + 0.3 * np.log(0.25) + 0.4 * np.log(0.25))]
  np.testing.assert_allclose(np.asarray(out)[:, 0, 0], expected, rtol=1e-5)

  # Critics that disagree: critic 1's online net now prefers bin 0 (E = 0.7 vs 0), so critic 1 bootstraps the
  # mixture at bin 0, (0.8, 0.1, 0.1), while critic 0 keeps bin 1.
  online_1 = np.stack([LOG(0.1, 0.1, 0.8), LOG(1, 1, 1)])[None, None]
  out = losses.c51_losses(jnp.asarray(logits_tm1), jnp.asarray(np.stack([online, online_1])), jnp.asarray(target),
                          ATOMS, jnp.zeros((1, 1), jnp.int32), jnp.array([0.0]), jnp.array([1.0]), "mean")
  expected_1 = -(0.8 * np.log(0.5) + 0.1 * np.log(0.25) + 0.1 * np.log(0.25))
  np.testing.assert_allclose(np.asarray(out)[:, 0, 0], [expected[0], expected_1], rtol=1e-5)


def test_c51_decomposes_at_the_logit_level():
  """2 dims: predicted and target distributions are softmax(mean_j logits_j), not a mean of distributions."""
  shift = np.array([1.0, 0.0, -1.0], np.float32)
  bad = np.array([10.0, 0.0, 0.0], np.float32)  # all mass on -1: never the greedy bin
  # s_t, taken bins (0, 1); per-dim logits average to log(.25, .25, .5).
  dim0_tm1 = np.stack([LOG(0.25, 0.25, 0.5) + np.array([1.0, -1.0, 0.0]), bad])
  dim1_tm1 = np.stack([bad, LOG(0.25, 0.25, 0.5) - np.array([1.0, -1.0, 0.0])])
  logits_tm1 = np.stack([dim0_tm1, dim1_tm1])[None, None]  # [1, 1, 2, 2, 3]
  # s_{t+n}: greedy bins (0, 0) per dimension; their logits average to log(.2, .3, .5).
  dim0_t = np.stack([LOG(0.2, 0.3, 0.5) + shift, bad])
  dim1_t = np.stack([LOG(0.2, 0.3, 0.5) - shift, bad])
  logits_t = np.stack([dim0_t, dim1_t])[None, None]
  out = losses.c51_losses(jnp.asarray(logits_tm1), jnp.asarray(logits_t), jnp.asarray(logits_t), ATOMS,
                          jnp.array([[0, 1]], jnp.int32), jnp.array([0.5]), jnp.array([0.5]), "mean")
  assert out.shape == (1, 1, 1)
  # Target: softmax(mean) = (.2, .3, .5) shifted to (0, .5, 1) -> (0, .35, .65) (as in the first example);
  # prediction softmax(mean) = (.25, .25, .5).
  np.testing.assert_allclose(float(out[0, 0, 0]), -(0.35 * np.log(0.25) + 0.65 * np.log(0.5)), rtol=1e-5)

  # Without aggregation each dimension is its own categorical TD problem: shape [C, B, dims].
  assert losses.c51_losses(jnp.asarray(logits_tm1), jnp.asarray(logits_t), jnp.asarray(logits_t), ATOMS,
                           jnp.array([[0, 1]], jnp.int32), jnp.array([0.5]), jnp.array([0.5]),
                           "none").shape == (1, 1, 2)


# ---------------------------------------------------------------------------------------------------------------
# decqn_loss end to end with real networks.
# ---------------------------------------------------------------------------------------------------------------
def _random_batch(rng, batch_size, obs_shape, num_dims, out_bins, pixels=False, out_dims=None):
  out_dims = num_dims if out_dims is None else out_dims
  if pixels:
    obs = lambda: rng.integers(0, 256, (batch_size,) + obs_shape, dtype=np.uint8)
  else:
    obs = lambda: rng.normal(size=(batch_size,) + obs_shape).astype(np.float32)
  return losses.Batch(observation=obs(), action=rng.integers(0, out_bins, (batch_size, out_dims)).astype(np.int32),
                      reward=rng.normal(size=batch_size).astype(np.float32),
                      discount=np.where(rng.random(batch_size) < 0.2, 0.0, 0.99 ** 2).astype(np.float32),
                      next_observation=obs(), weights=rng.uniform(0.2, 1.0, batch_size).astype(np.float32))


@pytest.mark.parametrize("overrides", [
    {},
    {"head": "c51", "num_atoms": 11, "v_min": -5.0, "v_max": 5.0},
    {"aggregation": "none"},
    {"aggregation": "sum"},
    {"algorithm": "dqn"},
    {"obs": "pixels", "num_bins": 2, "conv_channels": 4, "bottleneck_size": 8},
])
def test_decqn_loss_end_to_end(overrides):
  config = dataclasses.replace(DecQNConfig(hidden_size=16), **overrides).validate(num_action_dims=3)
  pixels = config.obs == "pixels"
  obs_shape = (84, 84, 9) if pixels else (5,)
  networks = make_networks(config, obs_shape, num_dims=3)
  params = networks.init(jax.random.PRNGKey(0))
  target_params = networks.init(jax.random.PRNGKey(1))
  batch = _random_batch(np.random.default_rng(0), 6, obs_shape, 3, networks.layout.out_bins, pixels,
                        out_dims=networks.layout.out_dims)
  loss_fn = lambda p, tp: losses.decqn_loss(networks, config, p, tp, batch, jax.random.PRNGKey(2))
  (loss, (priorities, metrics)), (grads, target_grads) = jax.jit(
      jax.value_and_grad(loss_fn, argnums=(0, 1), has_aux=True))(params, target_params)
  assert np.isfinite(float(loss)) and float(loss) > 0
  assert priorities.shape == (6,)
  assert np.all(np.isfinite(np.asarray(priorities))) and np.all(np.asarray(priorities) >= 0)
  assert set(metrics) >= {"loss", "q_mean", "priority_mean"}
  assert ("cross_entropy_mean" if config.head == "c51" else "td_abs_mean") in metrics
  # Gradient reaches both critics (leading axis of the critic leaves) and, for pixels, the shared encoder.
  for c in range(config.num_critics):
    norm = sum(float(jnp.sum(jnp.square(g[c]))) for g in jax.tree_util.tree_leaves(grads["critics"]))
    assert norm > 0, f"no gradient reaches critic {c}"
  if pixels:
    assert sum(float(jnp.sum(jnp.square(g))) for g in jax.tree_util.tree_leaves(grads["encoder"])) > 0
  # The target parameters receive no gradient.
  assert all(float(jnp.abs(g).max()) == 0.0 for g in jax.tree_util.tree_leaves(target_grads))


def test_pixels_next_observation_goes_through_the_online_encoder():
  """The authors (and DrQ-v2) encode o_{t+n} with the ONLINE encoder, then apply the target critics: the target
  encoder's parameters never enter the loss, and the online encoder gets gradient only through o_t."""
  config = DecQNConfig(obs="pixels", num_bins=2, hidden_size=16, conv_channels=4, bottleneck_size=8).validate()
  obs_shape = (84, 84, 3)
  networks = make_networks(config, obs_shape, num_dims=2)
  params = networks.init(jax.random.PRNGKey(0))
  target_params = networks.init(jax.random.PRNGKey(1))
  other_encoder = dict(target_params, encoder=networks.init(jax.random.PRNGKey(5))["encoder"])
  batch = _random_batch(np.random.default_rng(3), 4, obs_shape, 2, 2, pixels=True)
  loss = lambda tp: float(losses.decqn_loss(networks, config, params, tp, batch, jax.random.PRNGKey(2))[0])
  assert loss(target_params) == loss(other_encoder)
  other_critics = dict(target_params, critics=networks.init(jax.random.PRNGKey(6))["critics"])
  assert loss(target_params) != loss(other_critics)


def test_pixel_critic_is_a_plain_mlp_and_state_critic_the_residual_torso():
  """Authors: pixels -> MLP([1024, 1024, out]) with ReLU, no LayerNorm; state -> one residual LayerNorm block."""
  pixel = make_networks(DecQNConfig(obs="pixels", num_bins=2, hidden_size=16, conv_channels=4, bottleneck_size=8),
                        (84, 84, 3), num_dims=2).init(jax.random.PRNGKey(0))
  state = make_networks(DecQNConfig(hidden_size=16), (5,), num_dims=2).init(jax.random.PRNGKey(0))
  assert not any("layer_norm" in name for name in pixel["critics"])
  assert sum(name.startswith("mlp/") or "/linear" in name for name in pixel["critics"]) == 2
  assert any("layer_norm" in name for name in state["critics"])
  # SAME padding, as Sonnet's Conv2D: 84 -> 42 after the stride-2 layer, 42 x 42 x channels into the bottleneck.
  assert pixel["encoder"]["linear"]["w"].shape == (42 * 42 * 4, 8)


def test_decqn_loss_importance_weights_scale_the_loss():
  config = DecQNConfig(hidden_size=16)
  networks = make_networks(config, (5,), num_dims=2)
  params = networks.init(jax.random.PRNGKey(0))
  batch = _random_batch(np.random.default_rng(1), 4, (5,), 2, 3)
  full = losses.decqn_loss(networks, config, params, params, batch._replace(weights=np.ones(4, np.float32)),
                           jax.random.PRNGKey(0))
  half = losses.decqn_loss(networks, config, params, params, batch._replace(weights=np.full(4, 0.5, np.float32)),
                           jax.random.PRNGKey(0))
  np.testing.assert_allclose(float(half[0]), 0.5 * float(full[0]), rtol=1e-5)
  np.testing.assert_allclose(half[1][0], full[1][0], rtol=1e-6)  # priorities do not depend on the weights


# ---------------------------------------------------------------------------------------------------------------
# Acme's NStepTransitionAdder through a real Reverb server, and the learner's extra gamma.
# ---------------------------------------------------------------------------------------------------------------
def _read_all_transitions(n_step, discount, env):
  """Runs one episode of `env` through DecQNBuilder's adder into a FIFO queue table; returns every item."""
  spec = specs.make_environment_spec(env)
  builder = DecQNBuilder(DecQNConfig(n_step=n_step, discount=discount))
  table = reverb.Table.queue(TABLE, max_size=1000, signature=adders_reverb.NStepTransitionAdder.signature(spec))
  server = reverb.Server([table], port=None)
  try:
    client = reverb.Client(f"localhost:{server.port}")
    adder = builder.make_adder(client)
    fakes.run_episodes(env, adder, num_episodes=1)
    adder.reset()
    del adder  # closes its trajectory writer (an open writer stream makes server.stop() wait ~5 s)
    size = fakes.table_size(client, TABLE)
    return fakes.stack_transitions(fakes.sample_items(client, TABLE, size))
  finally:
    server.stop()


def test_nstep_adder_semantics_pinned():
  g = 0.99
  rewards = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0]
  env = fakes.FakeEnvironment(episode_length=8, rewards=rewards, terminate=True)
  tr = _read_all_transitions(3, g, env)
  t0 = tr.observation[:, 0].astype(int)
  t1 = tr.next_observation[:, 0].astype(int)
  by_span = {(a, b): (r, d) for a, b, r, d in zip(t0, t1, tr.reward, tr.discount)}
  # Full 3-step transitions s_t -> s_{t+3} in the middle of the episode (env discounts all 1).
  for t in range(0, 5):
    r, d = by_span[(t, t + 3)]
    np.testing.assert_allclose(r, rewards[t] + g * rewards[t + 1] + g ** 2 * rewards[t + 2], rtol=1e-6)
    np.testing.assert_allclose(d, g ** 2, rtol=1e-6)  # gamma^(n-1): the learner applies the n-th gamma
  # Shorter transitions at the start of an episode: s0 -> s1 (discount 1 = gamma^0), s0 -> s2 (gamma^1).
  np.testing.assert_allclose(by_span[(0, 1)], (rewards[0], 1.0), rtol=1e-6)
  np.testing.assert_allclose(by_span[(0, 2)], (rewards[0] + g * rewards[1], g), rtol=1e-6)
  # At termination (env discount 0 on the last step) the discount is 0: no bootstrap from s_T.
  for t in (5, 6, 7):
    r, d = by_span[(t, 8)]
    assert d == 0.0
    np.testing.assert_allclose(r, sum(g ** k * rewards[t + k] for k in range(8 - t)), rtol=1e-6)
  assert np.all(tr.action.dtype == np.int32)


def test_effective_bootstrap_is_gamma_to_the_n():
  """decqn_loss on an adder-made 3-step transition bootstraps with gamma^3, not gamma^2 or gamma^4."""
  g = 0.99
  rewards = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]
  tr = _read_all_transitions(3, g, fakes.FakeEnvironment(episode_length=6, rewards=rewards, terminate=False))
  t0, t1 = tr.observation[:, 0], tr.next_observation[:, 0]
  index = int(np.flatnonzero((t0 == 1) & (t1 == 4))[0])
  config = DecQNConfig(num_bins=3, discount=g, num_critics=2)

  # A stand-in network whose every utility equals the observation's time stamp: Q(s_t, .) = t.
  def apply(params, obs):
    return jnp.broadcast_to(obs[None, :, :1, None], (2, obs.shape[0], 2, 3))

  networks = DecQNNetworks(init=lambda key: {}, apply=apply, encode=lambda params, obs: obs,
                           critics=apply, layout=ActionLayout(2, 3), atoms=None, pixels=False)
  batch = losses.Batch(observation=tr.observation[index:index + 1], action=tr.action[index:index + 1],
                       reward=tr.reward[index:index + 1], discount=tr.discount[index:index + 1],
                       next_observation=tr.next_observation[index:index + 1], weights=np.ones(1, np.float32))
  _, (priorities, _) = losses.decqn_loss(networks, config, {}, {}, batch, jax.random.PRNGKey(0))
  # |y - Q(s_1, a)| = |r1 + g r2 + g^2 r3 + g^3 * 4 - 1|
  expected = rewards[1] + g * rewards[2] + g ** 2 * rewards[3] + g ** 3 * 4.0 - 1.0
  np.testing.assert_allclose(float(priorities[0]), expected, rtol=1e-5)
