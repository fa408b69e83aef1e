"""decqn-sweep FIGURE: run every (task, variant, seed) of a paper figure as its own decqn-train subprocess.

  decqn-sweep matrix_games                         # or experiments/matrix_games, experiments/figures/matrix_games.py
  decqn-sweep matrix_games --dry_run               # print the exact commands, run nothing
  decqn-sweep dqn_scaling --steps_scale=0.01 --seeds=2 --tasks=walker_walk --max_parallel=2

Each run trains in `<--root>/<figure>/<variant>/<task with ':' -> '_'>/seed<k>` with the command

  <python> -m launch.train --env=TASK --seed=K --num_steps=STEPS --workdir=WORKDIR --launch=LAUNCH <figure flags>

and its output appended to WORKDIR/sweep.log. Rerunning the sweep skips finished runs and reruns unfinished ones
with the same command, which makes decqn-train resume from the workdir's checkpoint. A run is finished when
  * its evaluator CSV (logs/evaluator/logs.csv) has an evaluation at actor_steps >= STEPS, or
  * status.json (written by every launch type) says {"status": "finished"} (with actor_steps >= STEPS if recorded), or
  * sweep_status.json (written by this tool after decqn-train exited 0) says finished at num_steps >= STEPS.
Runs the figure predicts to hit decqn-train's joint-action memory guard (DQN on high-dimensional tasks) are launched
too; when they exit 2 with that error they are reported as `memory-error` (the paper's result), not as failures,
and not relaunched by later sweeps.

Budgets: --steps_scale and --max_steps shrink every run's budget (rounded up to a multiple of --evals); a shrunk run
evaluates every STEPS // --evals steps (unless the figure's eval_every already divides STEPS more finely, or you
--set eval_every). Shrunk runs are different runs: give them their own --root (e.g. runs/sweeps_quick); in the default
root a later full sweep would resume them to the full budget (with a warning that the command changed).

Exit code: 0 when every selected run is finished (or an expected memory error); 1 if any run failed or stopped
short; 2 for bad arguments (unknown figure, filter or flag); 130 when interrupted (children get SIGINT and save a
checkpoint; rerun the same sweep to resume).
"""
import argparse
import dataclasses
import json
import os
import shlex
import signal
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import pandas as pd

from decqn_acme import run_state as workdir_state
from experiments import figures as figure_registry
from experiments import spec

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ROOT = os.path.join("runs", "sweeps")
SWEEP_STATUS = "sweep_status.json"
SWEEP_LOG = "sweep.log"
EVALUATOR_CSV = os.path.join("logs", "evaluator", "logs.csv")
DEFAULT_EVAL_EVERY = 10_000  # DecQNConfig.eval_every


class UsageError(ValueError):
  pass


# --- Reading a workdir. -------------------------------------------------------------------------------------------


def evaluated_steps(workdir: str) -> Optional[int]:
  """The largest actor_steps of the evaluator CSV, or None when there is no evaluation yet."""
  try:
    steps = pd.to_numeric(pd.read_csv(os.path.join(workdir, EVALUATOR_CSV), usecols=["actor_steps"],
                                      on_bad_lines="skip")["actor_steps"], errors="coerce").dropna()
  except (OSError, ValueError, pd.errors.EmptyDataError):  # no file, no header or no actor_steps column yet
    return None
  return int(steps.max()) if len(steps) else None


def run_state(workdir: str, steps: int) -> Tuple[str, Optional[int]]:
  """('finished' | 'memory-error' | 'partial' | 'new', steps reached so far) of a workdir for a budget of `steps`."""
  reached = evaluated_steps(workdir)
  status = workdir_state.read_status(workdir)
  sweep_status = workdir_state.read_json(os.path.join(workdir, SWEEP_STATUS))
  if reached is not None and reached >= steps:
    return "finished", reached
  if status.get("status") == "finished":
    actor_steps = status.get("actor_steps")
    if actor_steps is None or int(actor_steps) >= steps:
      return "finished", reached if actor_steps is None else max(int(actor_steps), reached or 0)
  if sweep_status.get("status") == "finished" and int(sweep_status.get("num_steps", -1)) >= steps:
    return "finished", sweep_status.get("actor_steps", reached)
  if sweep_status.get("status") == "memory-error":
    return "memory-error", None
  if reached is not None or os.path.exists(os.path.join(workdir, "config.json")):
    return "partial", reached
  return "new", None


