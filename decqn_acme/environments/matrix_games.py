"""Cooperative matrix games of the paper (`matrix:two_step`, `matrix:penalty`, `matrix:climbing` and variants).

Each agent is one action dimension with continuous actions in [-1, 1]; the project's discretization then gives the
agents' choices: 3 bins = {-1, 0, +1} (the rows/columns of the 3x3 games), 2 bins = {-1, +1} (two-step game A/B).
An action value maps to a payoff row/column by the nearest of {-1, 0, +1} (ties go to the lower value), and in the
two-step game value < 0 is A and value >= 0 is B. Payoffs are indexed payoff[agent 1, agent 2], e.g. for climbing
payoff(-1, -1) = 11. The seed is accepted but unused: every game here is deterministic.

Games (decqn-facts.md; Claus & Boutilier 1998, Rashid et al. 2018):

  penalty (k <= 0, default -100)     climbing
            -1   0   +1                        -1    0   +1
      -1    10   0    k                  -1    11  -30    0
       0     0   2    0                   0   -30    7    6
      +1     k   0   10                  +1     0    0    5

  two_step: state 1 --(agent 1: A)--> state 2A, every payoff 7
                    --(agent 1: B)--> state 2B, payoffs [[0, 1], [1, 8]] (A/B x A/B); optimal return 8.
            Step 1 gives reward 0; step 2 gives the payoff and terminates (discount 0). Observation: one-hot of
            the 3 states (1, 2A, 2B); the terminal observation is all zeros.

Variants of penalty / climbing (`variant=`, or in the task name: `penalty_1kstep`, `climbing_1kstep_state`):

  1step (default): one step per episode; observation the constant [1.0]; reward payoff(a1, a2); the episode
      terminates (discount 0) after the step.
  1kstep: a point mass with observation (x, y, vx, vy), starting at rest at the origin. Agent j accelerates
      along axis j (semi-implicit Euler, DT = 0.1):
          v' = clip(v + DT * a, -1, 1);   p' = clip(p + DT * v', -1, 1)
      (a = the action clipped to [-1, 1]; at the wall the position stops, the velocity is kept).
      Discount 1; after 1000 steps the episode ends by truncation (discount 1) and the next step resets.
      reward_space='action' (default): reward = payoff(a1, a2) of the actions of that step.
      reward_space='state': reward = payoff(sign(vx'), sign(vy')) of the new velocity, where a component with
          |v| < DEAD_ZONE = 0.05 counts as 0; with DT = 0.1 one step of acceleration from rest leaves the dead
          zone, one step of opposite acceleration brings it back to 0.
"""
from typing import Optional, Tuple

import dm_env
import numpy as np
from acme import specs

from decqn_acme.environments import check_unused_options
from decqn_acme.errors import ConfigError

GAMES = ("two_step", "penalty", "climbing")
VARIANTS = ("1step", "1kstep")
REWARD_SPACES = ("action", "state")
ACCELERATIONS = np.array([-1.0, 0.0, 1.0])
DEFAULT_K = -100.0
DT = 0.1
DEAD_ZONE = 0.05
EPISODE_STEPS_1K = 1000

CLIMBING = np.array([[11.0, -30.0, 0.0],
                     [-30.0, 7.0, 6.0],
                     [0.0, 0.0, 5.0]])
TWO_STEP_2A = np.full((2, 2), 7.0)
TWO_STEP_2B = np.array([[0.0, 1.0],
                        [1.0, 8.0]])


def penalty_matrix(k: float = DEFAULT_K) -> np.ndarray:
  return np.array([[10.0, 0.0, k],
                   [0.0, 2.0, 0.0],
                   [k, 0.0, 10.0]])


def task_names() -> Tuple[str, ...]:
  names = ["two_step"]
  for game in ("penalty", "climbing"):
    names += [game, f"{game}_1step", f"{game}_1kstep", f"{game}_1kstep_state"]
  return tuple(names)


def action_index(value: float) -> int:
  """Row/column of a payoff matrix: the nearest of {-1, 0, +1} (ties to the lower)."""
  return int(np.argmin(np.abs(ACCELERATIONS - float(value))))


def two_step_index(value: float) -> int:
  """0 = A for value < 0, 1 = B for value >= 0."""
  return 0 if float(value) < 0 else 1


