"""Real Launchpad programs: local_mp with 2 actor processes, test_mt threads, resume, SIGINT.

Every launch is the real `decqn-train` command in a subprocess; processes it starts are found by a tag in their
environment (Launchpad passes the launcher's environment to every node), so a leftover process cannot hide.
"""
import csv
import os
import signal
import subprocess
import sys
import time
import uuid

import psutil
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAST = ["--env=dmc:cartpole_balance", "--min_replay_size=300", "--eval_episodes=1", "--hidden_size=64",
        "--batch_size=64", "--learner_log_every_seconds=1", "--progress_every_seconds=2"]


def _tagged(tag: str):
  found = []
  for process in psutil.process_iter(["pid"]):
    try:
      if process.environ().get("DECQN_TEST_TAG") == tag:
        found.append(process)
    except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
      pass
  return found


_STARTED = []  # (process, tag) of every launch, so a failing test cannot leave its program running


@pytest.fixture(autouse=True)
def _kill_what_a_test_left_running():
  yield
  while _STARTED:
    process, tag = _STARTED.pop()
    if process.poll() is None:
      os.killpg(process.pid, signal.SIGKILL)
    for leftover in _tagged(tag):
      leftover.kill()


def _start(workdir, args, tag):
  env = dict(os.environ, DECQN_TEST_TAG=tag, JAX_PLATFORMS="cpu")
  process = subprocess.Popen([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *FAST, *args], cwd=ROOT,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True)
  _STARTED.append((process, tag))
  return process


def _finish(process, timeout=480):
  try:
    output, _ = process.communicate(timeout=timeout)
  except subprocess.TimeoutExpired:
    os.killpg(process.pid, signal.SIGKILL)
    raise
  return process.returncode, output


def _assert_no_leftovers(tag):
  deadline = time.time() + 15
  while _tagged(tag) and time.time() < deadline:
    time.sleep(0.5)
  leftovers = _tagged(tag)
  for process in leftovers:
    process.kill()
  assert not leftovers, f"processes left behind: {[p.pid for p in leftovers]}"


def _rows(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_local_mp_two_actors_then_resume(tmp_path):
  """2 actor processes to 2000 steps, then the same command to 4000: logs, counters and replay continue."""
  workdir, tag = tmp_path / "run", uuid.uuid4().hex
  code, output = _finish(_start(workdir, ["--launch=local_mp", "--num_actors=2", "--num_steps=2000",
                                          "--eval_every=1000"], tag))
  assert code == 0, output[-3000:]
  _assert_no_leftovers(tag)
  actor_rows = _rows(workdir / "logs" / "actor" / "logs.csv")
  assert {row["actor_id"] for row in actor_rows} == {"0", "1"}
  eval_rows = _rows(workdir / "logs" / "evaluator" / "logs.csv")
  assert [int(r["actor_steps"]) for r in eval_rows][0] == 0 and int(eval_rows[-1]["actor_steps"]) >= 2000
  for column in ("episode_return", "episode_return_std"):
    assert column in eval_rows[0]
  learner_rows = _rows(workdir / "logs" / "learner" / "logs.csv")
  assert learner_rows and {"learner_steps", "loss", "sgd_steps_per_s", "replay_size",
                           "samples_per_insert_achieved"} <= set(learner_rows[0])
  for group in ("learner", "replay", "counter", "evaluator", "actor"):
    assert (workdir / "processes" / group).exists(), f"no process output for {group}"
  assert os.listdir(workdir / "checkpoints" / "replay"), "the replay table was not checkpointed"
  first_learner_steps = int(learner_rows[-1]["learner_steps"])

  tag2 = uuid.uuid4().hex
  code, output = _finish(_start(workdir, ["--launch=local_mp", "--num_actors=2", "--num_steps=4000",
                                          "--eval_every=1000"], tag2))
  assert code == 0, output[-3000:]
  _assert_no_leftovers(tag2)
  eval_steps = [int(r["actor_steps"]) for r in _rows(workdir / "logs" / "evaluator" / "logs.csv")]
  assert eval_steps == sorted(eval_steps) and eval_steps.count(0) == 1, f"eval curve restarted: {eval_steps}"
  assert eval_steps[-1] >= 4000
  learner_rows = _rows(workdir / "logs" / "learner" / "logs.csv")
  resumed = [r for r in learner_rows if int(r["learner_steps"]) > first_learner_steps]
  assert resumed, "learner steps did not continue"
  assert int(resumed[0]["replay_size"]) >= 1000, "replay contents were not restored"


def test_sigint_stops_everything_and_stays_resumable(tmp_path):
  workdir, tag = tmp_path / "run", uuid.uuid4().hex
  process = _start(workdir, ["--launch=local_mp", "--num_actors=2", "--num_steps=1000000", "--eval_every=100000",
                             "--checkpoint_every_seconds=5"], tag)
  learner_log = workdir / "logs" / "learner" / "logs.csv"
  deadline = time.time() + 600  # start-up (imports, XLA compiles, min replay) is slow on a loaded 2-core machine
  while time.time() < deadline and not (learner_log.exists() and len(_rows(learner_log)) >= 2):
    assert process.poll() is None, process.stdout.read()[-3000:]
    time.sleep(1)
  assert learner_log.exists(), "the learner never logged"
  os.killpg(process.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground process group
  start = time.time()
  code, output = _finish(process, timeout=60)
  assert time.time() - start < 30, "stopping took too long"
  assert code == 130, output[-3000:]
  _assert_no_leftovers(tag)
  assert os.listdir(workdir / "checkpoints" / "learner"), "no learner checkpoint after SIGINT"

  tag2 = uuid.uuid4().hex
  steps_before = int(float(_rows(learner_log)[-1]["learner_steps"]))
  code, output = _finish(_start(workdir, ["--launch=local_mt", "--num_actors=1", "--num_steps=2000",
                                          "--eval_every=100000"], tag2))
  assert code == 0, output[-3000:]
  _assert_no_leftovers(tag2)
  assert int(float(_rows(learner_log)[-1]["learner_steps"])) >= steps_before


@pytest.mark.parametrize("launch", ["test_mt"])
def test_threaded_program_learner_steps_on_actor_data(tmp_path, launch):
  """The learner node, in threads, steps on transitions real actor nodes inserted, and the program stops."""
  workdir, tag = tmp_path / "run", uuid.uuid4().hex
  code, output = _finish(_start(workdir, [f"--launch={launch}", "--num_actors=2", "--num_steps=2000",
                                          "--eval_every=1000"], tag))
  assert code == 0, output[-3000:]
  learner_rows = _rows(workdir / "logs" / "learner" / "logs.csv")
  assert int(learner_rows[-1]["learner_steps"]) > 0 and float(learner_rows[-1]["replay_size"]) > 300
  assert float(learner_rows[-1]["samples_per_insert_achieved"]) > 0
