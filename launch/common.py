"""Shared wiring for every launch type: environment factories, validation before start, the workdir layout."""
import dataclasses
import functools
import json
import os
from typing import Callable

import dm_env
from acme import specs

from decqn_acme import environments
from decqn_acme import video
from decqn_acme.environments import memory
from decqn_acme.agents.decqn.config import DecQNConfig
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
  memory.check_replay_fits(spec.observations, config.max_replay_size, config.n_step)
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


def write_config(config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec) -> str:
  os.makedirs(options.workdir, exist_ok=True)
  path = os.path.join(options.workdir, "config.json")
  resolved = {
      "agent": config.to_dict(),
      "run": options.to_dict(),
      "environment": {"observation_shape": list(spec.observations.shape),
                      "num_action_dims": int(spec.actions.shape[0]), "num_bins": config.num_bins},
  }
  with open(path + ".tmp", "w") as f:
    json.dump(resolved, f, indent=2, sort_keys=True)
  os.replace(path + ".tmp", path)
  return path


def workdir_paths(workdir: str) -> dict:
  return {name: os.path.join(workdir, name) for name in ("logs", "tensorboard", "checkpoints", "processes")}
