"""Greedy evaluation: N episodes with epsilon 0, logged as one row (mean and std of the return).

With a VideoOptions, the first episode of an evaluation every `every` actor steps is also filmed:
workdir/videos/eval_<actor steps>.mp4 and an animated image under TensorBoard's 'evaluator/video'.
"""
import dataclasses
import glob
import os
import re
from typing import Dict, Optional, Sequence

import dm_env
import numpy as np
from acme import core
from acme.environment_loop import EnvironmentLoop
from acme.utils import counting, loggers
from acme.utils.observers import EnvLoopObserver
from absl import logging

from decqn_acme import video as video_lib


@dataclasses.dataclass(frozen=True)
class VideoOptions:
  every: int  # actor steps between filmed evaluations
  directory: str  # workdir/videos
  tensorboard_dir: str  # workdir/tensorboard/evaluator

  @classmethod
  def for_workdir(cls, workdir: str, every: int) -> Optional["VideoOptions"]:
    if every <= 0:
      return None
    return cls(every, os.path.join(workdir, "videos"), os.path.join(workdir, "tensorboard", "evaluator"))

  def next_due(self) -> int:
    """The actor step of the next video: continues after the newest one already on disk (resumed runs)."""
    steps = [int(m.group(1)) for path in glob.glob(os.path.join(self.directory, "eval_*.*"))
             if (m := re.search(r"eval_(\d+)\.", os.path.basename(path)))]
    return (max(steps) // self.every + 1) * self.every if steps else 0


class Evaluator:
  """Runs `num_episodes` greedy episodes with Acme's EnvironmentLoop and logs their mean and std."""

  def __init__(self, environment: dm_env.Environment, actor: core.Actor, counter: counting.Counter,
               logger: loggers.Logger, num_episodes: int, observers: Sequence[EnvLoopObserver] = (),
               video: Optional[VideoOptions] = None):
    self._video = video
    self._recorder = video_lib.FrameRecorder() if video else None
    self._next_video = video.next_due() if video else None
    observers = [*observers, self._recorder] if self._recorder else list(observers)
    self._loop = EnvironmentLoop(environment, actor, counter=counting.Counter(), logger=loggers.NoOpLogger(),
                                 should_update=False, label="evaluator", observers=observers)
    self._actor = actor
    self._counter = counter
    self._logger = logger
    self._num_episodes = num_episodes

  def evaluate(self, actor_steps: Optional[int] = None) -> Dict[str, float]:
    self._actor.update(wait=True)  # evaluate the newest parameters
    counts = self._counter.get_counts()
    steps = actor_steps if actor_steps is not None else counts.get("actor_steps", 0)
    film = self._video is not None and steps >= self._next_video
    results = []
    for episode in range(self._num_episodes):
      if self._recorder is not None:
        self._recorder.enabled = film and episode == 0
      results.append(self._loop.run_episode())
    if film:
      self._save_video(steps)
    returns = np.array([float(r["episode_return"]) for r in results])
    row = {
        "actor_steps": steps,
        "learner_steps": counts.get("learner_steps", 0),
        "episode_return": float(returns.mean()),
        "episode_return_std": float(returns.std()),
        "episode_return_min": float(returns.min()),
        "episode_return_max": float(returns.max()),
        "episode_length": float(np.mean([r["episode_length"] for r in results])),
        "eval_episodes": len(results),
    }
    extra_keys = set(results[0]) - {"episode_return", "episode_length", "steps_per_second", "episodes", "steps"}
    for key in sorted(extra_keys):  # e.g. MetaWorld 'success' from an observer
      row[key] = float(np.mean([r[key] for r in results]))
    self._logger.write(row)
    return row

  def _save_video(self, steps: int) -> None:
    frames, self._recorder.frames, self._recorder.enabled = self._recorder.frames, [], False
    path = video_lib.write_video(frames, os.path.join(self._video.directory, f"eval_{steps:09d}"))
    video_lib.log_to_tensorboard(self._video.tensorboard_dir, "evaluator/video", frames, steps)
    self._next_video = (steps // self._video.every + 1) * self._video.every
    logging.info("video of a greedy episode at actor step %d: %s", steps, path)
