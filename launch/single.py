"""--launch=single: one process holding an in-process Reverb server, the actor's loop, the learner, the evaluator.

Built from the same builder factories as the distributed program; only the wiring differs.
"""
import os
import time

import jax
import reverb
from absl import logging
from acme import specs
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting

from decqn_acme import environments
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import NonFiniteLossError
from decqn_acme.checkpointing import Checkpointer
from decqn_acme.evaluation import Evaluator, VideoOptions
from decqn_acme.local_layout import LearningActor
from decqn_acme.logging import ACTOR_TENSORBOARD_EVERY_SECONDS, ProgressPrinter, make_logger
from launch.common import environment_factory, workdir_paths
from launch.flags import RunOptions


def run(config: DecQNConfig, options: RunOptions) -> int:
  """Trains until `num_steps` actor steps; returns the process exit code."""
  paths = workdir_paths(options.workdir)
  builder = DecQNBuilder(config)
  make_env = environment_factory(config, options)
  env, eval_env = make_env(config.seed), make_env(config.seed + 1_000_003)
  spec = specs.make_environment_spec(env)
  networks = builder.make_networks(spec)

  server = reverb.Server([builder.make_replay_table(spec, rate_limited=False)], port=None)
  address = f"localhost:{server.port}"
  client = reverb.Client(address)

  counter = counting.Counter()
  learner = builder.make_learner(
      networks, builder.make_dataset_iterator(address), client, jax.random.PRNGKey(config.seed),
      counter=counting.Counter(counter, "learner", time_delta=0.0),
      logger=make_logger(options.workdir, "learner", "learner_steps"),
      log_every_seconds=options.learner_log_every_seconds)
  checkpointer = Checkpointer(os.path.join(paths["checkpoints"], "learner"))
  restored = checkpointer.latest()
  if restored is not None:
    learner.restore(restored[1]["learner"])
    counter.restore(restored[1]["counter"])
    print(f"[decqn] resumed from {checkpointer.directory} at actor step {counter.get_counts().get('actor_steps', 0)}",
          flush=True)

  def save() -> None:
    learning_actor.wait()
    checkpointer.save(counter.get_counts().get("actor_steps", 0),
                      {"learner": learner.save(), "counter": counter.save()})

  start_steps = counter.get_counts().get("actor_steps", 0)
  progress = ProgressPrinter(config.num_steps, options.progress_every_seconds, start_steps=start_steps)
  actor = builder.make_actor(networks, learner, config.seed, adder=builder.make_adder(client), update_period=1,
                             asynchronous=False)
  learning_actor = LearningActor(actor, learner, config, start_env_steps=start_steps,
                                 start_learner_steps=learner.num_steps,
                                 on_step=lambda env_steps, sgd_steps: progress.maybe_print(env_steps, sgd_steps))
  actor_logger = make_logger(options.workdir, "actor", "actor_steps",
                             tensorboard_every_seconds=ACTOR_TENSORBOARD_EVERY_SECONDS)
  loop = EnvironmentLoop(env, learning_actor, counter=counting.Counter(counter, "actor", time_delta=0.0),
                         logger=actor_logger, label="actor",
                         observers=environments.make_observers(config.env))
  eval_actor = builder.make_actor(networks, learner, config.seed + 1, evaluation=True, update_period=1,
                                  asynchronous=False)
  evaluator = Evaluator(eval_env, eval_actor, counter, make_logger(options.workdir, "evaluator", "actor_steps"),
                        config.eval_episodes, observers=environments.make_observers(config.env),
                        video=VideoOptions.for_workdir(options.workdir, options.video_every))

  # A resumed run evaluated at its last step already: continue the curve at the next multiple of eval_every.
  next_eval = (start_steps // config.eval_every + 1) * config.eval_every if start_steps else 0
  last_checkpoint = time.time()
  last_eval = start_steps if start_steps else -1
  exit_code = 0
  try:
    while True:
      steps = counter.get_counts().get("actor_steps", 0)
      if steps >= next_eval or steps >= config.num_steps and last_eval < steps:  # always evaluate the end
        last_eval = steps
        learning_actor.wait()
        progress.latest_eval = evaluator.evaluate(steps)["episode_return"]
        next_eval = (steps // config.eval_every + 1) * config.eval_every
        progress.maybe_print(steps, learner.num_steps, force=True)
      if steps >= config.num_steps:
        break
      # run_episode, not run(): EnvironmentLoop.run turns Ctrl-C into a silent mid-episode return (Acme's
      # runtime_terminator), which would leave the adder mid-step; here Ctrl-C stays a KeyboardInterrupt.
      actor_logger.write(loop.run_episode())
      if time.time() - last_checkpoint >= options.checkpoint_every_seconds:
        save()
        last_checkpoint = time.time()
    save()
  except NonFiniteLossError as error:
    print(f"[decqn] error: {error}", flush=True)
    exit_code = 1
  except KeyboardInterrupt:
    learning_actor.wait()
    print("[decqn] interrupted: saving a checkpoint; rerun the same command to resume", flush=True)
    save()
    exit_code = 130
  finally:
    server.stop()
  print(f"[decqn] done: {counter.get_counts().get('actor_steps', 0)} actor steps, {learner.num_steps} learner steps; "
        f"logs in {paths['logs']}", flush=True)
  return exit_code
