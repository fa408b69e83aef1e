"""The DecQN loss, read top to bottom: pure functions of parameters and a batch.

DQN with three changes:
  1. each action dimension j picks one of `bins` discrete values independently (bang-off-bang for 3 bins);
  2. the network outputs one utility Q_j(s, a_j) per dimension and bin: shape [dims, bins];
  3. Q(s, a) = mean_j Q_j(s, a_j), so argmax_a Q(s, a) = (argmax_{a_j} Q_j(s, a_j))_j, one argmax per dimension.

With two critics i = 1, 2 (as in the authors' code), critic i's n-step double-Q target is
    y_i = R_{t:t+n} + gamma * D_{t:t+n} * mean_j Qbar^-_j(s_{t+n}, argmax_b Q_{i,j}(s_{t+n}, b))
(critic i's OWN online utilities select per dimension, the AVERAGE Qbar^- of the target critics evaluates), and
the loss is the importance-weighted Huber loss of y_i - mean_j Q_{i,j}(s_t, a_t^j), summed over the critics;
priorities are the mean of the critics' |TD|. `R` and `D` come from Acme's NStepTransitionAdder:
D = gamma^(n-1) * prod(env discounts), so the bootstrap multiplies by gamma once more here.

Variants: `aggregation` "sum" (HGQN) or "none" (BDQ-style per-dimension targets and losses); `double_q=False`
is the paper's ablation as the authors ran it, ONE critic (the same formula with i = 1; the config gives it one
critic); `optimistic` only lets values increase (the loss sees max(td, 0), priorities the unclipped |td|); the
C51 head decomposes at the logit level (l = mean_j l_j) and uses rlax's categorical projection and cross-entropy.
"""
from typing import Dict, NamedTuple, Tuple

import jax
import jax.numpy as jnp
import rlax

from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import DecQNNetworks, Params, q_values, random_shift


class Batch(NamedTuple):
  """One SGD batch of n-step transitions. `action` holds network indices [B, out_dims] (see ActionLayout)."""
  observation: jnp.ndarray
  action: jnp.ndarray
  reward: jnp.ndarray  # [B] n-step discounted return R_{t:t+n}
  discount: jnp.ndarray  # [B] D_{t:t+n} (without the bootstrap's last gamma)
  next_observation: jnp.ndarray
  weights: jnp.ndarray  # [B] importance-sampling weights (ones for uniform replay)


def aggregate(x: jnp.ndarray, aggregation: str, axis: int = -1) -> jnp.ndarray:
  """Combine per-dimension utilities into Q(s, a): mean (DecQN), sum (HGQN) or keep them apart (BDQ)."""
  if aggregation == "mean":
    return x.mean(axis=axis, keepdims=True)
  if aggregation == "sum":
    return x.sum(axis=axis, keepdims=True)
  return x


def take_bins(values: jnp.ndarray, bins: jnp.ndarray) -> jnp.ndarray:
  """values [..., dims, bins, *rest], bins [..., dims] -> [..., dims, *rest]: the chosen bin per dimension."""
  extra = values.ndim - bins.ndim - 1
  index = bins.reshape(bins.shape + (1,) * (extra + 1))
  return jnp.take_along_axis(values, index, axis=bins.ndim).squeeze(bins.ndim)


def next_bins_per_critic(q_online_t: jnp.ndarray) -> jnp.ndarray:
  """[critics, B, dims, bins] -> [critics, B, dims]: each critic's own per-dimension online argmax at s_{t+n}."""
  return jnp.argmax(q_online_t, axis=-1)


def scalar_td_errors(q_tm1: jnp.ndarray, q_online_t: jnp.ndarray, q_target_t: jnp.ndarray, action: jnp.ndarray,
                     reward: jnp.ndarray, bootstrap_discount: jnp.ndarray, aggregation: str) -> jnp.ndarray:
  """TD errors [critics, B, 1] (or [critics, B, dims] without aggregation). q_*: [critics, B, dims, bins]."""
  q_taken = take_bins(q_tm1, jnp.broadcast_to(action, q_tm1.shape[:-1]))  # [C, B, D]
  next_bins = next_bins_per_critic(q_online_t)  # [C, B, D]
  v_t = take_bins(jnp.broadcast_to(q_target_t.mean(axis=0), q_online_t.shape), next_bins)  # [C, B, D]
  target = reward[None, :, None] + bootstrap_discount[None, :, None] * aggregate(v_t, aggregation)
  return jax.lax.stop_gradient(target) - aggregate(q_taken, aggregation)


def scalar_loss(td: jnp.ndarray, weights: jnp.ndarray, huber_delta: float,
                optimistic: bool) -> Tuple[jnp.ndarray, jnp.ndarray]:
  """td [C, B, D'] -> (loss summed over critics, priorities [B] = mean |td| over critics and dims)."""
  priorities = jnp.abs(td).mean(axis=(0, 2))
  if optimistic:
    td = jnp.maximum(td, 0.0)  # only-increase updates: never learn from targets below the estimate
  per_sample = rlax.huber_loss(td, huber_delta).mean(axis=-1)  # [C, B]
  return (per_sample * weights[None]).mean(axis=1).sum(), priorities


