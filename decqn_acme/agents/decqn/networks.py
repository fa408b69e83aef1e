"""Decoupled Q-networks: a shared torso with a `[dims, bins]` (or `[dims, bins, atoms]`) output, two critics.

The critics are one Haiku network vmapped over a stacked leading parameter axis, so two critics cost one
batched matmul per layer rather than two Python-level calls. Pixel observations go through one DrQ-v2 encoder
shared by both critics (trained by the critic loss).

As in the authors' code: state critics are Acme's LayerNormAndResidualMLP (one block) + elu + a linear output,
initialised with Acme's `uniform_initializer` (variance scaling 0.333, fan_out, uniform); pixel critics are a
plain ReLU MLP [hidden, hidden] + output on the encoder's bottleneck (Sonnet's default initialiser, which is
Haiku's); the encoder's convolutions pad SAME (Sonnet's default).
"""
import dataclasses
from typing import Any, Callable, Optional, Tuple

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from decqn_acme.agents.decqn.config import DecQNConfig

Params = Any  # {'encoder': ..., 'critics': ...} with a leading [num_critics] axis on the critics' leaves


@dataclasses.dataclass(frozen=True)
class ActionLayout:
  """How the environment's `[dims]` bin indices map to the network's `[out_dims, out_bins]` output.

  DecQN: out_dims = dims, out_bins = bins. The joint-action DQN baseline enumerates every combination:
  out_dims = 1, out_bins = bins ** dims, with a mixed-radix code (dimension 0 most significant).
  """
  num_dims: int
  num_bins: int
  joint: bool = False

  @property
  def out_dims(self) -> int:
    return 1 if self.joint else self.num_dims

  @property
  def out_bins(self) -> int:
    return self.num_bins ** self.num_dims if self.joint else self.num_bins

  def encode(self, actions: jnp.ndarray) -> jnp.ndarray:
    """[..., dims] env bins -> [..., out_dims] network indices."""
    if not self.joint:
      return actions
    radix = self.num_bins ** jnp.arange(self.num_dims - 1, -1, -1)
    return jnp.sum(actions * radix, axis=-1, keepdims=True)

  def decode(self, indices: jnp.ndarray) -> jnp.ndarray:
    """[..., out_dims] network indices -> [..., dims] env bins."""
    if not self.joint:
      return indices
    radix = self.num_bins ** jnp.arange(self.num_dims - 1, -1, -1)
    return (indices // radix) % self.num_bins


@dataclasses.dataclass(frozen=True)
class DecQNNetworks:
  """Pure functions of parameters; no state, no launch knowledge."""
  init: Callable[[jax.Array], Params]
  apply: Callable[[Params, jnp.ndarray], jnp.ndarray]  # obs [B, ...] -> [critics, B, out_dims, out_bins(, atoms)]
  encode: Callable[[Params, jnp.ndarray], jnp.ndarray]  # obs [B, ...] -> features [B, F] (params["encoder"])
  critics: Callable[[Params, jnp.ndarray], jnp.ndarray]  # features -> outputs (params["critics"])
  layout: ActionLayout
  atoms: Optional[jnp.ndarray]  # [num_atoms] support of the C51 head; None for the scalar head
  pixels: bool


# Acme's `uniform_initializer` (acme.tf.networks), which the authors' critics and bottleneck use.
UNIFORM_INIT = hk.initializers.VarianceScaling(0.333, "fan_out", "uniform")


class Linear(hk.Linear):
  """hk.Linear whose matmul may run in bfloat16 (fp32 weights and fp32 accumulation/output either way).

  `--matmul_dtype=bfloat16` casts the layer's input and weight to bfloat16 for the dot only
  (preferred_element_type=float32): the master weights, the bias, LayerNorm and the loss stay fp32.
  """

  def __init__(self, output_size: int, matmul_dtype: str = "float32", **kwargs):
    super().__init__(output_size, **kwargs)
    self._matmul_dtype = getattr(jnp, matmul_dtype)  # one of config.MATMUL_DTYPES: jnp.float32 | jnp.bfloat16

  def __call__(self, inputs: jnp.ndarray, *, precision=None) -> jnp.ndarray:
    if self._matmul_dtype == jnp.float32:
      return super().__call__(inputs, precision=precision)
    input_size = inputs.shape[-1]
    w_init = self.w_init or hk.initializers.TruncatedNormal(1.0 / np.sqrt(input_size))  # hk.Linear's default
    w = hk.get_parameter("w", [input_size, self.output_size], jnp.float32, init=w_init)
    out = jnp.dot(inputs.astype(self._matmul_dtype), w.astype(self._matmul_dtype),
                  preferred_element_type=jnp.float32)
    if self.with_bias:
      out = out + hk.get_parameter("b", [self.output_size], jnp.float32, init=self.b_init)
    return out


class MLP(hk.Module):
  """hk.nets.MLP (same parameter names) built from the Linear above."""

  def __init__(self, sizes, matmul_dtype: str, w_init=None, activate_final: bool = False, name: str = "mlp"):
    super().__init__(name=name)
    self._layers = [Linear(size, matmul_dtype, w_init=w_init, name=f"linear_{i}") for i, size in enumerate(sizes)]
    self._activate_final = activate_final

  def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
    for i, layer in enumerate(self._layers):
      x = layer(x)
      if i < len(self._layers) - 1 or self._activate_final:
        x = jax.nn.relu(x)
    return x


def residual_torso(x: jnp.ndarray, hidden_size: int, matmul_dtype: str = "float32") -> jnp.ndarray:
  """Linear -> LayerNorm(x + MLP[hidden, relu, hidden](x)) -> elu (one residual block, as in the paper)."""
  x = Linear(hidden_size, matmul_dtype, w_init=UNIFORM_INIT, name="linear")(x)
  y = MLP([hidden_size, hidden_size], matmul_dtype, w_init=UNIFORM_INIT)(x)
  x = hk.LayerNorm(axis=-1, create_scale=True, create_offset=True)(x + y)
  return jax.nn.elu(x)


def plain_torso(x: jnp.ndarray, hidden_size: int, matmul_dtype: str = "float32") -> jnp.ndarray:
  """ReLU MLP [hidden, hidden] (the paper's 'two fully-connected layers' after the pixel encoder)."""
  return MLP([hidden_size, hidden_size], matmul_dtype, activate_final=True)(x)


def drq_encoder(pixels: jnp.ndarray, channels: int, bottleneck_size: int, matmul_dtype: str = "float32") -> jnp.ndarray:
  """DrQ-v2 conv stack (first stride 2) -> Linear + LayerNorm + tanh bottleneck. pixels: uint8 [B, H, W, C].

  SAME padding as the authors' Sonnet encoder (DrQ-v2's PyTorch original pads nothing): 84 -> 42 x 42 x 32.
  """
  x = pixels.astype(jnp.float32) / 255.0 - 0.5
  x = jax.nn.relu(hk.Conv2D(channels, 3, stride=2, padding="SAME")(x))
  for _ in range(3):
    x = jax.nn.relu(hk.Conv2D(channels, 3, stride=1, padding="SAME")(x))
  x = hk.Flatten()(x)
  x = Linear(bottleneck_size, matmul_dtype, w_init=UNIFORM_INIT, name="linear")(x)
  x = hk.LayerNorm(axis=-1, create_scale=True, create_offset=True)(x)
  return jnp.tanh(x)


def make_networks(config: DecQNConfig, observation_shape: Tuple[int, ...], num_dims: int) -> DecQNNetworks:
  layout = ActionLayout(num_dims=num_dims, num_bins=config.num_bins, joint=config.algorithm == "dqn")
  num_atoms = config.num_atoms if config.head == "c51" else 1
  pixels = config.obs == "pixels"
  out_shape = (layout.out_dims, layout.out_bins) + ((num_atoms,) if config.head == "c51" else ())

  def critic_fn(features: jnp.ndarray) -> jnp.ndarray:
    if pixels:
      x = plain_torso(features, config.hidden_size, config.matmul_dtype)
      out = Linear(int(np.prod(out_shape)), config.matmul_dtype, name="utilities")(x)
    else:
      x = residual_torso(features, config.hidden_size, config.matmul_dtype)
      out = Linear(int(np.prod(out_shape)), config.matmul_dtype, w_init=UNIFORM_INIT, name="utilities")(x)
    return out.reshape(features.shape[:-1] + out_shape)

  def encoder_fn(obs: jnp.ndarray) -> jnp.ndarray:
    if pixels:
      return drq_encoder(obs, config.conv_channels, config.bottleneck_size, config.matmul_dtype)
    return obs.reshape(obs.shape[:-len(observation_shape)] + (-1,)).astype(jnp.float32)

  encoder = hk.without_apply_rng(hk.transform(encoder_fn))
  critic = hk.without_apply_rng(hk.transform(critic_fn))
  dummy_obs = jnp.zeros((1,) + tuple(observation_shape), jnp.uint8 if pixels else jnp.float32)

  def init(key: jax.Array) -> Params:
    enc_key, critic_key = jax.random.split(key)
    encoder_params = encoder.init(enc_key, dummy_obs)
    features = encoder.apply(encoder_params, dummy_obs)
    critic_keys = jax.random.split(critic_key, config.num_critics)
    critic_params = jax.vmap(critic.init, in_axes=(0, None))(critic_keys, features)
    return {"encoder": encoder_params, "critics": critic_params}

  def encode(params: Params, obs: jnp.ndarray) -> jnp.ndarray:
    return encoder.apply(params["encoder"], obs)

  def critics(params: Params, features: jnp.ndarray) -> jnp.ndarray:
    return jax.vmap(critic.apply, in_axes=(0, None))(params["critics"], features)

  def apply(params: Params, obs: jnp.ndarray) -> jnp.ndarray:
    return critics(params, encode(params, obs))

  atoms = jnp.linspace(config.v_min, config.v_max, config.num_atoms) if config.head == "c51" else None
  return DecQNNetworks(init=init, apply=apply, encode=encode, critics=critics, layout=layout, atoms=atoms,
                       pixels=pixels)


def q_values(networks: DecQNNetworks, outputs: jnp.ndarray) -> jnp.ndarray:
  """Network outputs -> per-utility Q values [critics, B, out_dims, out_bins] (C51: expectation over atoms)."""
  if networks.atoms is None:
    return outputs
  return jnp.sum(jax.nn.softmax(outputs, axis=-1) * networks.atoms, axis=-1)


def greedy_action(networks: DecQNNetworks, params: Params, obs: jnp.ndarray) -> jnp.ndarray:
  """Per-dimension argmax of the max over critics ([B, ...] obs -> [B, dims] env bins)."""
  q = q_values(networks, networks.apply(params, obs)).max(axis=0)
  return networks.layout.decode(jnp.argmax(q, axis=-1))


def random_shift(key: jax.Array, images: jnp.ndarray, pad: int = 4) -> jnp.ndarray:
  """DrQ random-shift augmentation: replicate-pad by `pad` and crop back at a random offset per image."""
  batch, height, width = images.shape[:3]
  padded = jnp.pad(images, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
  offsets = jax.random.randint(key, (batch, 2), 0, 2 * pad + 1)

  def crop(image, offset):
    return jax.lax.dynamic_slice(image, (offset[0], offset[1], 0), (height, width, image.shape[-1]))

  return jax.vmap(crop)(padded, offsets)

