"""decqn-bench-distributed: actor scaling, learner through a remote replay, and a real local_mp run.

  actor_env_steps_per_s_{1,2,4}      aggregate env steps/s of K actor processes (policy + adder into one Reverb
                                     server in another process, no learner)
  sgd_steps_per_s_bare               the jit'd step on an in-memory batch
  sgd_steps_per_s_remote_replay      the learner sampling over gRPC from a Reverb server in another process
  local_mp_*                         a real `decqn-train --launch=local_mp --num_actors=2` run: the learner's
                                     sgd_steps_per_s (median of its log rows once learning) and env steps/s
Targets (issue #3): 2 actors >= 1.7 x 1 actor; local_mp learner >= 0.9 x bare.
"""
import csv
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict

import numpy as np
from absl import app, flags

flags.DEFINE_string("env", "dmc:walker_walk", "Task to benchmark on.")
flags.DEFINE_float("seconds", 10.0, "Seconds per measurement.")
flags.DEFINE_string("out", "bench_distributed.json", "Where to write the JSON results.")
flags.DEFINE_string("actor_counts", "1,2,4", "Actor process counts to measure.")
flags.DEFINE_integer("local_mp_steps", 30000, "num_steps of the real local_mp run (0 skips it).")
FLAGS = flags.FLAGS
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _replay_server(env_name: str, address_queue, stop_event) -> None:
  """Runs a Reverb server with the DecQN table (min size 1, no ratio limiter) until told to stop."""
  import reverb  # pylint: disable=g-import-not-at-top
  from acme import specs  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import DecQNBuilder  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top
  config = DecQNConfig(env=env_name, min_replay_size=1)
  spec = specs.make_environment_spec(environments.make_environment(env_name, 0, config.num_bins))
  server = reverb.Server([DecQNBuilder(config).make_replay_table(spec, rate_limited=False)], port=None)
  address_queue.put(f"localhost:{server.port}")
  stop_event.wait()
  server.stop()


def _actor_process(env_name: str, address: str, seed: int, start_at: float, seconds: float, results) -> None:
  """One actor: batch-1 policy + epsilon-greedy + n-step adder into the remote table, for `seconds`."""
  os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
  import jax  # pylint: disable=g-import-not-at-top
  import reverb  # pylint: disable=g-import-not-at-top
  from acme import specs  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import DecQNBuilder  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top
  config = DecQNConfig(env=env_name)
  builder = DecQNBuilder(config)
  env = environments.make_environment(env_name, seed, config.num_bins)
  networks = builder.make_networks(specs.make_environment_spec(env))
  params = networks.init(jax.random.PRNGKey(seed))

  class _Params:
    def get_variables(self, names):
      return [params for _ in names]

  actor = builder.make_actor(networks, _Params(), seed, adder=builder.make_adder(reverb.Client(address)))
  timestep = env.reset()
  actor.observe_first(timestep)
  actor.select_action(timestep.observation)  # compile before the clock starts
  while time.time() < start_at:
    time.sleep(0.01)
  steps, end = 0, start_at + seconds
  while time.time() < end:
    action = actor.select_action(timestep.observation)
    timestep = env.step(action)
    actor.observe(action, timestep)
    actor.update()
    steps += 1
    if timestep.last():
      timestep = env.reset()
      actor.observe_first(timestep)
  results.put(steps)


def actor_scaling(env_name: str, counts, seconds: float) -> Dict[str, float]:
  ctx = mp.get_context("spawn")
  address_queue, stop = ctx.Queue(), ctx.Event()
  server = ctx.Process(target=_replay_server, args=(env_name, address_queue, stop), daemon=True)
  server.start()
  address = address_queue.get(timeout=300)
  out: Dict[str, float] = {}
  for count in counts:
    results = ctx.Queue()
    start_at = time.time() + 40.0  # every process has imported and compiled by then
    procs = [ctx.Process(target=_actor_process, args=(env_name, address, i, start_at, seconds, results), daemon=True)
             for i in range(count)]
    for p in procs:
      p.start()
    total = sum(results.get(timeout=600) for _ in procs)
    for p in procs:
      p.join(timeout=60)
    out[f"actor_env_steps_per_s_{count}"] = total / seconds
  stop.set()
  server.join(timeout=30)
  return out