def velocity_index(velocity: float) -> int:
  """Row/column for the state-space reward: sign of the velocity with a dead zone."""
  if abs(velocity) < DEAD_ZONE:
    return 1
  return 2 if velocity > 0 else 0


def _action_spec() -> specs.BoundedArray:
  return specs.BoundedArray(shape=(2,), dtype=np.float32, minimum=-1.0, maximum=1.0, name="action")


def _timestep(step_type, reward, discount, observation) -> dm_env.TimeStep:
  return dm_env.TimeStep(step_type, None if reward is None else np.float32(reward),
                         None if discount is None else np.float32(discount), observation.astype(np.float32))


class _Game(dm_env.Environment):
  """Shared specs and the dm_env reset-after-LAST contract."""

  _observation_size: int

  def __init__(self):
    self._reset_next_step = True

  def observation_spec(self):
    return specs.Array(shape=(self._observation_size,), dtype=np.float32, name="observation")

  def action_spec(self):
    return _action_spec()

  def reward_spec(self):
    return specs.Array(shape=(), dtype=np.float32, name="reward")

  def discount_spec(self):
    return specs.BoundedArray(shape=(), dtype=np.float32, minimum=0.0, maximum=1.0, name="discount")

  def reset(self) -> dm_env.TimeStep:
    self._reset_next_step = False
    return _timestep(dm_env.StepType.FIRST, None, None, self._reset())

  def step(self, action) -> dm_env.TimeStep:
    if self._reset_next_step:
      return self.reset()
    action = np.asarray(action, dtype=np.float64).reshape(2)
    timestep = self._step(action)
    self._reset_next_step = timestep.last()
    return timestep

  def _reset(self) -> np.ndarray:
    raise NotImplementedError

  def _step(self, action: np.ndarray) -> dm_env.TimeStep:
    raise NotImplementedError


class OneStepMatrixGame(_Game):
  """Reset after every step: reward = payoff(a1, a2), then termination."""

  _observation_size = 1

  def __init__(self, payoff: np.ndarray):
    super().__init__()
    self.payoff = np.asarray(payoff, dtype=np.float64)

  def _reset(self) -> np.ndarray:
    return np.ones(1)

  def _step(self, action: np.ndarray) -> dm_env.TimeStep:
    reward = self.payoff[action_index(action[0]), action_index(action[1])]
    return _timestep(dm_env.StepType.LAST, reward, 0.0, np.ones(1))


class TwoStepGame(_Game):
  """Rashid et al. (2018)'s two-step game; `state` is 0 (state 1), 1 (2A) or 2 (2B)."""

  _observation_size = 3

  def __init__(self):
    super().__init__()
    self.state = 0

  def _observation(self) -> np.ndarray:
    return np.eye(3)[self.state]

  def _reset(self) -> np.ndarray:
    self.state = 0
    return self._observation()

  def _step(self, action: np.ndarray) -> dm_env.TimeStep:
    if self.state == 0:
      self.state = 1 + two_step_index(action[0])
      return _timestep(dm_env.StepType.MID, 0.0, 1.0, self._observation())
    payoff = TWO_STEP_2A if self.state == 1 else TWO_STEP_2B
    reward = payoff[two_step_index(action[0]), two_step_index(action[1])]
    return _timestep(dm_env.StepType.LAST, reward, 0.0, np.zeros(3))


class PointMassMatrixGame(_Game):
  """The 1K-step variant: the agents accelerate a point mass; `state` = (x, y, vx, vy)."""

  _observation_size = 4

  def __init__(self, payoff: np.ndarray, reward_space: str = "action", episode_steps: int = EPISODE_STEPS_1K):
    super().__init__()
    self.payoff = np.asarray(payoff, dtype=np.float64)
    self.reward_space = reward_space
    self.episode_steps = episode_steps
    self.state = np.zeros(4)
    self.t = 0

  def _reset(self) -> np.ndarray:
    self.state = np.zeros(4)
    self.t = 0
    return self.state.copy()

  def _step(self, action: np.ndarray) -> dm_env.TimeStep:
    acceleration = np.clip(action, -1.0, 1.0)
    velocity = np.clip(self.state[2:] + DT * acceleration, -1.0, 1.0)
    position = np.clip(self.state[:2] + DT * velocity, -1.0, 1.0)
    self.state = np.concatenate([position, velocity])
    self.t += 1
    if self.reward_space == "action":
      reward = self.payoff[action_index(acceleration[0]), action_index(acceleration[1])]
    else:
      reward = self.payoff[velocity_index(velocity[0]), velocity_index(velocity[1])]
    step_type = dm_env.StepType.LAST if self.t >= self.episode_steps else dm_env.StepType.MID
    return _timestep(step_type, reward, 1.0, self.state.copy())


