"""Videos: frames from every renderable suite, MP4/GIF files, the evaluator's --video_every, decqn-video."""
import glob
import io
import os
import pathlib
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from acme.environment_loop import EnvironmentLoop
from PIL import Image

from decqn_acme import environments, video
from decqn_acme.environments import EnvironmentOptions
from decqn_acme.errors import ConfigError
from tests.test_suites_e2e import TRAIN_RUNS as E2E_RUNS
from acme import core

class _RandomBins(core.Actor):
  """Uniformly random bins per dimension (the discretized environments' action)."""

  def __init__(self, spec, seed: int):
    self._spec, self._rng = spec, np.random.default_rng(seed)

  def select_action(self, observation):
    return self._rng.integers(self._spec.minimum, self._spec.maximum + 1, self._spec.shape).astype(self._spec.dtype)

  def observe_first(self, timestep):
    pass

  def observe(self, action, next_timestep):
    pass

  def update(self, wait: bool = False):
    pass


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize("name", ["dmc:cartpole_swingup", "gym:HalfCheetah-v5", "metaworld:reach-v3"])
def test_every_renderable_suite_gives_moving_rgb_frames(name):
  env = environments.make_environment(name, seed=0, num_bins=3, options=EnvironmentOptions())
  env.reset()
  render = video.make_renderer(env, 48, 64)
  first = render()
  for _ in range(20):
    env.step(np.full(env.action_spec().shape, env.action_spec().maximum, env.action_spec().dtype))
  last = render()
  assert first.shape == last.shape == (48, 64, 3) and first.dtype == np.uint8
  assert first.std() > 0, "a blank frame: offscreen rendering did not draw anything"
  assert np.abs(first.astype(int) - last).sum() > 0, "the frame did not change while the physics moved"


def test_matrix_games_are_refused_with_the_allowed_suites():
  with pytest.raises(ConfigError, match="'matrix' tasks have no rendering.*dmc, gym, metaworld"):
    video.check_renderable("matrix:two_step")


def test_recorder_films_only_enabled_episodes_and_files_decode(tmp_path):
  env = environments.make_environment("dmc:cartpole_balance", seed=0, num_bins=3, options=EnvironmentOptions())
  recorder = video.FrameRecorder(height=32, width=48)
  loop = EnvironmentLoop(env, _RandomBins(env.action_spec(), seed=0), should_update=False, observers=[recorder])
  loop.run_episode()
  assert recorder.frames == [], "a disabled recorder must not render"
  recorder.enabled = True
  result = loop.run_episode()
  assert len(recorder.frames) == int(result["episode_length"]) + 1  # the first observation and every step
  path = video.write_video(recorder.frames, str(tmp_path / "episode"))
  assert path.endswith(".mp4")
  decoded = imageio.mimread(path, memtest=False)
  assert len(decoded) == len(recorder.frames) and decoded[0].shape == (32, 48, 3)
  gif = Image.open(io.BytesIO(video.encode_gif(recorder.frames, max_frames=100)))
  assert 50 <= gif.n_frames <= 100  # every k-th frame, at most max_frames


def _run(module, args, **env):
  return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True,
                        timeout=600, env=dict(os.environ, JAX_PLATFORMS="cpu", **env))


# The gym suite's end-to-end run of tests/test_suites_e2e.py (trained once, in the background batch of
# tests/conftest.py): 100-step episodes keep the films short; the single-process loop ends on an episode boundary
# (300 steps); --video_every=250 films the evaluations at 0 and 300.
TRAIN_RUNS = {"e2e_gym_halfcheetah": E2E_RUNS["e2e_gym_halfcheetah"]}
assert {"--max_episode_steps=100", "--num_steps=300", "--video_every=250"} <= set(E2E_RUNS["e2e_gym_halfcheetah"])


@pytest.mark.train_runs("e2e_gym_halfcheetah")
def test_video_every_films_evaluations_and_decqn_video_films_the_checkpoint(tmp_path, train_runs):
  result = train_runs.get("e2e_gym_halfcheetah")
  assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
  workdir = pathlib.Path(result.workdir)
  videos = sorted(os.path.basename(p) for p in glob.glob(str(workdir / "videos" / "*")))
  assert videos == ["eval_000000000.mp4", "eval_000000300.mp4"], videos
  assert len(imageio.mimread(str(workdir / "videos" / videos[-1]), memtest=False)) == 101

  import tensorflow as tf  # pylint: disable=g-import-not-at-top
  tags = [(value.tag, event.step) for path in glob.glob(str(workdir / "tensorboard" / "evaluator" / "*"))
          for event in tf.compat.v1.train.summary_iterator(path) for value in event.summary.value
          if value.HasField("image")]
  assert sorted(tags) == [("evaluator/video", 0), ("evaluator/video", 300)], tags

  home = tmp_path / "home"
  home.mkdir()
  result = _run("launch.video", [f"--workdir={workdir}", "--gif"], HOME=str(home))
  assert result.returncode == 0, result.stderr[-3000:]
  assert not (home / "acme").exists()  # no stray Acme default-logger CSVs in the user's home
  assert "return" in result.stdout
  assert os.path.exists(workdir / "videos" / "policy_000000300.mp4")
  assert Image.open(workdir / "videos" / "policy_000000300.gif").n_frames > 10

  result = _run("launch.video", [f"--workdir={tmp_path / 'nothing'}"])
  assert result.returncode == 2
  assert [line for line in result.stderr.splitlines() if line.startswith("decqn-video: error:")] == [
      f"decqn-video: error: --workdir={tmp_path / 'nothing'}: no config.json; pass the directory a decqn-train run "
      "wrote"]
