"""The SGD step's previous implementation, kept for `make bench` only (same algorithm, older computation).

Before issue 10 the loss ran the online network once on concat([o_t, o_{t+n}]): one wide forward pass, but XLA
then also computes the backward pass of the o_{t+n} half, which feeds only the next-action argmax. It also sent
o_{t+n} through the target encoder (pixels). Everything after the three network outputs is shared code.
"""
import jax.numpy as jnp

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.networks import random_shift


def previous_decqn_loss(networks, config, params, target_params, batch, key):
  o_tm1, o_t = batch.observation, batch.next_observation
  if networks.pixels:
    import jax  # pylint: disable=g-import-not-at-top
    key_tm1, key_t = jax.random.split(key)
    o_tm1, o_t = random_shift(key_tm1, o_tm1), random_shift(key_t, o_t)
  batch_size = o_tm1.shape[0]
  online = networks.apply(params, jnp.concatenate([o_tm1, o_t], axis=0))
  out_tm1, out_online_t = online[:, :batch_size], online[:, batch_size:]
  out_target_t = networks.apply(target_params, o_t)
  return losses.loss_from_outputs(networks, config, out_tm1, out_online_t, out_target_t, batch)
