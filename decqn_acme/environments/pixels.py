"""dm_control tasks with pixel observations (`--env=dmc:TASK --obs=pixels`), as in the paper's pixel runs.

Observation: an 84x84 RGB render of the physics after every reset/step (camera 0; camera 2 for quadruped, as in
DrQ-v2), the last 3 frames concatenated along the channel axis, oldest first: uint8 [84, 84, 9] with channels
[frame t-2 RGB, frame t-1 RGB, frame t RGB]. On reset the stack is filled with copies of the first frame (DrQ-v2's
convention, rather than black frames). Action repeat 1: one environment step per agent step. Rewards and
discounts are float32. Rendering uses MUJOCO_GL (the package sets it to 'egl' unless already set).
"""
import collections
from typing import Optional

import dm_env
import numpy as np
from acme import specs
from acme.wrappers import base

HEIGHT = 84
WIDTH = 84
NUM_FRAMES = 3


def default_camera(domain: str) -> int:
  return 2 if domain == "quadruped" else 0


class PixelObservationWrapper(base.EnvironmentWrapper):
  """Replaces a dm_control environment's observation by a uint8 [height, width, 3] render of its physics."""

  def __init__(self, environment: dm_env.Environment, height: int = HEIGHT, width: int = WIDTH,
               camera_id: int = 0):
    super().__init__(environment)
    self._render_kwargs = dict(height=height, width=width, camera_id=camera_id)
    self._spec = specs.Array(shape=(height, width, 3), dtype=np.uint8, name="pixels")

  def _render(self, timestep: dm_env.TimeStep) -> dm_env.TimeStep:
    frame = self._environment.physics.render(**self._render_kwargs)
    return timestep._replace(observation=np.asarray(frame, dtype=np.uint8))

  def reset(self) -> dm_env.TimeStep:
    return self._render(self._environment.reset())

  def step(self, action) -> dm_env.TimeStep:
    return self._render(self._environment.step(action))

  def observation_spec(self):
    return self._spec


class ChannelFrameStackWrapper(base.EnvironmentWrapper):
  """Stacks the last `num_frames` [H, W, C] observations into [H, W, num_frames * C], oldest first."""

  def __init__(self, environment: dm_env.Environment, num_frames: int = NUM_FRAMES):
    super().__init__(environment)
    spec = environment.observation_spec()
    if len(spec.shape) != 3:
      raise ValueError(f"need [H, W, C] observations, got {spec}")
    self._num_frames = num_frames
    self._frames = collections.deque(maxlen=num_frames)
    height, width, channels = spec.shape
    self._spec = specs.Array(shape=(height, width, num_frames * channels), dtype=spec.dtype, name=spec.name)

  def _stacked(self, timestep: dm_env.TimeStep) -> dm_env.TimeStep:
    return timestep._replace(observation=np.concatenate(list(self._frames), axis=-1))

  def reset(self) -> dm_env.TimeStep:
    timestep = self._environment.reset()
    self._frames.clear()
    for _ in range(self._num_frames):
      self._frames.append(timestep.observation)
    return self._stacked(timestep)

  def step(self, action) -> dm_env.TimeStep:
    timestep = self._environment.step(action)
    if timestep.first():  # the inner environment reset itself (step after LAST)
      for _ in range(self._num_frames - 1):
        self._frames.append(timestep.observation)
    self._frames.append(timestep.observation)
    return self._stacked(timestep)

  def observation_spec(self):
    return self._spec


def make(domain: str, task: str, seed: int, height: int = HEIGHT, width: int = WIDTH,
         num_frames: int = NUM_FRAMES, camera_id: Optional[int] = None) -> dm_env.Environment:
  """A dm_control suite task with stacked uint8 pixel observations [height, width, 3 * num_frames]."""
  from acme import wrappers  # pylint: disable=g-import-not-at-top
  from dm_control import suite  # pylint: disable=g-import-not-at-top
  env = suite.load(domain, task, task_kwargs={"random": seed})
  env = PixelObservationWrapper(env, height=height, width=width,
                                camera_id=default_camera(domain) if camera_id is None else camera_id)
  env = ChannelFrameStackWrapper(env, num_frames=num_frames)
  return wrappers.SinglePrecisionWrapper(env)  # float64 reward/discount -> float32; uint8 pixels unchanged
