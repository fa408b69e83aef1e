"""Suite defaults: the paper's settings that depend on the task, applied only to flags the user did not set.

One place for `decqn-train` (launch/flags.py) and the figure sweeps (experiments/spec.py), so a figure config and
the command line always resolve a task to the same agent configuration.
"""
from typing import AbstractSet, Any, Dict, Mapping, Optional

from decqn_acme import environments
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.errors import ConfigError

# Bins per task where the paper's task table fixes them (dim(A) = bins ** agents): the two-step game has 2 x 2
# joint actions (dim(A) = 4); the penalty and climbing games 3 x 3 (dim(A) = 9, the global default of 3).
TASK_BINS = {"matrix:two_step": 2}

# The C51 support covers this multiple of the largest discounted return a task can produce (x1.5 = the +-150 the
# project always used on dm_control, whose returns stay within [0, 100] at discount 0.99).
SUPPORT_MARGIN = 1.5


def suite_defaults(env: str, obs: str) -> Dict[str, Any]:
  """Paper defaults that differ by setting (pixels: 2 bins, hidden 1024; matrix games: n-step 1, epsilon 0.5)."""
  defaults: Dict[str, Any] = {}
  if obs == "pixels":
    defaults.update(num_bins=2, hidden_size=1024)
  if env.startswith("matrix:"):
    defaults.update(n_step=1, epsilon=0.5)
  if env in TASK_BINS:
    defaults.update(num_bins=TASK_BINS[env])
  return defaults


def c51_support(env: str, discount: float, options: Optional[environments.EnvironmentOptions] = None) -> Optional[float]:
  """Half-width of a C51 support that holds every return of `env`, or None where rewards are unbounded (gym).

  max |return| = max |reward| * sum_{k < T} discount^k for episodes of T steps (the suite says both).
  """
  scale = environments.reward_scale(env, options)
  if scale is None:
    return None
  max_abs_reward, episode_steps = scale
  horizon = episode_steps if discount == 1.0 else (1.0 - discount ** episode_steps) / (1.0 - discount)
  return SUPPORT_MARGIN * max_abs_reward * horizon


def resolve(values: Mapping[str, Any], explicit: AbstractSet[str],
            options: Optional[environments.EnvironmentOptions] = None) -> DecQNConfig:
  """The DecQNConfig for `values` (DecQNConfig fields), where only the names in `explicit` were set by the user.

  Order: suite defaults, then what follows from them (`--nodouble_q` = one critic; a C51 support that holds the
  task's returns). A C51 run on a suite without a reward bound needs --v_min/--v_max (ConfigError otherwise).
  """
  resolved = dict(values)
  resolved.setdefault("env", DecQNConfig.env)

  def default(name: str, value: Any) -> None:
    if name not in explicit:
      resolved[name] = value

  for name, value in suite_defaults(resolved["env"], resolved.get("obs", "state")).items():
    default(name, value)
  if not resolved.get("double_q", True):
    default("num_critics", 1)  # the authors' use_double_q=False: the network returns one critic twice
  if resolved.get("head") == "c51" and not {"v_min", "v_max"} <= set(explicit):
    half_width = c51_support(resolved["env"], resolved.get("discount", DecQNConfig.discount), options)
    if half_width is None:
      raise ConfigError(f"--head=c51 on {resolved['env']}: this suite's rewards have no known bound, so no C51 "
                        "support can be derived; set both --v_min and --v_max")
    default("v_min", -half_width)
    default("v_max", half_width)
  return DecQNConfig(**resolved)