# --- Building the runs. -------------------------------------------------------------------------------------------

@dataclasses.dataclass
class Planned:
  run: spec.Run
  workdir: str
  command: List[str]
  expected_error: Optional[str]
  state: str = "new"
  reached: Optional[int] = None
  # Filled in while running.
  result: str = ""
  note: str = ""
  seconds: float = 0.0


def _split(value: Optional[str]) -> Optional[List[str]]:
  if value is None:
    return None
  items = [v.strip() for v in value.split(",") if v.strip()]
  return items or None


def _match_tasks(figure: spec.Figure, wanted: Sequence[str]) -> List[str]:
  """Tasks may be given as 'matrix:two_step', 'two_step' or 'matrix_two_step'."""
  chosen = []
  for item in wanted:
    hits = [t for t in figure.tasks if item in (t, t.split(":", 1)[1], spec.task_dirname(t))]
    if not hits:
      raise UsageError(f"--tasks: {item!r} is not a task of figure {figure.name}; tasks: {', '.join(figure.tasks)}")
    chosen += [t for t in hits if t not in chosen]
  return chosen


def _parse_overrides(items: Sequence[str]) -> Dict[str, Any]:
  """--set flag=value (repeatable) -> {flag: parsed value}, checked against decqn-train's flags."""
  from launch import flags as run_flags  # pylint: disable=g-import-not-at-top
  known = spec.train_flag_names()
  out: Dict[str, Any] = {}
  for item in items:
    name, sep, raw = item.partition("=")
    name = name.strip().lstrip("-")
    if not sep or not name:
      raise UsageError(f"--set {item!r}: expected FLAG=VALUE, e.g. --set eval_episodes=2")
    if name in spec.RESERVED_FLAGS:
      raise UsageError(f"--set {name}: the sweep sets --{name} itself (use --steps_scale/--max_steps, --root, "
                       f"--seeds or --launch)")
    if name not in known:
      raise UsageError(f"--set {name}: not a decqn-train flag")
    try:
      out[name] = run_flags.FLAGS[name].parser.parse(raw)
    except (ValueError, TypeError) as error:
      raise UsageError(f"--set {name}={raw}: {error}") from error
  return out


