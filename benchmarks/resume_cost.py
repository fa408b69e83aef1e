"""What resuming a run costs: seconds to restore the learner checkpoint and the replay table, by table size.

  .venv/bin/python -m benchmarks.resume_cost --items=100000,1000000 --out=benchmarks/resume_cost.json

Fills the single-process replay table (decqn's own table, walker_walk transitions: 24-float observations, 6 action
dims) with random transitions, checkpoints it with Reverb's checkpointer as a run does, then times a server
restart from that checkpoint (what a resumed run waits for), plus saving and loading the learner checkpoint of the
default walker_walk network. Numbers go into README "What a workdir guarantees".
"""
import json
import os
import shutil
import sys
import tempfile
import time

from absl import app, flags

import launch  # pylint: disable=unused-import  (first: silences gym's import banner)

flags.DEFINE_string("items", "100000,1000000", "Comma-separated replay table sizes to measure.")
flags.DEFINE_string("out", None, "Write the results as JSON here.")
FLAGS = flags.FLAGS


def _fill(client, spec, n: int) -> float:
  """Writes n transitions the way NStepTransitionAdder does (one item of squeezed step references each)."""
  import numpy as np  # pylint: disable=g-import-not-at-top
  from acme import types  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import TABLE  # pylint: disable=g-import-not-at-top
  rng = np.random.default_rng(0)
  obs = spec.observations.shape
  names = ("observation", "action", "reward", "discount", "next_observation")
  start = time.perf_counter()
  with client.trajectory_writer(num_keep_alive_refs=1) as writer:
    for i in range(n):
      writer.append(dict(observation=rng.standard_normal(obs, np.float32),
                         action=rng.integers(0, 3, spec.actions.shape, np.int32),
                         reward=np.float32(rng.standard_normal()), discount=np.float32(0.99),
                         next_observation=rng.standard_normal(obs, np.float32)))
      item = types.Transition(*(writer.history[name][-1] for name in names), extras=())
      writer.create_item(TABLE, 1.0, item)
      if i % 1000 == 999:
        writer.flush()
  return time.perf_counter() - start


def measure(n: int, root: str) -> dict:
  import jax  # pylint: disable=g-import-not-at-top
  import reverb  # pylint: disable=g-import-not-at-top
  from acme import specs  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments, run_state  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import TABLE, DecQNBuilder  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top

  config = DecQNConfig(env="dmc:walker_walk", max_replay_size=n)
  env = environments.make_environment(config.env, 0, num_bins=config.num_bins)
  spec = specs.make_environment_spec(env)
  builder = DecQNBuilder(config)
  workdir = os.path.join(root, f"run{n}")
  server = reverb.Server([builder.make_replay_table(spec, rate_limited=False)], port=None,
                         checkpointer=run_state.replay_checkpointer(workdir, rate_limited=False))
  client = reverb.Client(f"localhost:{server.port}")
  fill_s = _fill(client, spec, n)
  # A run saves the table on a helper thread while its loop keeps inserting: measure both at once.
  import threading  # pylint: disable=g-import-not-at-top
  done = threading.Event()
  start = time.perf_counter()
  saver = threading.Thread(target=lambda: (client.checkpoint(), done.set()))
  saver.start()
  inserted = 0
  while not done.is_set() and inserted < 20000:
    _fill(client, spec, 100)
    inserted += 100
  inserts_during_save_s = time.perf_counter() - start
  saver.join()
  replay_save_s = time.perf_counter() - start
  server.stop()
  del client, server
  replay_dir = run_state.replay_checkpoint_dir(workdir, rate_limited=False)
  replay_bytes = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(replay_dir) for f in fs)

  start = time.perf_counter()
  server = reverb.Server([builder.make_replay_table(spec, rate_limited=False)], port=None,
                         checkpointer=run_state.replay_checkpointer(workdir, rate_limited=False))
  replay_restore_s = time.perf_counter() - start
  restored = reverb.Client(f"localhost:{server.port}").server_info()[TABLE].current_size
  server.stop()

  template = run_state.learner_template(config, spec)
  checkpointer = run_state.learner_checkpointer(workdir, {"agent": config.to_dict()})
  start = time.perf_counter()
  path = checkpointer.save(n, jax.device_get(template), {"counts": {"actor_steps": n}, "cache": {}})
  learner_save_s = time.perf_counter() - start
  start = time.perf_counter()
  checkpointer.latest(template)
  learner_restore_s = time.perf_counter() - start
  result = dict(items=n, restored_items=int(restored), fill_s=round(fill_s, 1),
                inserts_per_s=round(n / fill_s), inserts_per_s_during_save=round(inserted / inserts_during_save_s),
                replay_save_s=round(replay_save_s, 2),
                replay_restore_s=round(replay_restore_s, 2), replay_checkpoint_mb=round(replay_bytes / 2**20, 1),
                learner_save_s=round(learner_save_s, 3), learner_restore_s=round(learner_restore_s, 3),
                learner_checkpoint_mb=round(os.path.getsize(path) / 2**20, 1))
  print(json.dumps(result), flush=True)
  return result


def main(argv) -> None:
  del argv
  root = tempfile.mkdtemp(prefix="resume_cost-")
  try:
    results = [measure(int(float(n)), root) for n in FLAGS.items.split(",")]
  finally:
    shutil.rmtree(root, ignore_errors=True)
  if FLAGS.out:
    with open(FLAGS.out, "w") as f:
      json.dump({"machine_cpus": os.cpu_count(), "results": results}, f, indent=2)
  sys.stdout.flush()


if __name__ == "__main__":
  app.run(main)
