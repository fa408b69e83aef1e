"""--launch=local_mp|local_mt|test_mt|test_mp|local_docker|vertex_ai: the DecQN Launchpad program.

  replay     lp.ReverbNode: the prioritized table (ratio rate limiter), checkpointed with Reverb's checkpointer
             into checkpoints/replay/distributed/
  counter    Acme Counter aggregating actor and learner steps (restored from the learner checkpoint)
  learner    consumes prefetched batches, writes priorities, serves parameters, stops the program at num_steps
  actor      N environment loops, each with its own seed and environment, pulling parameters every K steps
  evaluator  greedy episodes every eval_every actor steps

The program does not depend on the launch type; this module only wires nodes and launches.
"""
import os
import signal
import sys
import threading
from typing import Optional

import pandas as pd
from acme import specs

from decqn_acme import run_state
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.errors import ConfigError
from decqn_acme.logging import ProgressPrinter
from launch import nodes
from launch.common import workdir_paths
from launch.flags import RunOptions


def _replay_tables(config: DecQNConfig, spec: specs.EnvironmentSpec):
  return [DecQNBuilder(config).make_replay_table(spec, rate_limited=True)]


def build_program(config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec, num_actors: int,
                  launch_type: str):
  """The lp.Program; every node is built from picklable constructors so any launch type can ship it."""
  import functools  # pylint: disable=g-import-not-at-top
  import launchpad as lp  # pylint: disable=g-import-not-at-top

  program = lp.Program(name="decqn")
  with program.group("replay"):
    replay = program.add_node(lp.ReverbNode(
        functools.partial(_replay_tables, config, spec),
        checkpoint_ctor=functools.partial(run_state.replay_checkpointer, options.workdir, True)))
  with program.group("counter"):
    counter = program.add_node(lp.CourierNode(nodes.CounterNode, options.workdir))
  own_process = launch_type not in ("local_mt", "test_mt")
  with program.group("learner"):
    learner = program.add_node(lp.CourierNode(nodes.LearnerNode, config, options, spec, replay, counter,
                                              lp.make_program_stopper(launch_type), own_process))
  with program.group("actor"):
    for actor_id in range(num_actors):
      program.add_node(lp.CourierNode(nodes.ActorNode, config, options, spec, actor_id, replay, learner, counter,
                                      own_process))
  with program.group("evaluator"):
    program.add_node(lp.CourierNode(nodes.EvaluatorNode, config, options, spec, learner, counter, own_process))
  return program


