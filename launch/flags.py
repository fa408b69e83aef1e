"""absl flags of `decqn-train`: one flag per DecQNConfig field (paper defaults) plus run and environment flags.

Suite defaults (pixels: 2 bins, hidden 1024; matrix games: n-step 1, epsilon 0.5) apply only to flags the user did
not set explicitly.
"""
import dataclasses
import os
from typing import Any, Dict, Tuple

from absl import flags

from decqn_acme import defaults
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.environments import EnvironmentOptions

_HELP = {
    "env": "SUITE:TASK, e.g. dmc:walker_walk.",
    "obs": "state | pixels.",
    "num_steps": "Actor environment steps to train for.",
    "num_bins": "Discrete values per action dimension, bounds included (2 bang-bang, 3 bang-off-bang).",
    "head": "scalar | c51.",
    "algorithm": "decqn | dqn (joint-action baseline).",
    "aggregation": "mean (DecQN) | sum (HGQN) | none (BDQ-style).",
    "eval_every": "Actor steps between greedy evaluations.",
    "eval_episodes": "Greedy episodes per evaluation.",
    "epsilon": "Exploration epsilon (paper: 0.1; matrix games 0.5); --exploration says how it is applied.",
    "exploration": "authors (the authors' code: per-dimension random rate (eps/D)/(1-eps+eps/D); joint "
                   "epsilon-greedy for --algorithm=dqn) | per_dimension (each dimension random with prob. eps).",
    "double_q": "Two critics, each selecting its own next action, evaluated on the target critics' average; "
                "--nodouble_q = the paper's ablation as the authors ran it: one critic.",
    "samples_per_insert": "Replay samples per inserted transition (32 at batch 256 = one SGD step per 8 env steps).",
    "variable_update_period": "Actor steps between parameter pulls from the learner.",
}

_CONFIG_FIELDS = dataclasses.fields(DecQNConfig)


def _define_config_flags() -> None:
  for field in _CONFIG_FIELDS:
    help_text = _HELP.get(field.name, f"{field.name.replace('_', ' ')} (paper default {field.default}).")
    if field.type in (bool, "bool"):
      flags.DEFINE_boolean(field.name, field.default, help_text)
    elif field.type in (int, "int"):
      flags.DEFINE_integer(field.name, field.default, help_text)
    elif field.type in (float, "float"):
      flags.DEFINE_float(field.name, field.default, help_text)
    else:
      flags.DEFINE_string(field.name, field.default, help_text)


_define_config_flags()
flags.DEFINE_string("workdir", None, "Run directory (config.json, logs/, tensorboard/, checkpoints/). "
                    "Default: runs/<suite>_<task>/seed<seed>.")
flags.DEFINE_string("launch", "single", "single | local_mp | local_mt | test_mt | test_mp | local_docker | vertex_ai.")
flags.DEFINE_integer("num_actors", 2, "Actor processes of a distributed launch.")
flags.DEFINE_float("obs_noise", 0.0, "Std of additive Gaussian observation noise.")
flags.DEFINE_float("reward_noise", 0.0, "Std of additive Gaussian reward noise.")
flags.DEFINE_string("variant", None, "Matrix games: 1step | 1kstep (penalty, climbing).")
flags.DEFINE_float("k", None, "Matrix games: the penalty game's cost k <= 0 (default -100).")
flags.DEFINE_string("reward_space", None, "Matrix games, 1kstep: action | state.")
flags.DEFINE_integer("max_episode_steps", None, "gym / metaworld: episode length override.")
flags.DEFINE_float("checkpoint_every_seconds", 300.0, "Seconds between checkpoints.")
flags.DEFINE_float("progress_every_seconds", 5.0, "Seconds between terminal progress lines.")
flags.DEFINE_float("learner_log_every_seconds", 10.0, "Seconds between learner CSV/TensorBoard rows.")
flags.DEFINE_integer("video_every", 0, "Actor steps between videos of a greedy evaluation episode (workdir/videos/ "
                     "and TensorBoard); 0 = no videos.")

FLAGS = flags.FLAGS


@dataclasses.dataclass(frozen=True)
class RunOptions:
  workdir: str
  launch: str
  num_actors: int
  env_options: EnvironmentOptions
  checkpoint_every_seconds: float
  progress_every_seconds: float
  learner_log_every_seconds: float
  video_every: int = 0

  def to_dict(self) -> Dict[str, Any]:
    d = dataclasses.asdict(self)
    d["env_options"] = dataclasses.asdict(self.env_options)
    return d


def _env_options(obs: str) -> EnvironmentOptions:
  return EnvironmentOptions.create(obs=obs, obs_noise=FLAGS.obs_noise, reward_noise=FLAGS.reward_noise,
                                   variant=FLAGS.variant, k=FLAGS.k, reward_space=FLAGS.reward_space,
                                   max_episode_steps=FLAGS.max_episode_steps)


def config_from_flags() -> DecQNConfig:
  values = {f.name: FLAGS[f.name].value for f in _CONFIG_FIELDS}
  explicit = {f.name for f in _CONFIG_FIELDS if FLAGS[f.name].present}
  return defaults.resolve(values, explicit, _env_options(values["obs"]))


def run_options_from_flags(config: DecQNConfig) -> RunOptions:
  workdir = FLAGS.workdir or os.path.join("runs", config.env.replace(":", "_"), f"seed{config.seed}")
  env_options = _env_options(config.obs)
  return RunOptions(workdir=os.path.abspath(workdir), launch=FLAGS.launch, num_actors=FLAGS.num_actors, env_options=env_options,
                    checkpoint_every_seconds=FLAGS.checkpoint_every_seconds,
                    progress_every_seconds=FLAGS.progress_every_seconds,
                    learner_log_every_seconds=FLAGS.learner_log_every_seconds, video_every=FLAGS.video_every)


def from_flags() -> Tuple[DecQNConfig, RunOptions]:
  config = config_from_flags()
  return config, run_options_from_flags(config)
