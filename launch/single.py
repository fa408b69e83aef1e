"""--launch=single: one process holding an in-process Reverb server, the actor's loop, the learner, the evaluator.

Built from the same builder factories as the distributed program; only the wiring differs.
"""
import time
from typing import Optional

import jax
import reverb
from absl import logging
from acme import specs
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting

from decqn_acme import environments
from decqn_acme import run_state
from decqn_acme import seeding
from decqn_acme.agents.decqn.builder import TABLE, DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import NonFiniteLossError
from decqn_acme.evaluation import Evaluator, VideoOptions
from decqn_acme.local_layout import LearningActor
from decqn_acme.logging import ACTOR_TENSORBOARD_EVERY_SECONDS, ProgressPrinter, make_logger
from launch.common import environment_factory, resolved_config, workdir_paths
from launch.flags import RunOptions


def run(config: DecQNConfig, options: RunOptions, checkpoint: Optional[run_state.Checkpoint] = None) -> int:
  """Trains until `num_steps` actor steps; returns the process exit code.

  `checkpoint`: what run_state.start found to resume from (validated against this learner before the start);
  the in-process replay table resumes from its own Reverb checkpoint under checkpoints/replay/single/.
  """
  paths = workdir_paths(options.workdir)
  builder = DecQNBuilder(config)
  make_env = environment_factory(config, options)
  actor_seeds, eval_seeds = seeding.actor_seeds(config.seed, 0), seeding.evaluator_seeds(config.seed)
  env, eval_env = make_env(actor_seeds.environment), make_env(eval_seeds.environment)
  spec = specs.make_environment_spec(env)
  networks = builder.make_networks(spec)

  server = reverb.Server([builder.make_replay_table(spec, rate_limited=False)], port=None,
                         checkpointer=run_state.replay_checkpointer(options.workdir, rate_limited=False))
  address = f"localhost:{server.port}"
  client = reverb.Client(address)

  counter = counting.Counter()
  learner = builder.make_learner(
      networks, builder.make_dataset_iterator(address), client, seeding.learner_key(config.seed),
      counter=counting.Counter(counter, "learner", time_delta=0.0),
      logger=make_logger(options.workdir, "learner", "learner_steps"),
      log_every_seconds=options.learner_log_every_seconds)
  checkpointer = run_state.learner_checkpointer(options.workdir, resolved_config(config, options, spec))
  if checkpoint is not None:
    learner.restore(checkpoint.learner)
    counter.restore(checkpoint.counter)
    replay_size = client.server_info()[TABLE].current_size
    print(f"[decqn] resumed from {checkpoint.path} at actor step {counter.get_counts().get('actor_steps', 0)}, "
          f"learner step {learner.num_steps}; replay table restored with {replay_size} items", flush=True)

  replay_saver = run_state.ReplaySaver(client, options.workdir, rate_limited=False)

  def save(replay: bool = True) -> None:
    """Learner + counter checkpoint now (a fraction of a second), then (unless `replay=False`) Reverb's checkpoint
    of the table in the background (minutes at 1e6 items; skipped while the previous one is still written)."""
    learning_actor.wait()
    checkpointer.save(counter.get_counts().get("actor_steps", 0), learner.save(), counter.save())
    if replay:
      replay_saver.start()

  def save_replay_now() -> None:
    """The final replay checkpoint, waited for; a second Ctrl-C skips it (the previous one stays the latest)."""
    replay_saver.wait()
    size = client.server_info()[TABLE].current_size
    replay_saver.start()
    print(f"[decqn] saving the replay table ({size} items); Ctrl-C again to skip it", flush=True)
    try:
      replay_saver.wait()
    except KeyboardInterrupt:
      print("[decqn] replay checkpoint skipped: a resumed run uses the previous one", flush=True)

  def finish(status: str, **fields) -> None:
    run_state.write_status(options.workdir, status=status, learner_steps=learner.num_steps,
                           actor_steps=int(counter.get_counts().get("actor_steps", 0)), **fields)

  start_steps = counter.get_counts().get("actor_steps", 0)
  progress = ProgressPrinter(config.num_steps, options.progress_every_seconds, start_steps=start_steps)
  actor = builder.make_actor(networks, learner, actor_seeds.actor, adder=builder.make_adder(client), update_period=1,
                             asynchronous=False)
  learning_actor = LearningActor(actor, learner, config, start_env_steps=start_steps,
                                 start_learner_steps=learner.num_steps,
                                 on_step=lambda env_steps, sgd_steps: progress.maybe_print(env_steps, sgd_steps))
  actor_logger = make_logger(options.workdir, "actor", "actor_steps",
                             tensorboard_every_seconds=ACTOR_TENSORBOARD_EVERY_SECONDS)
  loop = EnvironmentLoop(env, learning_actor, counter=counting.Counter(counter, "actor", time_delta=0.0),
                         logger=actor_logger, label="actor",
                         observers=environments.make_observers(config.env))
  eval_actor = builder.make_actor(networks, learner, eval_seeds.actor, evaluation=True, update_period=1,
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
    save(replay=False)
    finish("finished")
    save_replay_now()
  except NonFiniteLossError as error:
    print(f"[decqn] error: {error}", flush=True)
    finish("non_finite_loss", message=str(error))
    exit_code = 1
  except KeyboardInterrupt:
    learning_actor.wait()
    print("[decqn] interrupted: saving a checkpoint; rerun the same command to resume", flush=True)
    save(replay=False)
    finish("stopped")
    save_replay_now()
    exit_code = 130
  finally:
    server.stop()
  print(f"[decqn] done: {counter.get_counts().get('actor_steps', 0)} actor steps, {learner.num_steps} learner steps; "
        f"logs in {paths['logs']}", flush=True)
  return exit_code
