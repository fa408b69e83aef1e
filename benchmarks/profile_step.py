"""Where the SGD step's time goes: the jit'd step split into its parts, each jit'd and timed alone.

  python -m benchmarks.profile_step --out=experiments/results/sgd_step_profile.json

Parts (walker_walk dims by default: obs 24, 6 dims x 3 bins, batch 256, two critics, the config's hidden size):
  forward_tm1        online critics on o_t (the only pass with a backward)
  forward_t          online + target critics on o_{t+n} (no backward: selection and evaluation)
  loss_and_grad      the whole loss and its gradient (all three passes + backward)
  optimizer          clip-by-global-norm + Adam + the periodic target copy on a gradient pytree (per-part
                     clipping, as the learner); optimizer_one_transform: one global clip + Adam
  full_step          the learner's jit'd step (everything above in one XLA program)
  full_step_previous the step as implemented before issue 10 (benchmarks/previous_step.py)
  transfer           device_get of the priorities and the loss (what the learner fetches per step)
Each is timed in interleaved rounds (medians); the matmul FLOPs (from the weight shapes) give the achieved GFLOP/s.
Why not jax.profiler: its traces need TensorBoard's profile plugin, which this stack does not pin; timing the parts
separately answers the same question (which part to cut) with what is installed.
"""
import dataclasses
from typing import Callable, Dict

import jax
import jax.numpy as jnp
import numpy as np
import optax
from absl import app, flags

from benchmarks.bench_utils import rate, write_report
from benchmarks.previous_step import previous_decqn_loss
from decqn_acme.agents.decqn import learning, losses
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.networks import make_networks

flags.DEFINE_integer("obs_dim", 24, "Observation size (walker_walk: 24).")
flags.DEFINE_integer("num_dims", 6, "Action dimensions (walker_walk: 6).")
flags.DEFINE_integer("hidden_size", DecQNConfig.hidden_size, "Hidden size.")
flags.DEFINE_integer("batch_size", 256, "Batch size.")
flags.DEFINE_integer("rounds", 5, "Interleaved rounds.")
flags.DEFINE_float("seconds", 2.0, "Seconds per part and round.")
flags.DEFINE_string("matmul_dtype", "float32", "float32 | bfloat16.")
flags.DEFINE_string("out", "sgd_step_profile.json", "Where to write the JSON.")
FLAGS = flags.FLAGS


def _timed(fn: Callable[[], object], seconds: float) -> float:
  """Milliseconds per call of fn (which blocks until its result is ready)."""
  def one_call() -> int:
    fn()
    return 1
  return 1000.0 / rate(one_call, seconds, warmup=1)


