"""decqn-bench: throughput of the learner and the actor loop, as ratios measured in one run.

  sgd_steps_per_s_bare            the jit'd SGD step on an in-memory batch
  sgd_steps_per_s_bare_previous   the same step as implemented before issue 10 (benchmarks/previous_step.py)
  sgd_steps_per_s_bare_bf16       the step with --matmul_dtype=bfloat16
  sgd_steps_per_s_through_replay  the learner consuming from a real (in-process) Reverb table
  env_steps_per_s_bare            the raw environment with random actions
  env_steps_per_s_actor           the actor loop: batch-1 jitted policy + epsilon-greedy + NStepTransitionAdder into Reverb
  env_steps_per_s_single_process  end to end in --launch=single pacing (one SGD step per batch/spi env steps)
Every quantity is measured once per round, interleaved, so load drift hits all alike; reported: medians.
Targets (issue 10): through_replay >= 0.9 x bare; single_process >= 0.8 x (batch/spi) x sgd bare.
"""
import dataclasses
import sys
from typing import Callable, Dict

import jax
import numpy as np
import reverb
from absl import app, flags
from acme import specs
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting, loggers

from decqn_acme import environments
from decqn_acme.agents.decqn import learning, losses
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.local_layout import LearningActor
from benchmarks.previous_step import previous_decqn_loss
from benchmarks.bench_utils import fill_replay as _fill, random_batch as _random_batch, rate as _rate
from benchmarks.bench_utils import write_report as _write_report

flags.DEFINE_string("env", "dmc:walker_walk", "Task to benchmark on.")
flags.DEFINE_float("seconds", 6.0, "Seconds per measurement and round.")
flags.DEFINE_integer("rounds", 4, "Rounds; each round measures every quantity once, interleaved, so machine-load "
                     "drift hits all of them alike. Reported: the median over rounds.")
flags.DEFINE_string("out", "bench.json", "Where to write the JSON results.")
flags.DEFINE_integer("batch_size", 256, "SGD batch size.")
flags.DEFINE_integer("hidden_size", DecQNConfig.hidden_size, "Hidden size.")
flags.DEFINE_float("samples_per_insert", 32.0, "Samples per insert for the single-process measurement.")
FLAGS = flags.FLAGS


