"""The schema of a paper-figure experiment and the paper's environment table.

A `Figure` is a grid of runs: every task x every variant x seeds 0..seeds-1, where

  * `tasks`    maps an `--env` name to its training budget in actor environment steps (the paper's Table
               "Description of benchmark environments", reproduced below as STATE_STEPS / PIXEL_STEPS / ...);
  * `variants` maps a label (also a directory name) to the decqn-train flags that make it that variant;
  * `common_flags` apply to every run, `task_flags[task]` to every run of one task.

A run's flags are merged common_flags < task_flags[task] < variants[label] (later wins); the sweep itself sets
--env, --seed, --num_steps, --workdir and --launch, so a figure may not set those (`RESERVED_FLAGS`).

Two optional refinements keep grids honest without doubling them:

  * `variant_tasks[label]` restricts a variant to some of the tasks (e.g. optimistic updates only on the
    1K-step matrix games, as in the paper);
  * runs the paper reports as a memory error (DQN enumerating num_bins ** dims joint actions) are *predicted* by
    `expected_error()` from ACTION_DIMS and DecQNConfig.check_joint_action_memory; the sweep still launches them
    (they fail in seconds, before anything is written) and reports them as `memory-error`, not as failures.
"""
import dataclasses
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

# Flags every run gets from the sweep, never from a figure.
RESERVED_FLAGS = ("env", "seed", "num_steps", "workdir", "launch")

# --- The paper's environment table (Appendix "Environments"): training steps per task. ----------------------
STATE_STEPS: Dict[str, int] = {
    "dmc:cartpole_swingup": 1_000_000,
    "dmc:cartpole_swingup_sparse": 2_000_000,
    "dmc:cheetah_run": 3_000_000,
    "dmc:dog_run": 5_000_000,
    "dmc:dog_trot": 5_000_000,
    "dmc:dog_walk": 5_000_000,
    "dmc:finger_spin": 2_000_000,
    "dmc:finger_turn_hard": 2_000_000,
    "dmc:humanoid_run": 30_000_000,
    "dmc:humanoid_stand": 10_000_000,
    "dmc:humanoid_walk": 20_000_000,
    "dmc:quadruped_run": 5_000_000,
    "dmc:reacher_hard": 2_000_000,
    "dmc:walker_run": 3_000_000,
    "dmc:walker_walk": 1_000_000,
}
PIXEL_STEPS: Dict[str, int] = {
    "dmc:ball_in_cup_catch": 1_000_000,
    "dmc:cartpole_swingup": 1_000_000,
    "dmc:cartpole_swingup_sparse": 1_000_000,
    "dmc:cheetah_run": 1_000_000,
    "dmc:finger_spin": 1_000_000,
    "dmc:finger_turn_hard": 1_000_000,
    "dmc:humanoid_walk": 30_000_000,
    "dmc:quadruped_run": 10_000_000,
    "dmc:reacher_hard": 1_000_000,
    "dmc:walker_walk": 1_000_000,
}
METAWORLD_STEPS: Dict[str, int] = {
    "metaworld:assembly-v3": 2_000_000,
    "metaworld:door-open-v3": 2_000_000,
    "metaworld:drawer-open-v3": 2_000_000,
    "metaworld:hammer-v3": 2_000_000,
    "metaworld:pick-place-v3": 2_000_000,
}
MATRIX_STEPS: Dict[str, int] = {  # two-step 6e4, penalty and climbing 2e5, for every variant of a game
    "matrix:two_step": 60_000,
    "matrix:penalty_1step": 200_000,
    "matrix:penalty_1kstep": 200_000,
    "matrix:climbing_1step": 200_000,
    "matrix:climbing_1kstep": 200_000,
    "matrix:climbing_1kstep_state": 200_000,
}

# dim(A) of the paper's table (tests check these against the real environments).
ACTION_DIMS: Dict[str, int] = {
    "dmc:ball_in_cup_catch": 2, "dmc:cartpole_swingup": 1, "dmc:cartpole_swingup_sparse": 1,
    "dmc:cheetah_run": 6, "dmc:dog_run": 38, "dmc:dog_trot": 38, "dmc:dog_walk": 38, "dmc:finger_spin": 2,
    "dmc:finger_turn_hard": 2, "dmc:humanoid_run": 21, "dmc:humanoid_stand": 21, "dmc:humanoid_walk": 21,
    "dmc:quadruped_run": 12, "dmc:reacher_hard": 2, "dmc:walker_run": 6, "dmc:walker_walk": 6,
    **{task: 4 for task in METAWORLD_STEPS}, **{task: 2 for task in MATRIX_STEPS},
}