def profile(obs_dim: int, num_dims: int, hidden_size: int, batch_size: int, rounds: int, seconds: float,
            matmul_dtype: str) -> Dict[str, object]:
  config = DecQNConfig(hidden_size=hidden_size, batch_size=batch_size, matmul_dtype=matmul_dtype).validate()
  networks = make_networks(config, (obs_dim,), num_dims)
  rng = np.random.default_rng(0)
  batch = jax.device_put(losses.Batch(
      observation=rng.normal(size=(batch_size, obs_dim)).astype(np.float32),
      action=rng.integers(0, config.num_bins, (batch_size, num_dims)).astype(np.int32),
      reward=rng.normal(size=batch_size).astype(np.float32), discount=np.full(batch_size, 0.98, np.float32),
      next_observation=rng.normal(size=(batch_size, obs_dim)).astype(np.float32),
      weights=np.ones(batch_size, np.float32)))
  state = learning.init_training_state(networks, config, jax.random.PRNGKey(0))
  params, target = state.params, state.target_params
  key = jax.random.PRNGKey(1)

  forward_tm1 = jax.jit(lambda p, o: networks.apply(p, o))
  forward_t = jax.jit(lambda p, tp, o: (networks.critics(p, networks.encode(p, o)),
                                        networks.critics(tp, networks.encode(p, o))))
  grad_fn = jax.jit(jax.grad(lambda p, tp, b: losses.decqn_loss(networks, config, p, tp, b, key), has_aux=True))
  grads, _ = grad_fn(params, target, batch)
  optimizer = learning.make_optimizer(config)
  single = optax.chain(optax.clip_by_global_norm(config.max_gradient_norm), optax.adam(config.learning_rate))

  def make_optimize(opt):
    @jax.jit
    def optimize(p, tp, opt_state, g, steps):
      updates, opt_state = opt.update(g, opt_state, p)
      p = jax.tree_util.tree_map(lambda a, b: a + b, p, updates)
      return p, jax.tree_util.tree_map(lambda a, b: jnp.where(steps % 100 == 0, a, b), p, tp), opt_state
    return optimize

  optimize, optimize_single = make_optimize(optimizer), make_optimize(single)
  single_state = single.init(params)

  step = learning.make_sgd_step(networks, config)
  previous = learning.make_sgd_step(networks, config, previous_decqn_loss)
  holder = {"state": state, "previous": state}
  _, priorities, metrics = step(state, batch)

  def run_step(name, fn):
    def run():
      holder[name], p, m = fn(holder[name], batch)
      jax.device_get((p, m["loss"]))
    return run

  parts = {
      "forward_tm1": lambda: forward_tm1(params, batch.observation).block_until_ready(),
      "forward_t": lambda: jax.block_until_ready(forward_t(params, target, batch.next_observation)),
      "loss_and_grad": lambda: jax.block_until_ready(grad_fn(params, target, batch)),
      "optimizer": lambda: jax.block_until_ready(optimize(params, target, state.opt_state, grads, state.steps)),
      "optimizer_one_transform": lambda: jax.block_until_ready(
          optimize_single(params, target, single_state, grads, state.steps)),
      "full_step": run_step("state", step),
      "full_step_previous": run_step("previous", previous),
      "transfer": lambda: jax.device_get((priorities, metrics["loss"])),
  }
  samples: Dict[str, list] = {name: [] for name in parts}
  for _ in range(rounds):
    for name, fn in parts.items():
      samples[name].append(_timed(fn, seconds))
  ms = {name: float(np.median(values)) for name, values in samples.items()}
  # Matmul FLOPs counted from the weight shapes (XLA's CPU cost analysis undercounts fused dots): per critic
  # 2 * batch * sum(in * out); o_t: forward + backward (x3), o_{t+n}: online + target forwards (x2).
  weights = [leaf for leaf in jax.tree_util.tree_leaves(params["critics"]) if leaf.ndim == 3]
  per_pass = 2.0 * batch_size * sum(float(np.prod(w.shape)) for w in weights)
  flops = 5.0 * per_pass
  return {
      "setting": dataclasses.asdict(config) | {"obs_dim": obs_dim, "num_dims": num_dims},
      "jax_devices": str(jax.devices()), "rounds": rounds,
      "ms": ms, "ms_all_rounds": {k: [round(v, 3) for v in vals] for k, vals in samples.items()},
      "share_of_full_step": {k: ms[k] / ms["full_step"] for k in ("forward_tm1", "forward_t", "optimizer", "transfer")},
      "matmul_flops_full_step": flops,
      "backward_and_fusion_ms": ms["loss_and_grad"] - ms["forward_tm1"] - ms["forward_t"],
      "achieved_matmul_gflops": flops / (ms["full_step"] * 1e6),
      "ratio_full_step_vs_previous": ms["full_step_previous"] / ms["full_step"],
  }


def main(argv) -> None:
  del argv
  result = profile(FLAGS.obs_dim, FLAGS.num_dims, FLAGS.hidden_size, FLAGS.batch_size, FLAGS.rounds, FLAGS.seconds,
                   FLAGS.matmul_dtype)
  write_report(result, FLAGS.out)


if __name__ == "__main__":
  app.run(main)
