"""Decoupled Q-networks: output shapes, two distinct critics, decoupled argmax, joint layout, pixels, random shift."""
import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from decqn_acme.agents.decqn import losses
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import ActionLayout, greedy_action, make_networks, q_values, random_shift

TINY = DecQNConfig(hidden_size=16)


@pytest.mark.parametrize("num_dims,num_bins", [(1, 2), (3, 3), (6, 5)])
def test_scalar_output_shape(num_dims, num_bins):
  config = dataclasses.replace(TINY, num_bins=num_bins)
  networks = make_networks(config, (7,), num_dims)
  params = networks.init(jax.random.PRNGKey(0))
  out = networks.apply(params, jnp.zeros((4, 7)))
  assert out.shape == (2, 4, num_dims, num_bins)
  assert networks.atoms is None and not networks.pixels
  # Only the output layer is per-utility: its size is hidden x (dims * bins).
  assert params["critics"]["utilities"]["w"].shape == (2, 16, num_dims * num_bins)


@pytest.mark.parametrize("num_dims,num_bins,num_atoms", [(1, 2, 3), (4, 3, 11)])
def test_c51_output_shape_and_support(num_dims, num_bins, num_atoms):
  config = dataclasses.replace(TINY, num_bins=num_bins, head="c51", num_atoms=num_atoms, v_min=-2.0, v_max=2.0)
  networks = make_networks(config, (7,), num_dims)
  params = networks.init(jax.random.PRNGKey(0))
  out = networks.apply(params, jnp.ones((5, 7)))
  assert out.shape == (2, 5, num_dims, num_bins, num_atoms)
  np.testing.assert_allclose(networks.atoms, np.linspace(-2.0, 2.0, num_atoms), rtol=1e-6)
  q = q_values(networks, out)
  assert q.shape == (2, 5, num_dims, num_bins)
  assert np.all(np.asarray(q) >= -2.0 - 1e-5) and np.all(np.asarray(q) <= 2.0 + 1e-5)


def test_num_critics_is_configurable():
  networks = make_networks(dataclasses.replace(TINY, num_critics=3), (7,), 2)
  assert networks.apply(networks.init(jax.random.PRNGKey(0)), jnp.zeros((1, 7))).shape == (3, 1, 2, 3)


def test_two_critics_have_different_params_and_outputs():
  networks = make_networks(TINY, (7,), 3)
  params = networks.init(jax.random.PRNGKey(0))
  leaves = jax.tree_util.tree_leaves(params["critics"])
  assert leaves and all(leaf.shape[0] == 2 for leaf in leaves)
  # Every randomly initialised weight matrix differs between the critics (biases and LayerNorm start equal).
  weights = [module["w"] for module in params["critics"].values() if "w" in module]
  assert len(weights) == 4  # input linear, two MLP layers, utilities
  for w in weights:
    assert not np.allclose(w[0], w[1])
  out = networks.apply(params, jax.random.normal(jax.random.PRNGKey(1), (4, 7)))
  assert not np.allclose(out[0], out[1])
  # Same key -> same params; different key -> different params.
  again = networks.init(jax.random.PRNGKey(0))
  other = networks.init(jax.random.PRNGKey(1))
  assert all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(again)))
  assert not np.allclose(params["critics"]["utilities"]["w"], other["critics"]["utilities"]["w"])


@pytest.mark.parametrize("num_dims,num_bins", [(2, 3), (3, 3), (4, 2)])
def test_decoupled_argmax_equals_joint_argmax_of_mean(num_dims, num_bins):
  config = dataclasses.replace(TINY, num_bins=num_bins)
  networks = make_networks(config, (6,), num_dims)
  params = networks.init(jax.random.PRNGKey(3))
  obs = jax.random.normal(jax.random.PRNGKey(4), (8, 6))
  q = np.asarray(networks.apply(params, obs))  # [C, B, dims, bins]
  decoupled = np.asarray(losses.next_bins_per_critic(jnp.asarray(q)))  # [C, B, dims]
  greedy = np.asarray(greedy_action(networks, params, obs))  # argmax of the max over critics
  joint_actions = list(itertools.product(range(num_bins), repeat=num_dims))
  dims = np.arange(num_dims)
  for b in range(obs.shape[0]):
    for c in range(q.shape[0]):  # each critic's per-dimension argmax is its joint argmax of the mean
      joint_values = [q[c, b][dims, list(a)].mean() for a in joint_actions]
      assert tuple(decoupled[c, b]) == joint_actions[int(np.argmax(joint_values))]
    max_q = q.max(axis=0)[b]
    joint_values = [max_q[dims, list(a)].mean() for a in joint_actions]
    assert tuple(greedy[b]) == joint_actions[int(np.argmax(joint_values))]