# The tasks the ablation figures use (their images are not in the paper source; the text names Walker Walk,
# Quadruped Run and Humanoid Walk): 1 -> 21 action dimensions, all within the paper's table.
SELECTION: Tuple[str, ...] = ("dmc:cartpole_swingup", "dmc:walker_walk", "dmc:cheetah_run", "dmc:quadruped_run",
                              "dmc:humanoid_walk")


def steps_for(names: Sequence[str], table: Mapping[str, int] = STATE_STEPS) -> Dict[str, int]:
  """{task: paper steps} for `names`, in that order (KeyError on a task the table does not list)."""
  return {name: table[name] for name in names}


def task_dirname(task: str) -> str:
  """'dmc:walker_walk' -> 'dmc_walker_walk' (the same convention as decqn-train's default workdir)."""
  return task.replace(":", "_").replace("/", "_")


def render_flag(name: str, value: Any) -> str:
  """('double_q', False) -> '--double_q=false'; floats keep full precision."""
  if isinstance(value, bool):
    return f"--{name}={'true' if value else 'false'}"
  if isinstance(value, float):
    return f"--{name}={value!r}"
  return f"--{name}={value}"


@dataclasses.dataclass(frozen=True)
class Run:
  """One cell of a figure's grid: what to train and where."""
  figure: str
  task: str
  variant: str
  seed: int
  steps: int  # the budget this run trains for (possibly shrunk by the sweep)
  flags: Tuple[Tuple[str, Any], ...]  # merged figure flags (no reserved flags), sorted by name
  paper_steps: int  # the figure's budget before shrinking

  def relpath(self) -> str:
    return "/".join((self.figure, self.variant, task_dirname(self.task), f"seed{self.seed}"))


@dataclasses.dataclass(frozen=True)
class Figure:
  """One paper figure: tasks {task: steps} x variants {label: flags} x seeds."""
  name: str
  title: str
  tasks: Mapping[str, int]
  variants: Mapping[str, Mapping[str, Any]]
  seeds: int = 10
  common_flags: Mapping[str, Any] = dataclasses.field(default_factory=dict)
  task_flags: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
  variant_tasks: Mapping[str, Sequence[str]] = dataclasses.field(default_factory=dict)
  paper_ref: str = ""  # the figure label(s) in shared/paper/decqn-paper.tex
  notes: str = ""

  def applies(self, task: str, variant: str) -> bool:
    only = self.variant_tasks.get(variant)
    return only is None or task in only

  def flags_for(self, task: str, variant: str) -> Dict[str, Any]:
    return {**self.common_flags, **self.task_flags.get(task, {}), **self.variants[variant]}

  def cells(self) -> List[Tuple[str, str]]:
    """(task, variant) pairs of the grid, task-major in declaration order."""
    return [(t, v) for t in self.tasks for v in self.variants if self.applies(t, v)]

  def runs(self, seeds: Optional[int] = None) -> List[Run]:
    """Every run, seed-major (all cells of seed 0 first) so a partial sweep covers every cell early."""
    out = []
    for seed in range(self.seeds if seeds is None else seeds):
      for task, variant in self.cells():
        flags = tuple(sorted(self.flags_for(task, variant).items()))
        out.append(Run(self.name, task, variant, seed, self.tasks[task], flags, self.tasks[task]))
    return out

  def expected_error(self, task: str, variant: str) -> Optional[str]:
    """The ConfigError decqn-train will raise for this cell because of the joint-action memory guard, or None."""
    dims = ACTION_DIMS.get(task)
    if dims is None:
      return None
    from decqn_acme.errors import ConfigError  # pylint: disable=g-import-not-at-top
    config = agent_config(task, self.flags_for(task, variant))
    if config.algorithm != "dqn":
      return None
    try:
      config.check_joint_action_memory(dims)
    except ConfigError as error:
      return str(error)
    return None

  def validate(self) -> "Figure":
    """Schema checks that need no environment: raises ValueError with one clear message."""
    if not self.name.isidentifier():
      raise ValueError(f"figure name {self.name!r} must be an identifier (it is a module and directory name)")
    if not self.tasks or not self.variants:
      raise ValueError(f"figure {self.name}: needs at least one task and one variant")
    if self.seeds < 1:
      raise ValueError(f"figure {self.name}: seeds={self.seeds} must be >= 1")
    for task, steps in self.tasks.items():
      if not isinstance(steps, int) or steps <= 0:
        raise ValueError(f"figure {self.name}: task {task!r} has steps={steps!r}; need a positive int")
    for label in self.variants:
      if not label or any(c in label for c in "/ :") or label.startswith("."):
        raise ValueError(f"figure {self.name}: variant label {label!r} must be a plain directory name")
    unknown = sorted(set(self.task_flags) - set(self.tasks))
    if unknown:
      raise ValueError(f"figure {self.name}: task_flags for tasks not in the figure: {unknown}")
    for label, only in self.variant_tasks.items():
      if label not in self.variants:
        raise ValueError(f"figure {self.name}: variant_tasks names unknown variant {label!r}")
      stray = sorted(set(only) - set(self.tasks))
      if stray:
        raise ValueError(f"figure {self.name}: variant_tasks[{label!r}] lists tasks not in the figure: {stray}")
    for label in self.variants:
      if not any(self.applies(t, label) for t in self.tasks):
        raise ValueError(f"figure {self.name}: variant {label!r} applies to no task")
    known = train_flag_names()
    for where, flags in [("common_flags", self.common_flags), *[(f"task_flags[{t!r}]", f)
                         for t, f in self.task_flags.items()], *[(f"variants[{v!r}]", f)
                         for v, f in self.variants.items()]]:
      for name, value in flags.items():
        if name in RESERVED_FLAGS:
          raise ValueError(f"figure {self.name}: {where} sets --{name}, which the sweep sets itself")
        if name not in known:
          raise ValueError(f"figure {self.name}: {where} sets --{name}, not a decqn-train flag")
        check_flag_value(name, value)
    return self