def benchmark(env_name: str, seconds: float, batch_size: int, hidden_size: int, samples_per_insert: float,
              rounds: int = 4) -> Dict[str, float]:
  config = DecQNConfig(env=env_name, batch_size=batch_size, hidden_size=hidden_size, min_replay_size=2000,
                       samples_per_insert=samples_per_insert).validate()
  builder = DecQNBuilder(config)
  make_env = lambda seed: environments.make_environment(env_name, seed=seed, num_bins=config.num_bins)
  env = make_env(0)
  spec = specs.make_environment_spec(env)
  networks = builder.make_networks(spec)
  rng = np.random.default_rng(0)

  # The bare jit'd step on one in-memory batch (priorities and metrics fetched each step, as the learner does):
  # today's, the previous implementation's, and with bf16 matmuls.
  batch = jax.device_put(_random_batch(spec, batch_size, rng))

  def bare_step(step_networks, step_config, loss=losses.decqn_loss) -> Callable[[], int]:
    sgd_step = learning.make_sgd_step(step_networks, step_config, loss)
    holder = {"state": learning.init_training_state(step_networks, step_config, jax.random.PRNGKey(0))}

    def run() -> int:
      holder["state"], priorities, metrics = sgd_step(holder["state"], batch)
      jax.device_get((priorities, metrics))
      return 1
    return run

  bare_sgd = bare_step(networks, config)
  bare_sgd_previous = bare_step(networks, config, previous_decqn_loss)
  bf16_config = dataclasses.replace(config, matmul_dtype="bfloat16")
  bare_sgd_bf16 = bare_step(DecQNBuilder(bf16_config).make_networks(spec), bf16_config)

  # The learner through a real Reverb table (prioritized sampling, IS weights, priority writes).
  server = reverb.Server([builder.make_replay_table(spec, rate_limited=False)], port=None)
  address = f"localhost:{server.port}"
  client = reverb.Client(address)
  _fill(env, builder, client, 20_000, rng)
  learner = builder.make_learner(networks, builder.make_dataset_iterator(address), client, jax.random.PRNGKey(1))

  def through_replay() -> int:
    learner.step()
    return 1

  # The bare environment and the actor loop (policy + epsilon-greedy + n-step adder into Reverb, no learning).
  action_spec = env.action_spec()
  env.reset()

  def bare_env() -> int:
    if env.step(rng.integers(0, action_spec.maximum + 1, action_spec.shape).astype(np.int32)).last():
      env.reset()
    return 1

  actor = builder.make_actor(networks, learner, seed=0, adder=builder.make_adder(client), update_period=1,
                             asynchronous=False)
  actor_loop = EnvironmentLoop(make_env(1), actor, counter=counting.Counter(), logger=loggers.NoOpLogger())

  # End to end single-process: acting + inserting + one paced SGD step per batch/spi env steps.
  paced = LearningActor(builder.make_actor(networks, learner, seed=2, adder=builder.make_adder(client),
                                           update_period=1, asynchronous=False), learner, config)
  paced_loop = EnvironmentLoop(make_env(2), paced, counter=counting.Counter(), logger=loggers.NoOpLogger())
  paced_loop.run_episode()  # past the warm-up of this fresh pacing count
  paced_loop.run_episode()

  measurements = {
      "sgd_steps_per_s_bare": (bare_sgd, 1.0),
      "sgd_steps_per_s_bare_previous": (bare_sgd_previous, 1.0),
      "sgd_steps_per_s_bare_bf16": (bare_sgd_bf16, 1.0),
      "sgd_steps_per_s_through_replay": (through_replay, 1.0),
      "env_steps_per_s_bare": (bare_env, 0.3),
      "env_steps_per_s_actor": (lambda: actor_loop.run_episode()["episode_length"], 1.0),
      "env_steps_per_s_single_process": (lambda: paced_loop.run_episode()["episode_length"], 2.0),
  }
  samples: Dict[str, list] = {name: [] for name in measurements}
  for _ in range(rounds):
    for name, (fn, weight) in measurements.items():
      samples[name].append(_rate(fn, seconds * weight, warmup=1))
  paced.wait()
  server.stop()

  results: Dict[str, float] = {"env": env_name, "batch_size": batch_size, "hidden_size": hidden_size,
                               "samples_per_insert": samples_per_insert, "rounds": rounds,
                               "jax_devices": str(jax.devices())}
  for name, values in samples.items():
    results[name] = float(np.median(values))
    results[name + "_all_rounds"] = [round(v, 2) for v in values]
  env_steps_per_sgd = batch_size / samples_per_insert
  results["env_steps_per_sgd_step"] = env_steps_per_sgd
  results["ratio_through_replay_vs_bare"] = results["sgd_steps_per_s_through_replay"] / results["sgd_steps_per_s_bare"]
  results["ratio_single_process_vs_sgd_bound"] = (
      results["env_steps_per_s_single_process"] / (env_steps_per_sgd * results["sgd_steps_per_s_bare"]))
  results["ratio_actor_vs_bare_env"] = results["env_steps_per_s_actor"] / results["env_steps_per_s_bare"]
  results["ratio_sgd_vs_previous"] = results["sgd_steps_per_s_bare"] / results["sgd_steps_per_s_bare_previous"]
  results["ratio_sgd_bf16_vs_fp32"] = results["sgd_steps_per_s_bare_bf16"] / results["sgd_steps_per_s_bare"]
  results["sgd_step_ms"] = 1000.0 / results["sgd_steps_per_s_bare"]
  return results


def main(argv) -> None:
  del argv
  results = benchmark(FLAGS.env, FLAGS.seconds, FLAGS.batch_size, FLAGS.hidden_size, FLAGS.samples_per_insert,
                      FLAGS.rounds)
  _write_report(results, FLAGS.out)
  targets_met = (results["ratio_through_replay_vs_bare"] >= 0.9 and
                 results["ratio_single_process_vs_sgd_bound"] >= 0.8)
  print(f"[bench] SGD step {results['sgd_step_ms']:.1f} ms (x{results['ratio_sgd_vs_previous']:.2f} vs previous, "
        f"bf16 x{results['ratio_sgd_bf16_vs_fp32']:.2f})",
        file=sys.stderr)
  print(f"[bench] through_replay/bare = {results['ratio_through_replay_vs_bare']:.3f} (target >= 0.9); "
        f"single_process/(8 x bare) = {results['ratio_single_process_vs_sgd_bound']:.3f} (target >= 0.8); "
        f"targets {'met' if targets_met else 'NOT met'}", file=sys.stderr)


def run() -> None:
  app.run(main)


if __name__ == "__main__":
  run()