def plan(figure: spec.Figure, root: str, *, seeds: Optional[int] = None, tasks: Optional[Sequence[str]] = None,
         variants: Optional[Sequence[str]] = None, steps_scale: Optional[float] = None,
         max_steps: Optional[int] = None, evals: int = 10, launch: str = "single", num_actors: Optional[int] = None,
         overrides: Optional[Dict[str, Any]] = None, python: str = sys.executable) -> List[Planned]:
  """Every selected run with its workdir, exact command and current state (seed-major order)."""
  overrides = dict(overrides or {})
  if tasks:
    tasks = _match_tasks(figure, tasks)
  if variants:
    unknown = [v for v in variants if v not in figure.variants]
    if unknown:
      raise UsageError(f"--variants: {', '.join(unknown)} not in figure {figure.name}; variants: "
                       f"{', '.join(figure.variants)}")
  if seeds is not None and seeds < 1:
    raise UsageError(f"--seeds={seeds}: must be >= 1")
  if steps_scale is not None and not steps_scale > 0:
    raise UsageError(f"--steps_scale={steps_scale}: must be > 0")
  if max_steps is not None and max_steps < 1:
    raise UsageError(f"--max_steps={max_steps}: must be >= 1")
  if evals < 1:
    raise UsageError(f"--evals={evals}: must be >= 1")
  root = os.path.abspath(root)
  out = []
  for run in figure.runs(seeds):
    if (tasks and run.task not in tasks) or (variants and run.variant not in variants):
      continue
    steps = spec.shrink(run.paper_steps, steps_scale, max_steps, evals)
    flags = dict(run.flags)
    if steps != run.paper_steps and "eval_every" not in overrides:
      eval_every = int(flags.get("eval_every", DEFAULT_EVAL_EVERY))
      target = max(1, steps // evals)
      if eval_every > target or steps % eval_every:
        flags["eval_every"] = target
    flags.update(overrides)
    run = dataclasses.replace(run, steps=steps, flags=tuple(sorted(flags.items())))
    workdir = os.path.join(root, run.relpath())
    command = [python, "-m", "launch.train", f"--env={run.task}", f"--seed={run.seed}", f"--num_steps={steps}",
               f"--workdir={workdir}", f"--launch={launch}"]
    if num_actors is not None:
      command.append(f"--num_actors={num_actors}")
    command += [spec.render_flag(name, value) for name, value in run.flags]
    planned = Planned(run, workdir, command, figure.expected_error(run.task, run.variant))
    planned.state, planned.reached = run_state(workdir, steps)
    out.append(planned)
  if not out:
    raise UsageError(f"no runs of figure {figure.name} match the filters (variants restricted to some tasks: "
                     f"{dict((k, list(v)) for k, v in figure.variant_tasks.items()) or 'none'})")
  return out


# --- Running. -----------------------------------------------------------------------------------------------------

def _tail_lines(path: str, offset: int) -> List[str]:
  try:
    with open(path, errors="replace") as f:
      f.seek(offset)
      return f.read().splitlines()
  except OSError:
    return []


def _write_sweep_status(workdir: str, **fields: Any) -> None:
  path = os.path.join(workdir, SWEEP_STATUS)
  with open(path + ".tmp", "w") as f:
    json.dump({**fields, "time": time.time()}, f, indent=2)
  os.replace(path + ".tmp", path)


class _Job:
  def __init__(self, planned: Planned, env: Dict[str, str]):
    import subprocess  # pylint: disable=g-import-not-at-top
    self.planned = planned
    os.makedirs(planned.workdir, exist_ok=True)
    self.log_path = os.path.join(planned.workdir, SWEEP_LOG)
    previous = workdir_state.read_json(os.path.join(planned.workdir, SWEEP_STATUS)).get("command")
    if previous and previous[1:] != planned.command[1:]:
      print(f"[sweep] warning: {planned.run.relpath()}: resuming with a different command than last time:\n"
            f"  before: {shlex.join(previous)}\n  now:    {shlex.join(planned.command)}", flush=True)
    self.log = open(self.log_path, "a")
    self.log.write(f"\n=== decqn-sweep {time.strftime('%Y-%m-%d %H:%M:%S')}: {shlex.join(planned.command)}\n")
    self.log.flush()
    self.offset = self.log.tell()
    _write_sweep_status(planned.workdir, status="running", command=planned.command, num_steps=planned.run.steps)
    self.start = time.time()
    self.proc = subprocess.Popen(planned.command, cwd=REPO_ROOT, env=env, stdout=self.log,
                                 stderr=subprocess.STDOUT)

  def finish(self, interrupted: bool = False) -> None:
    rc = self.proc.returncode
    self.log.close()
    p = self.planned
    p.seconds = time.time() - self.start
    lines = _tail_lines(self.log_path, self.offset)
    errors = [line for line in lines if line.startswith("decqn-train: error:") or line.startswith("[decqn] error:")]
    # The run's own status.json says how far it got (decqn-train writes it in every launch type).
    done = workdir_state.read_status(p.workdir).get("actor_steps")
    done = [int(done)] if done is not None else []
    state, reached = run_state(p.workdir, p.run.steps)
    p.reached = reached if reached is not None else (done[-1] if done else None)
    fields = dict(command=p.command, num_steps=p.run.steps, returncode=rc, seconds=round(p.seconds, 1))
    if rc == 0 and (state == "finished" or (done and done[-1] >= p.run.steps)):
      p.result = "finished"
      _write_sweep_status(p.workdir, status="finished", actor_steps=p.reached, **fields)
    elif rc == 2 and p.expected_error and errors and "joint actions" in errors[-1]:
      p.result, p.note = "memory-error", "expected (paper: DQN memory error)"
      _write_sweep_status(p.workdir, status="memory-error", message=errors[-1], **fields)
    else:
      p.result = "interrupted" if interrupted or rc in (130, -signal.SIGINT) else (
          "incomplete" if rc == 0 else "failed")
      p.note = (errors[-1] if errors else (lines[-1] if lines else "")) + f" (exit {rc}; log: {self.log_path})"
      _write_sweep_status(p.workdir, status=p.result, message=p.note, **fields)


def execute(planned: List[Planned], max_parallel: int = 1, poll_seconds: float = 0.5,
            env: Optional[Dict[str, str]] = None) -> bool:
  """Runs the unfinished runs, at most `max_parallel` at once; returns False if interrupted."""
  env = dict(os.environ if env is None else env)
  todo = []
  for p in planned:
    if p.state == "finished":
      p.result, p.note = "skipped", "already finished"
    elif p.state == "memory-error":
      p.result, p.note = "memory-error", "expected (recorded by an earlier sweep)"
    else:
      todo.append(p)
  total = len(todo)
  running: List[_Job] = []
  started = 0
  try:
    while todo or running:
      while todo and len(running) < max_parallel:
        p = todo.pop(0)
        started += 1
        how = "resume" if p.state == "partial" else "start"
        print(f"[sweep] {how} {started}/{total}: {p.run.relpath()} ({p.run.steps} steps)", flush=True)
        running.append(_Job(p, env))
      time.sleep(poll_seconds)
      for job in list(running):
        if job.proc.poll() is not None:
          running.remove(job)
          job.finish()
          p = job.planned
          print(f"[sweep] {p.result}: {p.run.relpath()} in {p.seconds:.0f}s"
                + (f" -- {p.note}" if p.note and p.result != "finished" else ""), flush=True)
  except KeyboardInterrupt:
    print("[sweep] interrupted: stopping the running runs (they save a checkpoint); rerun the sweep to resume",
          flush=True)
    for job in running:
      if job.proc.poll() is None:
        job.proc.send_signal(signal.SIGINT)
    deadline = time.time() + 120
    for job in running:
      try:
        job.proc.wait(timeout=max(1.0, deadline - time.time()))
      except Exception:  # pylint: disable=broad-except
        job.proc.kill()
        job.proc.wait()
      job.finish(interrupted=True)
    for p in todo:
      p.result, p.note = "not-run", "sweep interrupted"
    return False
  return True


# --- Reporting. ---------------------------------------------------------------------------------------------------

FAILED = ("failed", "incomplete", "interrupted", "not-run")


def summary_table(planned: Sequence[Planned]) -> str:
  rows = [("status", "variant", "task", "seed", "steps", "time", "note")]
  for p in planned:
    reached = "-" if p.reached is None else str(p.reached)
    rows.append((p.result or p.state, p.run.variant, p.run.task, str(p.run.seed), f"{reached}/{p.run.steps}",
                 f"{p.seconds:.0f}s" if p.seconds else "-", p.note))
  widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
  lines = ["  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + ("  " + r[-1] if r[-1] else "") for r in rows]
  counts: Dict[str, int] = {}
  for p in planned:
    counts[p.result or p.state] = counts.get(p.result or p.state, 0) + 1
  lines.append("total: " + ", ".join(f"{n} {k}" for k, n in counts.items()))
  return "\n".join(line.rstrip() for line in lines)


def _parser() -> argparse.ArgumentParser:
  parser = argparse.ArgumentParser(
      prog="decqn-sweep", description="Run a paper figure's (task, variant, seed) grid with decqn-train.",
      epilog=f"figures: {', '.join(figure_registry.names())}")
  parser.add_argument("figure", help="figure name or path of its module (experiments/figures/<name>.py)")
  parser.add_argument("--root", default=DEFAULT_ROOT,
                      help=f"sweep root (default {DEFAULT_ROOT}; use another, e.g. runs/sweeps_quick, for "
                           f"shrunk budgets)")
  parser.add_argument("--max_parallel", type=int, default=1, help="decqn-train subprocesses at once (default 1)")
  parser.add_argument("--dry_run", action="store_true", help="print the exact commands; run nothing")
  parser.add_argument("--steps_scale", type=float, default=None, help="multiply every budget, e.g. 0.01")
  parser.add_argument("--max_steps", type=int, default=None, help="cap every budget at N actor steps")
  parser.add_argument("--evals", type=int, default=10,
                      help="evaluations per shrunk run (eval_every = steps // evals; default 10)")
  parser.add_argument("--seeds", type=int, default=None, help="use seeds 0..N-1 (default: the figure's, 10)")
  parser.add_argument("--tasks", default=None, help="comma-separated tasks (dmc:walker_walk or walker_walk)")
  parser.add_argument("--variants", default=None, help="comma-separated variant labels")
  parser.add_argument("--launch", default="single", help="decqn-train --launch (default single)")
  parser.add_argument("--num_actors", type=int, default=None, help="decqn-train --num_actors (distributed)")
  parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="FLAG=VALUE",
                      help="extra decqn-train flag for every run (repeatable), e.g. --set eval_episodes=2")
  return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
  args = _parser().parse_args(argv)
  try:
    figure = figure_registry.load(args.figure).validate()
  except (figure_registry.UnknownFigure, ValueError) as error:
    print(f"decqn-sweep: error: {error}", file=sys.stderr)
    return 2
  root = args.root
  try:
    if args.max_parallel < 1:
      raise UsageError(f"--max_parallel={args.max_parallel}: must be >= 1")
    from launch.common import LAUNCH_TYPES  # pylint: disable=g-import-not-at-top
    if args.launch not in LAUNCH_TYPES:
      raise UsageError(f"--launch={args.launch!r} is not supported; allowed: {', '.join(LAUNCH_TYPES)}")
    planned = plan(figure, root, seeds=args.seeds, tasks=_split(args.tasks), variants=_split(args.variants),
                   steps_scale=args.steps_scale, max_steps=args.max_steps, evals=args.evals, launch=args.launch,
                   num_actors=args.num_actors, overrides=_parse_overrides(args.overrides))
  except UsageError as error:
    print(f"decqn-sweep: error: {error}", file=sys.stderr)
    return 2

  print(f"[sweep] {figure.name}: {figure.title}; {len(planned)} runs under {os.path.abspath(root)}", flush=True)
  if args.dry_run:
    for p in planned:
      if p.state == "finished":
        p.result, p.note = "skip", "already finished"
        print(f"# [skip: finished] {p.workdir}")
        continue
      if p.state == "memory-error":
        p.result, p.note = "skip", "memory error recorded"
        print(f"# [skip: memory error] {p.workdir}")
        continue
      p.result = "would-resume" if p.state == "partial" else "would-run"
      if p.expected_error:
        p.note = "expected memory error"
      print(f"# [{p.result}] {p.workdir}" + (f"  ({p.note})" if p.note else ""))
      print(shlex.join(p.command))
    print(summary_table(planned))
    return 0

  completed = execute(planned, max_parallel=args.max_parallel)
  print(summary_table(planned), flush=True)
  if not completed:
    return 130
  return 1 if any(p.result in FAILED for p in planned) else 0


def run() -> None:
  from launch.signals import stop_on_signals  # pylint: disable=g-import-not-at-top
  stop_on_signals()  # Ctrl-C / SIGTERM stop the runs (they checkpoint), even for a sweep started in the background
  sys.exit(main())


if __name__ == "__main__":
  run()
