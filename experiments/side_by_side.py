"""Side-by-side training throughput: the authors' TF2 DecQN (github.com/tseyde/decqn) vs this project (JAX).

  python experiments/side_by_side.py --authors_dir=/path/to/decqn --authors_python=/path/to/authors_venv/bin/python \
      [--steps=20000] [--out=experiments/results/side_by_side.json]

What it measures. Both agents train state DecQN on dm_control cartpole_swingup with 3 bins, seed 0, in one process
(environment loop + learner + in-process Reverb), for --steps environment steps (whole 1000-step episodes), one side
after the other (never concurrently). Each side writes one CSV row per training episode (the authors':
<logdir>/environment_loop/logs.csv, column `steps`; ours: <workdir>/logs/actor/logs.csv, column `actor_steps`).
This script polls both files every 50 ms and stamps every new row with its own monotonic clock when the row appears,
so both sides are timed by the same clock in the same way. Reported steps/s = (steps of the last training row - steps
of the first row at >= --warmup_steps) / (wall-clock seconds between those two rows). With the default
--warmup_steps=2000 this excludes start-up, TF/JAX tracing and compilation (learning starts at 1000 steps on both
sides, so the first learner step and its compile fall inside episode 2) and the evaluation before training; the end
of run evaluation/checkpoint come after the last row. The window is wall-clock: it includes everything each side
does between episodes (logging, TensorBoard). Cross-checks in the JSON: the in-episode rate from the rows' own
`steps_per_second` (time inside run_episode only), for the authors their rows' `walltime` column, and the CPU
seconds (user + system, all threads, from /proc/<pid>/stat) each run's process used in the window, i.e. steps per
CPU-second, which depends less on what else the machine is running than wall-clock does. The JSON also records the
load average before/after each side and each side's git commit (+ uncommitted files) taken just before it starts.

Evaluation. The authors' EnvironmentLoop evaluates 10 episodes whenever episode_count % 20 == 0 (run_experiment.py
hard-codes eval_every=20): at episode 0, before any training (outside the window), and again every 20 episodes. The
authors' side runs their unmodified run_experiment.py through a tiny driver (`--authors-driver`, below) that only
raises that eval_every to 10**9, so longer runs than 20 episodes do not evaluate inside the window either; the
episode-0 evaluation still runs. Ours runs with --eval_every=10**9 --eval_episodes=1 (one greedy episode at step 0
and one at the end, both outside the window) and --checkpoint_every_seconds=1e9 (the authors' loop never checkpoints;
ours would otherwise checkpoint agent + replay every 300 s, inside the window).

Configurations (both: the paper's state DecQN). Authors: their run_experiment.py flags
  --task cartpole_swingup --algorithm decqn --num_bins 3 --num_episodes ceil(steps/1000) --seed 0
  --use_double_q True --use_residual True --layer_size_network 512 512 --epsilon 0.1 --adder_n_step 3
  --batch_size 256 --device cpu --logdir <tmp>
(every other value is their ConfigDefault: lr 1e-4, samples_per_insert 32, min_replay 1000, target period 100, PER
0.6/0.2; `--device` other than 'local' only turns off their video logging and uses the logdir as given). Ours:
  python -m launch.train --env=dmc:cartpole_swingup --num_bins=3 --seed=0 --num_steps=N --workdir=<tmp>
  --eval_every=1000000000 --eval_episodes=1 --checkpoint_every_seconds=1e9

The authors' code is NOT vendored: it is run from --authors_dir, a clone you make. Installing their side (their
decqn.yml is a conda env for Python 3.8 / dm-acme 0.4.0; this recipe uses Python 3.10 with this project's lock):
  git clone https://github.com/tseyde/decqn.git /work/scratch/authors_decqn
  python3.10 -m venv /work/scratch/authors_venv && . /work/scratch/authors_venv/bin/activate
  python -m pip install uv==0.13.14
  python -m uv pip install -r requirements/lock.txt        # TF 2.8 (cpu), TFP 0.16, dm-reverb 0.7, dm-control, ...
  python -m uv pip install --no-deps dm-acme==0.4.0 dm-sonnet==2.0.0 trfl==1.2.0 numpy==1.23.5
Without --authors_dir, or if their modules cannot be imported with --authors_python, the script prints one line
saying what is missing and exits 2. Exit 1 if either training run fails; logs stay in --tmpdir.
"""
import argparse
import csv
import datetime
import io
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = "cartpole_swingup"
EPISODE_LENGTH = 1000  # dm_control cartpole: 1000 steps per episode on both sides
NO_EVAL = 10 ** 9
POLL_SECONDS = 0.05
INSTALL_HINT = ("git clone https://github.com/tseyde/decqn.git DIR; a venv with `uv pip install -r requirements/lock.txt` "
                "and `uv pip install --no-deps dm-acme==0.4.0 dm-sonnet==2.0.0 trfl==1.2.0 numpy==1.23.5`, "
                "passed as --authors_python (see the top of experiments/side_by_side.py)")
