"""Shared wiring for every launch type: environment factories, validation before start, the workdir layout."""
import functools
import os
from typing import Any, Callable, Dict, Optional, Tuple

import dm_env
from acme import specs

from decqn_acme import environments
from decqn_acme import run_state
from decqn_acme import video
from decqn_acme.environments import memory
from decqn_acme.agents.decqn import actors
from decqn_acme.agents.decqn.config import EXPLORATIONS, DecQNConfig
from decqn_acme.errors import ConfigError
from launch.flags import RunOptions

LAUNCH_TYPES = ("single", "local_mp", "local_mt", "test_mt", "test_mp", "local_docker", "vertex_ai")


def environment_factory(config: DecQNConfig, options: RunOptions) -> Callable[[int], dm_env.Environment]:
  """seed -> environment; a picklable partial so Launchpad can ship it to other processes."""
  return functools.partial(environments.make_environment, config.env, num_bins=config.num_bins,
                           options=options.env_options)


def validate(config: DecQNConfig, options: RunOptions) -> specs.EnvironmentSpec:
  """Every check that can fail before a process starts; returns the environment spec."""
  if options.launch not in LAUNCH_TYPES:
    raise ConfigError(f"--launch={options.launch!r} is not supported; allowed: {', '.join(LAUNCH_TYPES)}")
  if options.num_actors < 1:
    raise ConfigError(f"--num_actors={options.num_actors}: must be a positive integer")
  if options.video_every < 0:
    raise ConfigError(f"--video_every={options.video_every}: must be >= 0 (0 = no videos)")
  for name in ("obs_noise", "reward_noise"):
    value = getattr(options.env_options, name)
    if not value >= 0.0:  # also refuses NaN
      raise ConfigError(f"--{name}={value}: must be >= 0 (the standard deviation of Gaussian noise; 0 = none)")
  config.validate()
  environments.check_name(config.env)
  if options.video_every:
    video.check_renderable(config.env)
  env = environment_factory(config, options)(config.seed)
  try:
    spec = specs.make_environment_spec(env)
    if options.video_every:
      check_rendering(env)
  finally:
    env.close()
  config.validate(num_action_dims=spec.actions.shape[0])
  memory.check_replay_fits(spec.observations, config.max_replay_size)
  return spec


def check_rendering(env: dm_env.Environment) -> None:
  """Renders one frame now, so a missing offscreen GL (EGL) fails before the run instead of at the first video."""
  env.reset()
  try:
    video.make_renderer(env, 32, 32)()
  except ConfigError:
    raise
  except Exception as error:  # pylint: disable=broad-except
    raise ConfigError(f"--video_every: offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')} "
                      f"({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}); install EGL "
                      "(libegl1) or set MUJOCO_GL=osmesa") from error


def resolved_config(config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec) -> Dict[str, Any]:
  """config.json's content: what a resumed run is compared with, and whose settings every checkpoint carries."""
  resolved = run_state.resolved_config(config.to_dict(), options.to_dict(), spec.observations.shape,
                                       spec.actions.shape[0], config.num_bins)
  # What epsilon means for this task under each exploration semantics (informational: derived, not compared).
  num_dims = int(spec.actions.shape[0])
  resolved["exploration"] = {
      mode: actors.exploration_summary(config.epsilon, num_dims, config.num_bins, mode, config.algorithm == "dqn")
      for mode in EXPLORATIONS}
  resolved["exploration"]["used"] = config.exploration
  return resolved


def start_run(config: DecQNConfig, options: RunOptions,
              spec: specs.EnvironmentSpec) -> Tuple[run_state.WorkdirLock, Optional[run_state.Checkpoint]]:
  """The workdir checks of run_state.start (ConfigError before anything is written), then config.json."""
  return run_state.start(options.workdir, resolved_config(config, options, spec),
                         run_state.learner_template(config, spec))


def workdir_paths(workdir: str) -> dict:
  return {name: os.path.join(workdir, name) for name in ("logs", "tensorboard", "checkpoints", "processes")}