def c51_losses(logits_tm1: jnp.ndarray, logits_online_t: jnp.ndarray, logits_target_t: jnp.ndarray,
               atoms: jnp.ndarray, action: jnp.ndarray, reward: jnp.ndarray, bootstrap_discount: jnp.ndarray,
               aggregation: str) -> jnp.ndarray:
  """Cross-entropy per critic and sample [C, B, D'] of the decoupled C51 head. logits_*: [C, B, D, bins, atoms].

  Critic i selects with its own online expected utilities (as the scalar head does) and bootstraps from the
  target critics' average distribution at those bins.
  """
  taken = aggregate(take_bins(logits_tm1, jnp.broadcast_to(action, logits_tm1.shape[:-2])), aggregation, axis=-2)
  expect = lambda logits: jnp.sum(jax.nn.softmax(logits, axis=-1) * atoms, axis=-1)
  next_bins = next_bins_per_critic(expect(logits_online_t))  # [C, B, D]

  def bootstrap(bins_i):  # [B, D] -> the log of the target critics' mixture at critic i's bins: [B, D', A]
    # Decompose at the logit level per target critic, then average the critics' distributions (the log of a
    # mixture is a valid logit vector).
    logits = aggregate(take_bins(logits_target_t, jnp.broadcast_to(bins_i, logits_target_t.shape[:1] + bins_i.shape)),
                       aggregation, axis=-2)  # [C', B, D', A]
    return jnp.log(jax.nn.softmax(logits, axis=-1).mean(axis=0) + 1e-12)

  next_logits = jax.vmap(bootstrap)(next_bins)  # [C, B, D', A]

  def one(logits_tm1_i, reward_i, discount_i, logits_t_i):
    return rlax.categorical_td_learning(atoms, logits_tm1_i, reward_i, discount_i, atoms, logits_t_i)

  over_dims = jax.vmap(one, in_axes=(0, None, None, 0))
  over_batch = jax.vmap(over_dims, in_axes=(0, 0, 0, 0))
  over_critics = jax.vmap(over_batch, in_axes=(0, None, None, 0))
  return over_critics(taken, reward, bootstrap_discount, jax.lax.stop_gradient(next_logits))


def decqn_loss(networks: DecQNNetworks, config: DecQNConfig, params: Params, target_params: Params,
               batch: Batch, key: jax.Array) -> Tuple[jnp.ndarray, Tuple[jnp.ndarray, Dict[str, jnp.ndarray]]]:
  """Returns (loss, (priorities [B], metrics)) for one batch."""
  o_tm1, o_t = batch.observation, batch.next_observation
  if networks.pixels:  # independent random shifts of o_t and o_{t+n}
    key_tm1, key_t = jax.random.split(key)
    o_tm1, o_t = random_shift(key_tm1, o_tm1), random_shift(key_t, o_t)
  out_tm1 = networks.apply(params, o_tm1)
  # s_{t+n} only selects and evaluates: one forward pass with no backward. It goes through the ONLINE encoder (as
  # in the authors' code and DrQ-v2), then the online critics (selection) and the target critics (evaluation).
  frozen = jax.lax.stop_gradient(params)
  features_t = networks.encode(frozen, o_t)
  out_online_t = networks.critics(frozen, features_t)
  out_target_t = networks.critics(target_params, features_t)
  return loss_from_outputs(networks, config, out_tm1, out_online_t, out_target_t, batch)


def loss_from_outputs(networks: DecQNNetworks, config: DecQNConfig, out_tm1: jnp.ndarray, out_online_t: jnp.ndarray,
                      out_target_t: jnp.ndarray, batch: Batch):
  """The loss, priorities and metrics given the three network outputs [critics, B, dims, bins(, atoms)]."""
  bootstrap_discount = config.discount * batch.discount
  if networks.atoms is None:
    td = scalar_td_errors(out_tm1, out_online_t, out_target_t, batch.action, batch.reward, bootstrap_discount,
                          config.aggregation)
    loss, priorities = scalar_loss(td, batch.weights, config.huber_delta, config.optimistic)
  else:
    cross_entropy = c51_losses(out_tm1, out_online_t, out_target_t, networks.atoms, batch.action, batch.reward,
                               bootstrap_discount, config.aggregation)
    loss = (cross_entropy.mean(axis=-1) * batch.weights[None]).mean(axis=1).sum()
    priorities = cross_entropy.mean(axis=(0, 2))
  q_tm1 = q_values(networks, out_tm1)
  metrics = {
      "loss": loss,
      "q_mean": q_tm1.mean(),
      "q_max": q_tm1.max(),
      "priority_mean": priorities.mean(),
      "priority_max": priorities.max(),
  }
  if networks.atoms is None:
    metrics["td_abs_mean"] = jnp.abs(td).mean()
  else:  # the C51 head has no TD error: its priorities and loss are cross-entropies
    metrics["cross_entropy_mean"] = cross_entropy.mean()
  return loss, (priorities, metrics)
