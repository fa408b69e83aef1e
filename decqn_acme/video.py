"""Videos of greedy episodes: offscreen frames from the physics (EGL), MP4 or GIF files, TensorBoard.

Rendering needs a MuJoCo physics under the environment's wrappers: dm_control tasks (`physics.render`), gymnasium
MuJoCo and MetaWorld tasks (a `mujoco.Renderer` on the env's model and data). Matrix games have nothing to show;
`check_renderable` says so before a run starts.
"""
import io
import os
from typing import Callable, Dict, List, Optional, Sequence

import dm_env
import numpy as np
from acme.utils.observers import EnvLoopObserver

from decqn_acme.errors import ConfigError

Frame = np.ndarray  # uint8 [height, width, 3]
RENDERABLE_SUITES = ("dmc", "gym", "metaworld")
HEIGHT, WIDTH, FPS = 240, 320, 30
# MetaWorld's own cameras frame the table; the free camera would look at the floor.
_PREFERRED_CAMERAS = ("corner", "track")


def check_renderable(env_name: str) -> None:
  suite = env_name.split(":", 1)[0]
  if suite not in RENDERABLE_SUITES:
    raise ConfigError(f"--video_every: '{suite}' tasks have no rendering; videos need one of the suites "
                      f"{', '.join(RENDERABLE_SUITES)}")


def _unwrapped(environment: dm_env.Environment) -> List[object]:
  """The environment and everything under it (Acme wrappers keep the inner one in `.environment`)."""
  chain = [environment]
  while hasattr(chain[-1], "environment") and chain[-1].environment is not chain[-1]:
    chain.append(chain[-1].environment)
  return chain


def make_renderer(environment: dm_env.Environment, height: int = HEIGHT,
                  width: int = WIDTH) -> Callable[[], Frame]:
  """A function returning the current frame of `environment`'s physics."""
  for layer in _unwrapped(environment):
    physics = getattr(layer, "physics", None)
    if physics is not None:  # dm_control
      camera = 2 if "quadruped" in type(getattr(layer, "task", None)).__module__ else 0
      return lambda: np.asarray(physics.render(height=height, width=width, camera_id=camera), np.uint8)
    gym_env = getattr(layer, "gym_env", None)
    if gym_env is not None:  # gymnasium MuJoCo / MetaWorld through gym_adapter
      return _mujoco_renderer(gym_env.unwrapped, height, width)
  raise ConfigError(f"cannot render {type(environment).__name__}: no MuJoCo physics under its wrappers")


def _mujoco_renderer(env, height: int, width: int) -> Callable[[], Frame]:
  import mujoco  # pylint: disable=g-import-not-at-top
  model, data = getattr(env, "model", None), getattr(env, "data", None)
  if model is None or data is None:
    raise ConfigError(f"cannot render {type(env).__name__}: it has no MuJoCo model/data")
  height, width = min(height, model.vis.global_.offheight), min(width, model.vis.global_.offwidth)
  renderer = mujoco.Renderer(model, height=height, width=width)
  names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
  camera = next((names.index(n) for n in _PREFERRED_CAMERAS if n in names), 0 if model.ncam else -1)

  def render() -> Frame:
    renderer.update_scene(data, camera=camera)
    return np.asarray(renderer.render(), np.uint8)

  return render


class FrameRecorder(EnvLoopObserver):
  """Collects one frame per step of the episodes it is enabled for (Acme EnvironmentLoop observer)."""

  def __init__(self, height: int = HEIGHT, width: int = WIDTH):
    self.enabled = False
    self.frames: List[Frame] = []
    self._size = (height, width)
    self._render: Optional[Callable[[], Frame]] = None
    self._rendered_env: Optional[dm_env.Environment] = None

  def _capture(self, env: dm_env.Environment) -> None:
    if not self.enabled:
      return
    if self._rendered_env is not env:
      self._render, self._rendered_env = make_renderer(env, *self._size), env
    self.frames.append(self._render())

  def observe_first(self, env: dm_env.Environment, timestep: dm_env.TimeStep) -> None:
    if self.enabled:
      self.frames = []
    self._capture(env)

  def observe(self, env: dm_env.Environment, timestep: dm_env.TimeStep, action: np.ndarray) -> None:
    self._capture(env)

  def get_metrics(self) -> Dict[str, float]:
    return {}


def write_video(frames: Sequence[Frame], path_without_extension: str, fps: int = FPS) -> str:
  """MP4 (H.264 through imageio-ffmpeg's bundled ffmpeg); GIF if no ffmpeg works. Returns the file written."""
  import imageio.v2 as imageio  # pylint: disable=g-import-not-at-top
  os.makedirs(os.path.dirname(path_without_extension) or ".", exist_ok=True)
  path = path_without_extension + ".mp4"
  try:
    imageio.mimwrite(path, list(frames), fps=fps, macro_block_size=8, quality=7)
    return path
  except Exception:  # pylint: disable=broad-except  (no usable ffmpeg: fall back to GIF)
    if os.path.exists(path):
      os.remove(path)
  path = path_without_extension + ".gif"
  with open(path, "wb") as f:
    f.write(encode_gif(frames, fps))
  return path


def encode_gif(frames: Sequence[Frame], fps: int = FPS, max_frames: int = 250, max_width: int = 160) -> bytes:
  """An animated GIF (every k-th frame, downscaled) small enough for TensorBoard and a README."""
  from PIL import Image  # pylint: disable=g-import-not-at-top
  stride = max(1, -(-len(frames) // max_frames))
  images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames[::stride]]
  if images[0].width > max_width:
    size = (max_width, round(images[0].height * max_width / images[0].width))
    images = [image.resize(size) for image in images]
  buffer = io.BytesIO()
  images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], loop=0,
                 duration=round(1000 * stride / fps))
  return buffer.getvalue()


def log_to_tensorboard(logdir: str, tag: str, frames: Sequence[Frame], step: int, fps: int = FPS) -> None:
  """An animated-GIF image summary: TensorBoard's image tab plays it."""
  import tensorflow as tf  # pylint: disable=g-import-not-at-top
  from PIL import Image  # pylint: disable=g-import-not-at-top
  gif = encode_gif(frames, fps)
  width, height = Image.open(io.BytesIO(gif)).size
  summary = tf.compat.v1.Summary(value=[tf.compat.v1.Summary.Value(tag=tag, image=tf.compat.v1.Summary.Image(
      height=height, width=width, colorspace=3, encoded_image_string=gif))])
  writer = tf.summary.create_file_writer(logdir)
  with writer.as_default():
    tf.summary.experimental.write_raw_pb(summary.SerializeToString(), step=step)
  writer.flush()
  writer.close()