@pytest.mark.parametrize("num_dims,num_bins", [(1, 3), (2, 3), (3, 2), (3, 4)])
def test_joint_action_layout_round_trip(num_dims, num_bins):
  layout = ActionLayout(num_dims=num_dims, num_bins=num_bins, joint=True)
  assert layout.out_dims == 1 and layout.out_bins == num_bins ** num_dims
  actions = jnp.array(list(itertools.product(range(num_bins), repeat=num_dims)), jnp.int32)
  codes = layout.encode(actions)
  assert codes.shape == (num_bins ** num_dims, 1)
  # Mixed radix, dimension 0 most significant: itertools.product enumerates exactly in code order.
  np.testing.assert_array_equal(np.asarray(codes)[:, 0], np.arange(num_bins ** num_dims))
  np.testing.assert_array_equal(layout.decode(codes), actions)


def test_joint_layout_example_and_decoupled_layout_is_identity():
  layout = ActionLayout(num_dims=3, num_bins=3, joint=True)
  np.testing.assert_array_equal(layout.encode(jnp.array([[1, 0, 2]])), [[1 * 9 + 0 * 3 + 2]])
  np.testing.assert_array_equal(layout.decode(jnp.array([[11]])), [[1, 0, 2]])
  decoupled = ActionLayout(num_dims=3, num_bins=3)
  assert decoupled.out_dims == 3 and decoupled.out_bins == 3
  a = jnp.array([[2, 1, 0]])
  np.testing.assert_array_equal(decoupled.encode(a), a)
  np.testing.assert_array_equal(decoupled.decode(a), a)