# What the authors' run_experiment.py imports (their own modules need cwd/sys.path = <authors_dir>/decqn).
AUTHORS_IMPORTS = ("tensorflow", "tensorflow_probability", "sonnet", "trfl", "reverb", "acme", "acme.tf.utils",
                   "dm_control.suite", "agents.dqn", "environment_loop", "wrappers", "misc.loggers")


def _authors_driver(argv):
  """Runs under --authors_python: <authors_dir> -- <their flags>. Their run_experiment.py, unmodified, except that
  EnvironmentLoop's hard-coded eval_every=20 becomes 10**9 (only the episode-0 evaluation, before training, stays)."""
  import runpy  # pylint: disable=g-import-not-at-top
  authors_dir, flags = argv[0], argv[2:]
  code_dir = os.path.join(os.path.abspath(authors_dir), "decqn")
  sys.path.insert(0, code_dir)
  os.chdir(code_dir)
  import environment_loop  # pylint: disable=g-import-not-at-top,import-error

  class RareEvalLoop(environment_loop.EnvironmentLoop):

    def __init__(self, *args, **kwargs):
      kwargs["eval_every"] = NO_EVAL
      super().__init__(*args, **kwargs)

  environment_loop.EnvironmentLoop = RareEvalLoop
  script = os.path.join(code_dir, "run_experiment.py")
  sys.argv = [script] + flags
  runpy.run_path(script, run_name="__main__")


def _fail(message: str) -> None:
  print(f"side_by_side: error: {message}", file=sys.stderr)
  sys.exit(2)