def remote_replay_learner(env_name: str, seconds: float) -> Dict[str, float]:
  """Bare jit'd step vs the learner sampling from a Reverb server in another process, interleaved."""
  import jax  # pylint: disable=g-import-not-at-top
  import reverb  # pylint: disable=g-import-not-at-top
  from acme import specs  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn import learning  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import DecQNBuilder  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top
  from benchmarks.bench_utils import fill_replay, random_batch, rate  # pylint: disable=g-import-not-at-top
  ctx = mp.get_context("spawn")
  address_queue, stop = ctx.Queue(), ctx.Event()
  server = ctx.Process(target=_replay_server, args=(env_name, address_queue, stop), daemon=True)
  server.start()
  address = address_queue.get(timeout=300)
  config = DecQNConfig(env=env_name)
  builder = DecQNBuilder(config)
  env = environments.make_environment(env_name, 0, config.num_bins)
  spec = specs.make_environment_spec(env)
  networks = builder.make_networks(spec)
  client = reverb.Client(address)
  fill_replay(env, builder, client, 20_000, np.random.default_rng(0))
  learner = builder.make_learner(networks, builder.make_dataset_iterator(address), client, jax.random.PRNGKey(0))
  sgd_step = learning.make_sgd_step(networks, config)
  holder = {"state": learning.init_training_state(networks, config, jax.random.PRNGKey(1))}
  batch = jax.device_put(random_batch(spec, config.batch_size, np.random.default_rng(0)))

  def bare() -> int:
    holder["state"], priorities, metrics = sgd_step(holder["state"], batch)
    jax.device_get((priorities, metrics))
    return 1

  def remote() -> int:
    learner.step()
    return 1

  bare_rates, remote_rates = [], []
  for _ in range(3):
    bare_rates.append(rate(bare, seconds / 2))
    remote_rates.append(rate(remote, seconds / 2))
  stop.set()
  server.join(timeout=30)
  return {"sgd_steps_per_s_bare": float(np.median(bare_rates)),
          "sgd_steps_per_s_remote_replay": float(np.median(remote_rates))}


def local_mp_run(env_name: str, num_steps: int) -> Dict[str, float]:
  workdir = tempfile.mkdtemp(prefix="decqn-bench-mp-")
  start = time.time()
  subprocess.run([sys.executable, "-m", "launch.train", "--launch=local_mp", "--num_actors=2", f"--env={env_name}",
                  f"--num_steps={num_steps}", f"--workdir={workdir}", "--eval_every=1000000", "--eval_episodes=1",
                  "--learner_log_every_seconds=5"], cwd=ROOT, check=True, capture_output=True)
  wall = time.time() - start
  with open(os.path.join(workdir, "logs", "learner", "logs.csv")) as f:
    rows = list(csv.DictReader(f))
  rates = [float(r["sgd_steps_per_s"]) for r in rows[1:]]  # the first row includes the warm-up
  with open(os.path.join(workdir, "logs", "actor", "logs.csv")) as f:
    actor_rows = list(csv.DictReader(f))
  per_actor = [float(r["steps_per_second"]) for r in actor_rows]
  return {"local_mp_wall_seconds": wall, "local_mp_learner_sgd_steps_per_s": float(np.median(rates)) if rates else 0.0,
          "local_mp_env_steps_per_s_per_actor": float(np.median(per_actor)) if per_actor else 0.0,
          "local_mp_workdir": workdir}


def main(argv) -> None:
  del argv
  results: Dict[str, float] = {"env": FLAGS.env}
  counts = [int(c) for c in FLAGS.actor_counts.split(",")]
  results.update(actor_scaling(FLAGS.env, counts, FLAGS.seconds))
  if 1 in counts and 2 in counts:
    results["ratio_2_actors_vs_1"] = results["actor_env_steps_per_s_2"] / results["actor_env_steps_per_s_1"]
  results.update(remote_replay_learner(FLAGS.env, FLAGS.seconds))
  results["ratio_remote_replay_vs_bare"] = results["sgd_steps_per_s_remote_replay"] / results["sgd_steps_per_s_bare"]
  if FLAGS.local_mp_steps > 0:
    results.update(local_mp_run(FLAGS.env, FLAGS.local_mp_steps))
    results["ratio_local_mp_learner_vs_bare"] = (
        results["local_mp_learner_sgd_steps_per_s"] / results["sgd_steps_per_s_bare"])
  from benchmarks.bench_utils import write_report  # pylint: disable=g-import-not-at-top
  write_report(results, FLAGS.out)


def run() -> None:
  app.run(main)


if __name__ == "__main__":
  run()