def test_dqn_network_enumerates_joint_actions_and_greedy_decodes():
  config = dataclasses.replace(TINY, algorithm="dqn")
  networks = make_networks(config, (5,), 3)
  params = networks.init(jax.random.PRNGKey(0))
  obs = jax.random.normal(jax.random.PRNGKey(1), (4, 5))
  out = networks.apply(params, obs)
  assert out.shape == (2, 4, 1, 27)
  greedy = np.asarray(greedy_action(networks, params, obs))
  assert greedy.shape == (4, 3) and greedy.min() >= 0 and greedy.max() <= 2
  best = np.asarray(out).max(axis=0)[:, 0].argmax(axis=-1)  # joint code
  np.testing.assert_array_equal(greedy, np.stack([best // 9, (best // 3) % 3, best % 3], axis=-1))


def test_pixel_network_output_shape_and_shared_encoder():
  config = dataclasses.replace(TINY, obs="pixels", num_bins=2, conv_channels=4, bottleneck_size=8)
  networks = make_networks(config, (84, 84, 9), 6)
  assert networks.pixels
  params = networks.init(jax.random.PRNGKey(0))
  obs = jax.random.randint(jax.random.PRNGKey(1), (3, 84, 84, 9), 0, 256).astype(jnp.uint8)
  out = jax.jit(networks.apply)(params, obs)
  assert out.shape == (2, 3, 6, 2)
  assert np.all(np.isfinite(np.asarray(out)))
  # One encoder shared by both critics: no critic axis on its leaves; critics take the 8-d bottleneck.
  conv_w = [leaf for leaf in jax.tree_util.tree_leaves(params["encoder"]) if leaf.ndim == 4]
  assert len(conv_w) == 4 and conv_w[0].shape == (3, 3, 9, 4)
  first = [leaf for leaf in jax.tree_util.tree_leaves(params["critics"]) if leaf.ndim == 3 and leaf.shape[1] == 8]
  assert len(first) == 1 and first[0].shape == (2, 8, 16)


def _index_images(batch, height, width):
  """uint8 images whose channel 0 holds the row index and channel 1 the column index."""
  rows = np.broadcast_to(np.arange(height)[:, None], (height, width))
  cols = np.broadcast_to(np.arange(width)[None, :], (height, width))
  image = np.stack([rows, cols, np.zeros_like(rows)], axis=-1).astype(np.uint8)
  return np.broadcast_to(image, (batch, height, width, 3)).copy()


def test_random_shift_keeps_shape_and_shifts_at_most_pad_pixels():
  pad, height, width = 4, 20, 24
  images = _index_images(64, height, width)
  out = np.asarray(random_shift(jax.random.PRNGKey(0), jnp.asarray(images), pad=pad))
  assert out.shape == images.shape and out.dtype == np.uint8
  shifts = set()
  for image in out:
    dy = int(image[height // 2, width // 2, 0]) - height // 2
    dx = int(image[height // 2, width // 2, 1]) - width // 2
    assert abs(dy) <= pad and abs(dx) <= pad
    # A pure translation with edge replication: out[i, j] = in[clip(i + dy), clip(j + dx)].
    np.testing.assert_array_equal(image[..., 0], np.clip(np.arange(height) + dy, 0, height - 1)[:, None]
                                  * np.ones((1, width), np.uint8))
    np.testing.assert_array_equal(image[..., 1], np.clip(np.arange(width) + dx, 0, width - 1)[None, :]
                                  * np.ones((height, 1), np.uint8))
    shifts.add((dy, dx))
  assert len(shifts) > 10  # independent shifts per image, not one for the whole batch
  assert {dy for dy, _ in shifts} >= {-pad, pad}  # the extremes are reachable


def test_random_shift_offsets_are_uniform():
  pad = 2
  images = _index_images(1800, 8, 8)
  out = np.asarray(random_shift(jax.random.PRNGKey(1), jnp.asarray(images), pad=pad))
  dy = out[:, 4, 4, 0].astype(int) - 4
  dx = out[:, 4, 4, 1].astype(int) - 4
  for shifts in (dy, dx):
    freq = np.bincount(shifts + pad, minlength=2 * pad + 1) / len(shifts)
    assert len(freq) == 2 * pad + 1
    np.testing.assert_allclose(freq, 1 / (2 * pad + 1), atol=0.05)  # each of the 5 offsets ~ 0.2


def test_random_shift_with_zero_pad_is_identity():
  images = np.random.default_rng(0).integers(0, 256, (5, 84, 84, 9), dtype=np.uint8)
  out = random_shift(jax.random.PRNGKey(0), jnp.asarray(images), pad=0)
  np.testing.assert_array_equal(np.asarray(out), images)


def test_bfloat16_matmuls_keep_fp32_weights_and_outputs_close_to_fp32():
  """--matmul_dtype=bfloat16: same parameters (fp32), fp32 outputs within bf16 rounding of the fp32 network."""
  obs = jax.random.normal(jax.random.PRNGKey(4), (8, 6))
  fp32 = make_networks(TINY, (6,), 3)
  bf16 = make_networks(dataclasses.replace(TINY, matmul_dtype="bfloat16"), (6,), 3)
  params = fp32.init(jax.random.PRNGKey(0))
  assert jax.tree_util.tree_structure(params) == jax.tree_util.tree_structure(bf16.init(jax.random.PRNGKey(0)))
  assert all(leaf.dtype == jnp.float32 for leaf in jax.tree_util.tree_leaves(bf16.init(jax.random.PRNGKey(0))))
  out32, out16 = np.asarray(fp32.apply(params, obs)), np.asarray(bf16.apply(params, obs))
  assert out16.dtype == np.float32
  assert not np.array_equal(out32, out16)  # the matmuls really ran in bf16
  np.testing.assert_allclose(out16, out32, atol=0.05 * np.abs(out32).max())