def train_flag_names() -> frozenset:
  """The flags decqn-train defines (launch/flags.py): every DecQNConfig field plus the run/environment flags."""
  from launch import flags as run_flags  # pylint: disable=g-import-not-at-top  (defines the absl flags)
  names = {f.name for f in run_flags.FLAGS.get_flags_for_module(run_flags.__name__)}
  names |= {f.name for f in dataclasses.fields(run_flags.DecQNConfig)}
  return frozenset(names)


def check_flag_value(name: str, value: Any) -> None:
  """Parses the value as decqn-train would (absl's parser of that flag); ValueError if it cannot."""
  from launch import flags as run_flags  # pylint: disable=g-import-not-at-top
  flag = run_flags.FLAGS[name]
  rendered = render_flag(name, value).split("=", 1)[1]
  try:
    flag.parser.parse(rendered)
  except (ValueError, TypeError) as error:
    raise ValueError(f"--{name}={rendered}: not a valid value for this decqn-train flag ({error})") from error
  if isinstance(flag.default, bool) and not isinstance(value, bool):
    raise ValueError(f"--{name}: boolean flag, give True/False, not {value!r}")


def agent_config(task: str, flags: Mapping[str, Any], seed: int = 0, steps: int = 1):
  """The DecQNConfig decqn-train would build for these flags (suite defaults for flags not given)."""
  from decqn_acme import defaults  # pylint: disable=g-import-not-at-top
  from decqn_acme.agents.decqn.config import DecQNConfig  # pylint: disable=g-import-not-at-top
  from decqn_acme.environments import EnvironmentOptions  # pylint: disable=g-import-not-at-top
  fields = {f.name for f in dataclasses.fields(DecQNConfig)}
  values = {k: v for k, v in flags.items() if k in fields}
  explicit = set(values)
  values.update(env=task, seed=seed, num_steps=steps)
  options = EnvironmentOptions.create(obs=values.get("obs", "state"), variant=flags.get("variant"), k=flags.get("k"),
                                      reward_space=flags.get("reward_space"),
                                      max_episode_steps=flags.get("max_episode_steps"))
  return defaults.resolve(values, explicit, options)


def shrink(steps: int, steps_scale: Optional[float] = None, max_steps: Optional[int] = None,
           evals: int = 10) -> int:
  """A quick-look budget: steps * steps_scale and/or at most max_steps, rounded up to a multiple of `evals`.

  The rounding keeps `num_steps % eval_every == 0` when the sweep sets eval_every = steps // evals, so the
  evaluations are evenly spaced and the last regular one falls on the budget (decqn-train also evaluates the
  final step on its own).
  """
  out = steps
  if steps_scale is not None:
    out = max(1, int(math.ceil(out * steps_scale)))
  if max_steps is not None:
    out = min(out, max_steps)
  if out != steps:
    out = int(math.ceil(out / evals)) * evals
  return out