def _local_resources(program, single_threaded_xla: bool):
  """Per-group process settings for local_mp: actors and evaluator use one XLA thread (batch-1 inference)."""
  from launchpad.nodes.python import local_multi_processing  # pylint: disable=g-import-not-at-top
  resources = {}
  for label in program.groups:
    env = {"PYTHONUNBUFFERED": "1"}
    if single_threaded_xla and label in ("actor", "evaluator"):
      env["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
      env["OMP_NUM_THREADS"] = "1"
    resources[label] = local_multi_processing.PythonProcess(env=env)
  return resources


def check_launch_type(launch_type: str) -> None:
  """Multi-host launch types need packages this stack does not install: say so before anything starts."""
  if launch_type == "local_docker":
    try:
      import docker  # pylint: disable=g-import-not-at-top,unused-import
    except ImportError as error:
      raise ConfigError("--launch=local_docker needs the 'docker' Python package and a Docker engine "
                        "(pip install docker); neither is part of the locked stack") from error
  if launch_type == "vertex_ai":
    try:
      import google.cloud.aiplatform  # pylint: disable=g-import-not-at-top,unused-import
      import xmanager  # pylint: disable=g-import-not-at-top,unused-import
    except ImportError as error:
      raise ConfigError("--launch=vertex_ai needs 'xmanager' and 'google-cloud-aiplatform' "
                        "(pip install xmanager google-cloud-aiplatform) and GCP credentials") from error


def launch(config: DecQNConfig, options: RunOptions, spec: specs.EnvironmentSpec) -> int:
  """Launches the program and waits for it; returns the exit code (0 = reached num_steps)."""
  paths = workdir_paths(options.workdir)
  os.makedirs(paths["processes"], exist_ok=True)
  import launchpad as lp  # pylint: disable=g-import-not-at-top
  from launchpad.launch.run_locally import launch_local_output_to_files  # pylint: disable=g-import-not-at-top
  # Launchpad reads LAUNCHPAD_LOGGING_DIR once, at import time (already done by now): point it at the workdir.
  os.environ["LAUNCHPAD_LOGGING_DIR"] = paths["processes"]
  launch_local_output_to_files._LOGGING_DIR = paths["processes"]  # pylint: disable=protected-access

  launch_type, num_actors = options.launch, options.num_actors
  check_launch_type(launch_type)
  program = build_program(config, options, spec, num_actors, launch_type)
  kwargs = {}
  if launch_type == "local_mp":
    kwargs = dict(terminal="output_to_files", local_resources=_local_resources(program, True))
  print(f"[decqn] launching {num_actors} actor(s) with launch={launch_type}; process logs in {paths['processes']}",
        flush=True)
  interrupted = threading.Event()
  if threading.current_thread() is threading.main_thread():
    # Installed before lp.launch, so Launchpad's own handlers call these as well (Launchpad does the stopping).
    for signum in (signal.SIGINT, signal.SIGTERM):
      signal.signal(signum, lambda *_: interrupted.set())
  manager = lp.launch(program, launch_type=launch_type, **kwargs)
  if launch_type not in ("local_mp", "local_mt", "test_mp", "test_mt"):
    return 0  # remote launchers return once the program is submitted
  failure: list = []

  def wait() -> None:
    try:
      manager.wait()
    except BaseException as error:  # pylint: disable=broad-except  (a worker failed: reported below)
      failure.append(error)

  waiter = threading.Thread(target=wait, daemon=True)
  waiter.start()
  _report_progress(waiter, config, options)
  report = run_state.read_status(options.workdir)
  status = report.get("status")
  if status == "finished":
    print(f"[decqn] done: {report.get('actor_steps')} actor steps, {report.get('learner_steps')} learner steps; "
          f"logs in {paths['logs']}", flush=True)
    return 0
  if status == "non_finite_loss":
    print(f"[decqn] error: {report.get('message')}", file=sys.stderr, flush=True)
    return 1
  if status == "stopped" or interrupted.is_set():  # Ctrl-C / SIGTERM (actors end by signal, which Launchpad
    # may report as failures; a learner stopped while starting up may have had nothing to write)
    print("[decqn] stopped before num_steps; rerun the same command to resume from the last checkpoint", flush=True)
    return 130
  reason = f": {failure[0]}" if failure else ""
  print(f"[decqn] error: the program ended without finishing{reason}; see {paths['processes']}", file=sys.stderr,
        flush=True)
  return 1


def _last_row(path: str) -> Optional[dict]:
  """The newest row of a log CSV that another process is appending to (None before its first row)."""
  try:
    frame = pd.read_csv(path, on_bad_lines="skip")
  except (OSError, ValueError, pd.errors.EmptyDataError):
    return None
  return None if frame.empty else frame.iloc[-1].to_dict()


def _report_progress(waiter: threading.Thread, config: DecQNConfig, options: RunOptions) -> None:
  """The launcher's terminal line: newest counts from the learner's log and the newest evaluation."""
  logs = workdir_paths(options.workdir)["logs"]
  progress = ProgressPrinter(config.num_steps, options.progress_every_seconds)
  while waiter.is_alive():
    waiter.join(timeout=options.progress_every_seconds)
    learner_row = _last_row(os.path.join(logs, "learner", "logs.csv")) or {}
    eval_row = _last_row(os.path.join(logs, "evaluator", "logs.csv"))
    if eval_row:
      progress.latest_eval = float(eval_row["episode_return"])
    actor_row = _last_row(os.path.join(logs, "actor", "logs.csv")) or {}
    steps = max(int(float(row.get("actor_steps", 0) or 0)) for row in (learner_row, actor_row))
    learner_steps = int(float(learner_row.get("learner_steps", 0) or 0))
    progress.maybe_print(steps, learner_steps)