def _parse_task(task: str) -> Tuple[str, Optional[str], Optional[str]]:
  """'climbing_1kstep_state' -> ('climbing', '1kstep', 'state')."""
  if task not in task_names():
    raise ConfigError(f"unknown matrix task {task!r}; allowed: {', '.join(task_names())}")
  parts = task.split("_")
  if task == "two_step":
    return task, None, None
  game = parts[0]
  variant = parts[1] if len(parts) > 1 else None
  reward_space = parts[2] if len(parts) > 2 else None
  return game, variant, reward_space


def _merge(what: str, from_name: Optional[str], from_option: Optional[str], task: str) -> Optional[str]:
  if from_name is not None and from_option is not None and from_name != from_option:
    raise ConfigError(f"matrix:{task} has {what} {from_name!r} in its name but {what}={from_option!r} was given")
  return from_option if from_option is not None else from_name


def reward_scale(task: str, variant: Optional[str] = None, k: Optional[float] = None,
                 reward_space: Optional[str] = None, **unused) -> Tuple[float, int]:
  """Largest |payoff| and episode length: two-step 8 over 2 steps, 1-step games 1 step, 1K-step games 1000."""
  del reward_space, unused
  game, name_variant, _ = _parse_task(task)
  if game == "two_step":
    return float(max(TWO_STEP_2A.max(), TWO_STEP_2B.max())), 2
  payoff = penalty_matrix(DEFAULT_K if k is None else float(k)) if game == "penalty" else CLIMBING
  steps = EPISODE_STEPS_1K if (variant or name_variant) == "1kstep" else 1
  return float(np.abs(payoff).max()), steps


def make(task: str, seed: int, obs: str = "state", variant: Optional[str] = None, k: Optional[float] = None,
         reward_space: Optional[str] = None, **unused) -> dm_env.Environment:
  """Builds a matrix game; see the module docstring for `variant`, `k` (penalty only) and `reward_space`."""
  del seed  # deterministic games
  check_unused_options("matrix", unused)
  if obs != "state":
    raise ConfigError(f"--obs={obs!r}: the matrix suite has state observations only")
  game, name_variant, name_reward_space = _parse_task(task)
  if game == "two_step":
    given = {"variant": variant, "k": k, "reward_space": reward_space}
    if any(value is not None for value in given.values()):
      shown = ", ".join(f"{key}={value!r}" for key, value in given.items() if value is not None)
      raise ConfigError(f"{shown}: matrix:two_step has no variants, penalty cost or reward space; leave them unset")
    return TwoStepGame()

  variant = _merge("variant", name_variant, variant, task) or "1step"
  reward_space = _merge("reward_space", name_reward_space, reward_space, task) or "action"
  if variant not in VARIANTS:
    raise ConfigError(f"variant={variant!r}: allowed variants: {', '.join(VARIANTS)}")
  if reward_space not in REWARD_SPACES:
    raise ConfigError(f"reward_space={reward_space!r}: allowed: {', '.join(REWARD_SPACES)}")
  if reward_space == "state" and variant != "1kstep":
    raise ConfigError("reward_space='state' needs variant='1kstep' (the 1-step game has no state)")
  if game == "penalty":
    k = DEFAULT_K if k is None else float(k)
    if k > 0:
      raise ConfigError(f"k={k}: the penalty game's cost must be <= 0")
    payoff = penalty_matrix(k)
  else:
    if k is not None:
      raise ConfigError(f"k={k!r}: the penalty cost k applies to matrix:penalty only, not {game}")
    payoff = CLIMBING
  if variant == "1step":
    return OneStepMatrixGame(payoff)
  return PointMassMatrixGame(payoff, reward_space=reward_space)
