"""DecQN configuration: one dataclass with the paper's defaults (Table 'DecQN hyperparameters').

Every field is a command-line flag of `decqn-train` (see launch/flags.py). `validate()` turns an impossible
configuration into one `ConfigError` line that says what is wrong and what is allowed, before any process starts.
"""
import dataclasses
from typing import Any, Dict, Optional

from decqn_acme.errors import ConfigError

HEADS = ("scalar", "c51")
EXPLORATIONS = ("authors", "per_dimension")
MATMUL_DTYPES = ("float32", "bfloat16")
ALGORITHMS = ("decqn", "dqn")
AGGREGATIONS = ("mean", "sum", "none")
OBSERVATIONS = ("state", "pixels")


@dataclasses.dataclass
class DecQNConfig:
  """Hyperparameters of the agent and of the run (paper defaults for state-based control)."""

  # What to train on.
  env: str = "dmc:walker_walk"
  obs: str = "state"
  seed: int = 0
  num_steps: int = 1_000_000  # actor environment steps

  # Action discretization (3 = bang-off-bang for state; 2 = bang-bang for pixels).
  num_bins: int = 3

  # Network. The authors' code uses 512 hidden units for state (the paper's table says 500): see the README's
  # fidelity table.
  hidden_size: int = 512
  num_critics: int = 2
  head: str = "scalar"
  num_atoms: int = 51
  v_min: float = -150.0
  v_max: float = 150.0
  # Dtype of the networks' matmuls: "bfloat16" = bf16 inputs/weights, fp32 accumulation and master weights
  # (opt-in; see the README's speed section for when it pays).
  matmul_dtype: str = "float32"
  # Pixel encoder (DrQ-v2 conv stack + bottleneck).
  bottleneck_size: int = 100
  conv_channels: int = 32

  # Algorithm variants.
  algorithm: str = "decqn"  # "dqn" enumerates num_bins ** num_dims joint actions
  aggregation: str = "mean"  # "sum" = HGQN-style, "none" = BDQ-style independent per-dimension learning
  double_q: bool = True  # False = the paper's ablation as the authors ran it: ONE critic (see losses.py)
  prioritized: bool = True
  optimistic: bool = False  # only-increase updates (Lauer & Riedmiller), for the matrix games

  # Optimisation.
  learning_rate: float = 1e-4
  adam_eps: float = 1e-8
  batch_size: int = 256
  n_step: int = 3
  discount: float = 0.99
  huber_delta: float = 1.0
  max_gradient_norm: float = 40.0
  target_update_period: int = 100

  # Replay.
  max_replay_size: int = 1_000_000
  min_replay_size: int = 1_000
  samples_per_insert: float = 32.0  # = one SGD step of batch 256 every 8 environment steps
  samples_per_insert_tolerance: float = 0.1  # rate limiter error buffer, as a fraction of min_replay_size * spi
  importance_sampling_exponent: float = 0.2
  priority_exponent: float = 0.6
  prefetch_size: int = 4
  dataset_parallel_calls: int = 2  # Reverb sampling workers of the learner's dataset

  # Acting and evaluation.
  epsilon: float = 0.1
  # How epsilon becomes a behaviour policy (actors.exploration_rate): "authors" = the authors' code, whose
  # renormalised per-dimension distribution takes a random bin with probability (eps/D) / (1 - eps + eps/D);
  # "per_dimension" = the paper's text read literally, each dimension random with probability eps.
  exploration: str = "authors"
  eval_every: int = 10_000
  eval_episodes: int = 10
  variable_update_period: int = 100  # actor steps between parameter pulls (distributed actors)

  # Memory guard for `algorithm=dqn`: refuse output layers above this many parameters per critic.
  max_joint_output_params: int = 200_000_000

  def to_dict(self) -> Dict[str, Any]:
    return dataclasses.asdict(self)

  @classmethod
  def from_dict(cls, values: Dict[str, Any]) -> "DecQNConfig":
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
      raise ConfigError(f"unknown config keys {unknown}; allowed: {sorted(known)}")
    return cls(**values)

  def validate(self, num_action_dims: Optional[int] = None) -> "DecQNConfig":
    """Raises ConfigError on the first impossible setting; returns self so calls can be chained."""
    _one_of("head", self.head, HEADS)
    _one_of("algorithm", self.algorithm, ALGORITHMS)
    _one_of("aggregation", self.aggregation, AGGREGATIONS)
    _one_of("obs", self.obs, OBSERVATIONS)
    _one_of("exploration", self.exploration, EXPLORATIONS)
    _one_of("matmul_dtype", self.matmul_dtype, MATMUL_DTYPES)
    if self.optimistic and self.head == "c51":
      raise ConfigError("--optimistic is defined for the scalar head only (it clips the TD error at 0); the C51 "
                        "head has no TD error to clip: use --head=scalar or drop --optimistic")
    if not self.double_q and self.num_critics != 1:
      raise ConfigError(f"--nodouble_q is the paper's ablation as the authors ran it, a single critic; it cannot be "
                        f"combined with --num_critics={self.num_critics} (drop --num_critics)")
    if self.num_bins < 2:
      raise ConfigError(f"--num_bins={self.num_bins}: need at least 2 bins per dimension (2 = bang-bang, 3 = bang-off-bang)")
    for name in ("num_steps", "hidden_size", "num_critics", "batch_size", "n_step", "target_update_period",
                 "max_replay_size", "min_replay_size", "eval_every", "eval_episodes", "variable_update_period",
                 "prefetch_size", "dataset_parallel_calls", "bottleneck_size", "conv_channels"):
      if getattr(self, name) <= 0:
        raise ConfigError(f"--{name}={getattr(self, name)}: must be a positive integer")
    for name in ("learning_rate", "samples_per_insert", "max_gradient_norm", "huber_delta", "adam_eps"):
      if not getattr(self, name) > 0:
        raise ConfigError(f"--{name}={getattr(self, name)}: must be > 0")
    if self.head == "c51":
      if self.num_atoms < 2:
        raise ConfigError(f"--num_atoms={self.num_atoms}: the C51 head needs at least 2 atoms")
      if not self.v_min < self.v_max:
        raise ConfigError(f"--v_min={self.v_min} --v_max={self.v_max}: need v_min < v_max")
    if not 0.0 <= self.epsilon <= 1.0:
      raise ConfigError(f"--epsilon={self.epsilon}: must be in [0, 1]")
    if not 0.0 < self.discount <= 1.0:
      raise ConfigError(f"--discount={self.discount}: must be in (0, 1]")
    for name in ("importance_sampling_exponent", "priority_exponent"):
      if not 0.0 <= getattr(self, name) <= 1.0:
        raise ConfigError(f"--{name}={getattr(self, name)}: must be in [0, 1]")
    if self.samples_per_insert_tolerance <= 0:
      raise ConfigError(f"--samples_per_insert_tolerance={self.samples_per_insert_tolerance}: must be > 0")
    if self.min_replay_size > self.max_replay_size:
      raise ConfigError(f"--min_replay_size={self.min_replay_size} exceeds --max_replay_size={self.max_replay_size}")
    if self.batch_size > self.max_replay_size:
      raise ConfigError(f"--batch_size={self.batch_size} exceeds --max_replay_size={self.max_replay_size}")
    if num_action_dims is not None and self.algorithm == "dqn":
      self.check_joint_action_memory(num_action_dims)
    return self

  def check_joint_action_memory(self, num_action_dims: int) -> None:
    """The DQN baseline's output layer has hidden * bins**dims weights: refuse what cannot be allocated."""
    num_joint = self.num_bins ** num_action_dims
    per_atom = self.num_atoms if self.head == "c51" else 1
    params = (self.hidden_size + 1) * num_joint * per_atom
    if params > self.max_joint_output_params:
      gib = params * 4 * self.num_critics * 4 / 2**30  # float32; params, target, two Adam moments
      raise ConfigError(
          f"--algorithm=dqn on a {num_action_dims}-dim action space with {self.num_bins} bins enumerates "
          f"{self.num_bins}**{num_action_dims} = {num_joint:.3g} joint actions: the output layer alone needs "
          f"{params:.3g} parameters per critic (~{gib:.3g} GiB with target and Adam state), above the limit of "
          f"{self.max_joint_output_params:.3g}; use --algorithm=decqn, fewer --num_bins, or raise "
          f"--max_joint_output_params")


def _one_of(name: str, value: str, allowed) -> None:
  if value not in allowed:
    raise ConfigError(f"--{name}={value!r} is not supported; allowed: {', '.join(allowed)}")