def _check_authors(authors_dir, authors_python) -> None:
  if not authors_dir:
    _fail(f"--authors_dir is required (a clone of github.com/tseyde/decqn); install: {INSTALL_HINT}")
  script = os.path.join(authors_dir, "decqn", "run_experiment.py")
  if not os.path.isfile(script):
    _fail(f"--authors_dir={authors_dir} has no decqn/run_experiment.py (not a clone of github.com/tseyde/decqn); "
          f"install: {INSTALL_HINT}")
  if not (os.path.isfile(authors_python) and os.access(authors_python, os.X_OK)):
    _fail(f"--authors_python={authors_python} is not an executable; install: {INSTALL_HINT}")
  probe = ("import importlib, sys\n"
           f"sys.path.insert(0, {os.path.join(os.path.abspath(authors_dir), 'decqn')!r})\n"
           f"for name in {AUTHORS_IMPORTS!r}:\n"
           "  try:\n"
           "    importlib.import_module(name)\n"
           "  except Exception as e:\n"
           "    print(f'{name}: {type(e).__name__}: {e}'.splitlines()[0]); sys.exit(1)\n")
  env = dict(os.environ, TF_CPP_MIN_LOG_LEVEL="3", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
  try:
    result = subprocess.run([authors_python, "-c", probe], capture_output=True, text=True, timeout=600, env=env,
                            cwd=os.path.join(authors_dir, "decqn"))
  except subprocess.TimeoutExpired:
    _fail(f"importing the authors' modules with {authors_python} did not finish in 600 s")
  if result.returncode != 0:
    what = (result.stdout.strip().splitlines() or result.stderr.strip().splitlines() or ["unknown error"])[-1]
    _fail(f"the authors' code cannot be imported with --authors_python={authors_python} ({what}); "
          f"install: {INSTALL_HINT}")


class CsvWatcher:
  """Reads complete rows appended to a CSV file and stamps each with time.monotonic() when first seen."""

  def __init__(self, path: str):
    self.path = path
    self._offset = 0
    self._buffer = ""
    self._header = None
    self.rows = []  # (monotonic time, CPU seconds of the run's process, row dict)

  def poll(self, cpu_seconds=None) -> None:
    try:
      with open(self.path, newline="") as f:
        f.seek(self._offset)
        chunk = f.read()
        self._offset = f.tell()
    except FileNotFoundError:
      return
    now = time.monotonic()
    self._buffer += chunk
    *lines, self._buffer = self._buffer.split("\n")
    for line in lines:
      line = line.rstrip("\r")
      if not line:
        continue
      values = next(csv.reader(io.StringIO(line)))
      if self._header is None:
        self._header = values
      else:
        self.rows.append((now, cpu_seconds, dict(zip(self._header, values))))


def _measure(watcher: CsvWatcher, steps_key: str, warmup_steps: int, walltime_key=None):
  rows = [(t, int(float(r[steps_key])), r) for t, _, r in watcher.rows]
  cpu = [c for _, c, _ in watcher.rows]
  if not rows:
    return {"error": f"no rows in {watcher.path}"}
  start = next((i for i, (_, s, _) in enumerate(rows) if s >= warmup_steps), None)
  if start is None or start == len(rows) - 1:
    return {"error": f"fewer than two training rows at >= {warmup_steps} steps in {watcher.path} "
                     f"(last row at {rows[-1][1]} steps); raise --steps"}
  (t0, s0, r0), (t1, s1, r1) = rows[start], rows[-1]
  window = rows[start + 1:]
  in_episode_seconds = sum(float(r["episode_length"]) / float(r["steps_per_second"]) for _, _, r in window)
  result = {
      "steps_per_second": (s1 - s0) / (t1 - t0),
      "window_first_step": s0, "window_last_step": s1, "window_seconds": t1 - t0,
      "in_episode_steps_per_second": (s1 - s0) / in_episode_seconds,
      "training_rows": len(rows), "row_steps": [s for _, s, _ in rows],
  }
  if cpu[start] is not None and cpu[-1] is not None and cpu[-1] > cpu[start]:
    result["window_cpu_seconds"] = cpu[-1] - cpu[start]
    result["cores_busy"] = (cpu[-1] - cpu[start]) / (t1 - t0)
    result["steps_per_cpu_second"] = (s1 - s0) / (cpu[-1] - cpu[start])
  if walltime_key and walltime_key in r0:
    result["own_walltime_steps_per_second"] = (s1 - s0) / (float(r1[walltime_key]) - float(r0[walltime_key]))
  return result


def _cpu_seconds(pid):
  """User + system CPU seconds of process `pid` (all its threads) from /proc; None where unavailable."""
  try:
    with open(f"/proc/{pid}/stat") as f:
      fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
  except (OSError, ValueError, IndexError):
    return None


def _run(name, command, cwd, env, csv_path, log_path, steps_key, warmup_steps, timeout, walltime_key=None):
  watcher = CsvWatcher(csv_path)
  print(f"[side_by_side] {name}: {shlex.join(command)}\n[side_by_side] {name}: log {log_path}", flush=True)
  load_before = os.getloadavg()
  start = time.monotonic()
  with open(log_path, "w") as log:
    process = subprocess.Popen(command, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT)
    last_report = start
    while process.poll() is None:
      watcher.poll(_cpu_seconds(process.pid))
      now = time.monotonic()
      if now - start > timeout:
        process.terminate()
        process.wait(60)
        break
      if now - last_report >= 60:
        last_report = now
        steps = watcher.rows[-1][2][steps_key] if watcher.rows else 0
        print(f"[side_by_side] {name}: {now - start:.0f} s, {steps} training steps logged", flush=True)
      time.sleep(POLL_SECONDS)
    watcher.poll()
  result = {"command": shlex.join(command), "cwd": cwd, "returncode": process.returncode,
            "total_seconds": time.monotonic() - start, "csv": csv_path, "log": log_path,
            "loadavg_before": load_before, "loadavg_after": os.getloadavg()}
  if process.returncode != 0:
    with open(log_path) as log:
      tail = log.read().strip().splitlines()[-5:]
    result["error"] = f"exit code {process.returncode}; last lines of {log_path}: " + " / ".join(tail)
    return result
  result.update(_measure(watcher, steps_key, warmup_steps, walltime_key))
  return result


def _git_state(path):
  """HEAD and the tracked files with uncommitted changes, taken just before a side starts (what it imports)."""
  def git(*args):
    return subprocess.run(["git", "-C", path, *args], capture_output=True, text=True, check=True).stdout
  try:
    return {"commit": git("rev-parse", "HEAD").strip(),
            "uncommitted_changes": [line[3:] for line in git("status", "--porcelain", "--untracked-files=no")
                                    .splitlines() if line.strip()]}
  except (OSError, subprocess.CalledProcessError):
    return {"commit": None}


def main() -> int:
  if len(sys.argv) > 1 and sys.argv[1] == "--authors-driver":
    _authors_driver(sys.argv[2:])
    return 0
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("--authors_dir", help="a clone of github.com/tseyde/decqn (required)")
  parser.add_argument("--authors_python", default=sys.executable, help="interpreter that can run the authors' code")
  parser.add_argument("--python", default=sys.executable, help="interpreter of this project's venv")
  parser.add_argument("--steps", type=int, default=20000, help="environment steps per side (whole episodes)")
  parser.add_argument("--warmup_steps", type=int, default=2000, help="measure from the first row at >= this step")
  parser.add_argument("--out", help="JSON file for both rates, the ratio, the commands and the date")
  parser.add_argument("--tmpdir", help="where both runs write their logs (default: a new temporary directory)")
  parser.add_argument("--timeout", type=float, default=4 * 3600, help="seconds per side before it is stopped")
  args = parser.parse_args()
  if args.steps <= args.warmup_steps + EPISODE_LENGTH:
    _fail(f"--steps={args.steps} must exceed --warmup_steps + one episode ({args.warmup_steps + EPISODE_LENGTH})")
  authors_python = os.path.abspath(args.authors_python) if os.sep in args.authors_python else args.authors_python
  _check_authors(args.authors_dir, authors_python)
  authors_dir = os.path.abspath(args.authors_dir)

  tmp = os.path.abspath(args.tmpdir) if args.tmpdir else tempfile.mkdtemp(prefix="side_by_side_")
  os.makedirs(tmp, exist_ok=True)
  num_episodes = math.ceil(args.steps / EPISODE_LENGTH)
  env = dict(os.environ, PYTHONUNBUFFERED="1", TF_CPP_MIN_LOG_LEVEL="3")
  env.setdefault("MUJOCO_GL", "egl")

  authors_logdir = os.path.join(tmp, "authors")
  authors_cmd = [authors_python, os.path.abspath(__file__), "--authors-driver", authors_dir, "--",
                 "--task", TASK, "--algorithm", "decqn", "--num_bins", "3", "--num_episodes", str(num_episodes),
                 "--seed", "0", "--use_double_q", "True", "--use_residual", "True",
                 "--layer_size_network", "512", "512", "--epsilon", "0.1", "--adder_n_step", "3",
                 "--batch_size", "256", "--device", "cpu", "--logdir", authors_logdir]
  ours_workdir = os.path.join(tmp, "ours")
  ours_cmd = [args.python, "-m", "launch.train", f"--env=dmc:{TASK}", "--num_bins=3", "--seed=0",
              f"--num_steps={args.steps}", f"--workdir={ours_workdir}", f"--eval_every={NO_EVAL}",
              "--eval_episodes=1", "--checkpoint_every_seconds=1e9"]

  date = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
  authors_git = _git_state(authors_dir)
  authors = _run("authors", authors_cmd, os.path.join(authors_dir, "decqn"), env,
                 os.path.join(authors_logdir, "environment_loop", "logs.csv"), os.path.join(tmp, "authors.log"),
                 "steps", args.warmup_steps, args.timeout, walltime_key="walltime")
  ours_git = _git_state(REPO)
  ours = _run("ours", ours_cmd, REPO, env, os.path.join(ours_workdir, "logs", "actor", "logs.csv"),
              os.path.join(tmp, "ours.log"), "actor_steps", args.warmup_steps, args.timeout)

  ok = "steps_per_second" in authors and "steps_per_second" in ours
  ratio = ours["steps_per_second"] / authors["steps_per_second"] if ok else None
  report = {
      "date": date, "task": f"dmc:{TASK}", "num_bins": 3, "seed": 0, "steps": args.steps,
      "warmup_steps": args.warmup_steps,
      "method": (f"wall-clock steps/s between the first per-episode CSV row at >= {args.warmup_steps} steps and the "
                 f"last training row, each row stamped by this script's monotonic clock (polled every "
                 f"{POLL_SECONDS} s) when it appears; sides run one after the other; evaluation only before "
                 "training (and after the last row for ours)"),
      "authors_steps_per_second": authors.get("steps_per_second"),
      "ours_steps_per_second": ours.get("steps_per_second"),
      "ratio_ours_over_authors": ratio,
      "authors_steps_per_cpu_second": authors.get("steps_per_cpu_second"),
      "ours_steps_per_cpu_second": ours.get("steps_per_cpu_second"),
      "cpu_ratio_ours_over_authors": (ours["steps_per_cpu_second"] / authors["steps_per_cpu_second"]
                                      if "steps_per_cpu_second" in ours and "steps_per_cpu_second" in authors
                                      else None),
      "authors": {**authors, "repo": "github.com/tseyde/decqn", **authors_git},
      "ours": {**ours, **ours_git},
      "host": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
      "side_by_side_command": shlex.join([sys.executable] + sys.argv),
  }
  if args.out:
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
      json.dump(report, f, indent=2)
      f.write("\n")
  for name, side in (("authors", authors), ("ours", ours)):
    if "steps_per_second" in side:
      print(f"{name}: {side['steps_per_second']:.1f} steps/s (steps {side['window_first_step']}-"
            f"{side['window_last_step']} in {side['window_seconds']:.1f} s; in-episode "
            f"{side['in_episode_steps_per_second']:.1f} steps/s; "
            f"{side.get('steps_per_cpu_second', float('nan')):.1f} steps per CPU-second, "
            f"{side.get('cores_busy', float('nan')):.2f} cores busy)")
    else:
      print(f"{name}: failed: {side.get('error')}")
  if ratio is None:
    return 1
  print(f"ratio (this project / authors): {ratio:.2f} wall-clock"
        + (f", {report['cpu_ratio_ours_over_authors']:.2f} per CPU-second"
           if report["cpu_ratio_ours_over_authors"] else ""))
  return 0


if __name__ == "__main__":
  sys.exit(main())
