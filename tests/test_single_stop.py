"""--launch=single: Ctrl-C saves a checkpoint and exits 130; the same command then resumes where it stopped."""
import csv
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARGS = ["--env=dmc:cartpole_balance", "--min_replay_size=200", "--eval_episodes=1", "--eval_every=2000",
        "--hidden_size=32", "--batch_size=32", "--learner_log_every_seconds=1"]


def _start(workdir, num_steps):
  return subprocess.Popen([sys.executable, "-m", "launch.train", f"--workdir={workdir}", f"--num_steps={num_steps}",
                           *ARGS], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=dict(os.environ, JAX_PLATFORMS="cpu"))


def test_ctrl_c_checkpoints_and_resumes(tmp_path):
  workdir = tmp_path / "run"
  process = _start(workdir, 1_000_000)
  try:
    _interrupt_and_resume(workdir, process)
  finally:
    if process.poll() is None:
      process.kill()


def _interrupt_and_resume(workdir, process):
  actor_log = workdir / "logs" / "actor" / "logs.csv"
  deadline = time.time() + 300
  # One finished (1000-step) episode logged, past the 200-step warm-up: the learner is stepping.
  while time.time() < deadline and not (actor_log.exists() and len(actor_log.read_text().splitlines()) >= 2):
    assert process.poll() is None, process.stdout.read()[-3000:]
    time.sleep(0.5)
  time.sleep(1.0)  # mid-episode (the second one)
  process.send_signal(signal.SIGINT)
  output, _ = process.communicate(timeout=60)
  assert process.returncode == 130, output[-3000:]
  assert "Traceback" not in output, output[-3000:]
  checkpoints = os.listdir(workdir / "checkpoints" / "learner")
  assert checkpoints, "no checkpoint after Ctrl-C"

  with open(actor_log) as f:
    steps_at_stop = max(int(r["actor_steps"]) for r in csv.DictReader(f))
  # One more 1000-step episode: past the stop, to a final evaluation.
  resumed = _start(workdir, steps_at_stop + 1000)
  output, _ = resumed.communicate(timeout=600)
  assert resumed.returncode == 0, output[-3000:]
  assert "resumed from" in output
  with open(workdir / "logs" / "evaluator" / "logs.csv") as f:
    eval_steps = [int(r["actor_steps"]) for r in csv.DictReader(f)]
  assert eval_steps == sorted(eval_steps) and eval_steps[-1] >= steps_at_stop + 1000, eval_steps
