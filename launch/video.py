"""decqn-video --workdir=W: films the greedy policy of a run's newest checkpoint.

  decqn-video --workdir=runs/walker_walk                  # -> runs/walker_walk/videos/policy_<actor steps>.mp4
  decqn-video --workdir=W --episodes=3 --gif               # three episodes, each also as a small 10 s GIF

Reads W/config.json (environment and network) and W/checkpoints/learner/ (parameters), renders offscreen (EGL),
prints each episode's return and the files written. Works for any launch type; the run may still be training.
"""
import os
import sys
from typing import List, Optional

from absl import app, flags

from decqn_acme.errors import ConfigError

flags.DEFINE_string("workdir", None, "The run directory (holds config.json and checkpoints/learner/).")
flags.DEFINE_integer("episodes", 1, "Greedy episodes to film (one file each).")
flags.DEFINE_integer("seed", 12345, "Environment seed of the first episode.")
flags.DEFINE_string("out", None, "Output directory (default: WORKDIR/videos).")
flags.DEFINE_boolean("gif", False, "Also write a small animated GIF of each episode's first 10 s (for READMEs).")
FLAGS = flags.FLAGS
GIF_SECONDS = 10


class _FixedParameters:
  """A variable source serving one set of parameters (the checkpoint's) to the evaluation actor."""

  def __init__(self, params):
    self._params = params

  def get_variables(self, names: List[str]):
    return [self._params for _ in names]


def _load_run(workdir: str):
  """(config, environment options, newest readable checkpoint) of a run directory; ConfigError with what is
  missing. The checkpoint is checked against the learner config.json describes (structure, shapes, settings)."""
  from acme import specs  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments, run_state  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top
  resolved = run_state.read_config(workdir)
  if resolved is None:
    raise ConfigError(f"--workdir={workdir}: no config.json; pass the directory a decqn-train run wrote")
  config = DecQNConfig.from_dict(resolved["agent"])
  env_options = resolved["run"]["env_options"]
  env_options = environments.EnvironmentOptions(obs=env_options["obs"], obs_noise=env_options["obs_noise"],
                                                reward_noise=env_options["reward_noise"],
                                                extra=tuple(tuple(pair) for pair in env_options["extra"]))
  env = environments.make_environment(config.env, config.seed, num_bins=config.num_bins, options=env_options)
  try:
    template = run_state.learner_template(config, specs.make_environment_spec(env))
  finally:
    env.close()
  latest = run_state.learner_checkpointer(workdir, resolved).latest(template)
  if latest is None:
    raise ConfigError(f"--workdir={workdir}: no learner checkpoint yet under checkpoints/learner/ "
                      "(the first one is written after --checkpoint_every_seconds)")
  return config, env_options, latest


def film(workdir: str, episodes: int = 1, seed: int = 12345, out: Optional[str] = None,
         gif: bool = False) -> List[str]:
  """Films `episodes` greedy episodes of the newest checkpoint; returns the files written."""
  import functools  # pylint: disable=g-import-not-at-top
  from acme import specs  # pylint: disable=g-import-not-at-top
  from acme.environment_loop import EnvironmentLoop  # pylint: disable=g-import-not-at-top
  from acme.utils import loggers  # pylint: disable=g-import-not-at-top
  from decqn_acme import environments, video  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.builder import DecQNBuilder  # pylint: disable=g-import-not-at-top

  config, env_options, checkpoint = _load_run(workdir)
  actor_steps = checkpoint.step
  video.check_renderable(config.env)
  make_env = functools.partial(environments.make_environment, config.env, num_bins=config.num_bins,
                               options=env_options)
  out = out or os.path.join(workdir, "videos")
  builder = DecQNBuilder(config)
  written = []
  for episode in range(episodes):
    env = make_env(seed + episode)
    networks = builder.make_networks(specs.make_environment_spec(env))
    params = checkpoint.learner.params
    actor = builder.make_actor(networks, _FixedParameters(params), seed + episode,
                               evaluation=True, update_period=1, asynchronous=False)
    recorder = video.FrameRecorder()
    recorder.enabled = True
    # NoOpLogger: without one, Acme's default logger would write a CSV under ~/acme for every call.
    result = EnvironmentLoop(env, actor, logger=loggers.NoOpLogger(), should_update=False,
                             observers=[recorder]).run_episode()
    name = os.path.join(out, f"policy_{actor_steps:09d}" + (f"_episode{episode}" if episodes > 1 else ""))
    written.append(video.write_video(recorder.frames, name))
    if gif:
      with open(name + ".gif", "wb") as f:
        f.write(video.encode_gif(recorder.frames[:GIF_SECONDS * video.FPS], max_frames=GIF_SECONDS * video.FPS // 2))
      written.append(name + ".gif")
    print(f"[decqn-video] {config.env} at actor step {actor_steps}: episode {episode} return "
          f"{float(result['episode_return']):.1f} -> {', '.join(written[-2 if gif else -1:])}", flush=True)
    env.close()
  return written


def main(argv) -> None:
  if len(argv) > 1:
    print(f"decqn-video: error: unexpected arguments {argv[1:]}", file=sys.stderr)
    sys.exit(2)
  if not FLAGS.workdir:
    print("decqn-video: error: --workdir is required (a directory written by decqn-train)", file=sys.stderr)
    sys.exit(2)
  if FLAGS.episodes < 1:
    print(f"decqn-video: error: --episodes={FLAGS.episodes}: must be >= 1", file=sys.stderr)
    sys.exit(2)
  try:
    film(os.path.abspath(FLAGS.workdir), FLAGS.episodes, FLAGS.seed, FLAGS.out, FLAGS.gif)
  except ConfigError as error:
    print(f"decqn-video: error: {error}", file=sys.stderr)
    sys.exit(2)


def _parse(argv):
  try:
    return FLAGS(argv)
  except flags.Error as error:
    print(f"decqn-video: error: {error}", file=sys.stderr)
    sys.exit(2)


def run() -> None:
  app.run(main, flags_parser=_parse)


if __name__ == "__main__":
  run()
