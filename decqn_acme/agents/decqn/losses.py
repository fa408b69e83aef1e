"""The DecQN loss, read top to bottom: pure functions of parameters and a batch.

DQN with three changes:
  1. each action dimension j picks one of `bins` discrete values independently (bang-off-bang for 3 bins);
  2. the network outputs one utility Q_j(s, a_j) per dimension and bin: shape [dims, bins];
  3. Q(s, a) = mean_j Q_j(s, a_j), so argmax_a Q(s, a) = (argmax_{a_j} Q_j(s, a_j))_j, one argmax per dimension.

The n-step double-Q target (online critics select, target critics evaluate; two critics, bootstrap from their
average) is then
    y = R_{t:t+n} + gamma * D_{t:t+n} * mean_j Qbar^-_j(s_{t+n}, argmax_b Qbar_j(s_{t+n}, b))
and the loss is the importance-weighted Huber loss of y - mean_j Q_j(s_t, a_t^j), summed over the critics.
`R` and `D` come from Acme's NStepTransitionAdder: D = gamma^(n-1) * prod(env discounts), so the bootstrap
multiplies by gamma once more here.

Variants: `aggregation` "sum" (HGQN) or "none" (BDQ-style per-dimension targets and losses); `double_q=False`
selects with the target critics; `optimistic` only lets values increase; the C51 head decomposes at the logit
level (l = mean_j l_j) and uses rlax's categorical projection and cross-entropy.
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


def decoupled_argmax(q_online_t: jnp.ndarray, q_target_t: jnp.ndarray, double_q: bool) -> jnp.ndarray:
  """[critics, B, dims, bins] -> [B, dims] next-state bins: per-dimension argmax of the critics' average."""
  selector = q_online_t if double_q else q_target_t
  return jnp.argmax(selector.mean(axis=0), axis=-1)


def scalar_td_errors(q_tm1: jnp.ndarray, q_online_t: jnp.ndarray, q_target_t: jnp.ndarray, action: jnp.ndarray,
                     reward: jnp.ndarray, bootstrap_discount: jnp.ndarray, aggregation: str,
                     double_q: bool) -> jnp.ndarray:
  """TD errors [critics, B, 1] (or [critics, B, dims] without aggregation). q_*: [critics, B, dims, bins]."""
  q_taken = take_bins(q_tm1, jnp.broadcast_to(action, q_tm1.shape[:-1]))  # [C, B, D]
  next_bins = decoupled_argmax(q_online_t, q_target_t, double_q)  # [B, D]
  v_t = take_bins(q_target_t.mean(axis=0), next_bins)  # [B, D]: bootstrap from the critics' average
  target = reward[:, None] + bootstrap_discount[:, None] * aggregate(v_t, aggregation)
  return jax.lax.stop_gradient(target)[None] - aggregate(q_taken, aggregation)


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
               aggregation: str, double_q: bool) -> jnp.ndarray:
  """Cross-entropy per critic and sample [C, B, D'] of the decoupled C51 head. logits_*: [C, B, D, bins, atoms]."""
  taken = aggregate(take_bins(logits_tm1, jnp.broadcast_to(action, logits_tm1.shape[:-2])), aggregation, axis=-2)
  expect = lambda logits: jnp.sum(jax.nn.softmax(logits, axis=-1) * atoms, axis=-1)
  next_bins = decoupled_argmax(expect(logits_online_t), expect(logits_target_t), double_q)  # [B, D]
  next_logits = aggregate(take_bins(logits_target_t, jnp.broadcast_to(next_bins, logits_target_t.shape[:-2])),
                          aggregation, axis=-2)  # [C, B, D', A]
  # Bootstrap from the critics' average distribution: the log of a mixture is a valid logit vector.
  mixture_logits = jnp.log(jax.nn.softmax(next_logits, axis=-1).mean(axis=0) + 1e-12)  # [B, D', A]

  def one(logits_tm1_i, reward_i, discount_i, logits_t_i):
    return rlax.categorical_td_learning(atoms, logits_tm1_i, reward_i, discount_i, atoms, logits_t_i)

  over_dims = jax.vmap(one, in_axes=(0, None, None, 0))
  over_batch = jax.vmap(over_dims, in_axes=(0, 0, 0, 0))
  over_critics = jax.vmap(over_batch, in_axes=(0, None, None, None))
  return over_critics(taken, reward, bootstrap_discount, jax.lax.stop_gradient(mixture_logits))


def decqn_loss(networks: DecQNNetworks, config: DecQNConfig, params: Params, target_params: Params,
               batch: Batch, key: jax.Array) -> Tuple[jnp.ndarray, Tuple[jnp.ndarray, Dict[str, jnp.ndarray]]]:
  """Returns (loss, (priorities [B], metrics)) for one batch."""
  o_tm1, o_t = batch.observation, batch.next_observation
  if networks.pixels:  # independent random shifts of o_t and o_{t+n}
    key_tm1, key_t = jax.random.split(key)
    o_tm1, o_t = random_shift(key_tm1, o_tm1), random_shift(key_t, o_t)
  batch_size = o_tm1.shape[0]
  online = networks.apply(params, jnp.concatenate([o_tm1, o_t], axis=0))  # one pass for both time steps
  out_tm1, out_online_t = online[:, :batch_size], online[:, batch_size:]
  out_target_t = networks.apply(target_params, o_t)
  bootstrap_discount = config.discount * batch.discount

  if networks.atoms is None:
    td = scalar_td_errors(out_tm1, out_online_t, out_target_t, batch.action, batch.reward, bootstrap_discount,
                          config.aggregation, config.double_q)
    loss, priorities = scalar_loss(td, batch.weights, config.huber_delta, config.optimistic)
  else:
    cross_entropy = c51_losses(out_tm1, out_online_t, out_target_t, networks.atoms, batch.action, batch.reward,
                               bootstrap_discount, config.aggregation, config.double_q)
    loss = (cross_entropy.mean(axis=-1) * batch.weights[None]).mean(axis=1).sum()
    priorities = cross_entropy.mean(axis=(0, 2))
    td = cross_entropy
  q_tm1 = q_values(networks, out_tm1)
  metrics = {
      "loss": loss,
      "q_mean": q_tm1.mean(),
      "q_max": q_tm1.max(),
      "td_abs_mean": jnp.abs(td).mean(),
      "priority_mean": priorities.mean(),
      "priority_max": priorities.max(),
  }
  return loss, (priorities, metrics)
