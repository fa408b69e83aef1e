"""Every suite and variant trains end to end through decqn-train's own path (short single-process runs), and a
distributed launch works beyond dm_control: tiny budgets, the point is that all parts connect.

The single-process runs are TRAIN_RUNS of tests/conftest.py: trained one after the other in one background
subprocess (tests/train_batch.py, launch.train's parse -> main per run), paying the imports once; the local_mt
program stays a `python -m launch.train` subprocess of its own (Launchpad's threads own that process)."""
import csv
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ["--hidden_size=32", "--batch_size=16", "--min_replay_size=50", "--eval_episodes=1", "--eval_every=100000",
        "--max_replay_size=5000", "--learner_log_every_seconds=0.5"]

CASES = {
    "metaworld": ["--env=metaworld:door-open-v3", "--num_steps=600"],
    # Also the run tests/test_video.py films (one run for both): 100-step episodes, a video at 0 and at the end.
    "gym_halfcheetah": ["--env=gym:HalfCheetah-v5", "--max_episode_steps=100", "--num_steps=300",
                        "--video_every=250"],
    "matrix_penalty_1kstep_state": ["--env=matrix:penalty", "--variant=1kstep", "--reward_space=state",
                                    "--num_steps=1000", "--k=-50"],
    "matrix_climbing_optimistic": ["--env=matrix:climbing", "--optimistic", "--num_steps=300"],
    "c51_head": ["--env=dmc:cartpole_swingup", "--head=c51", "--num_atoms=11", "--v_min=-10", "--v_max=10",
                 "--num_steps=1000"],
    "joint_dqn": ["--env=dmc:cheetah_run", "--algorithm=dqn", "--num_steps=1000"],
    "bdq_no_per_no_double_n1": ["--env=dmc:reacher_easy", "--aggregation=none", "--noprioritized", "--nodouble_q",
                                "--n_step=1", "--num_bins=21", "--num_steps=1000"],
    "hgqn_sum_noise": ["--env=dmc:cartpole_swingup", "--aggregation=sum", "--obs_noise=0.1", "--reward_noise=0.1",
                       "--num_steps=1000"],
    # 0.5 SGD steps per env step (the others: 2): the conv learner's steps dominate this run's time.
    "pixels": ["--env=dmc:cartpole_swingup", "--obs=pixels", "--num_steps=300", "--samples_per_insert=8",
               "--conv_channels=8", "--bottleneck_size=16"],
}
LOCAL_MT = ["--env=matrix:two_step", "--launch=local_mt", "--num_actors=1", "--num_steps=400"]
TRAIN_RUNS = {f"e2e_{name}": [*TINY, *args] for name, args in CASES.items()}


def _train(workdir, args):
  return subprocess.run([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *TINY, *args], cwd=ROOT,
                        capture_output=True, text=True, timeout=600, env=dict(os.environ, JAX_PLATFORMS="cpu"))


def _check_logs(name, workdir):
  with open(workdir / "logs" / "evaluator" / "logs.csv") as f:
    rows = list(csv.DictReader(f))
  assert rows and int(rows[-1]["actor_steps"]) >= 300
  with open(workdir / "logs" / "learner" / "logs.csv") as f:
    learner_rows = list(csv.DictReader(f))
  assert learner_rows, "the learner never logged"
  if name == "metaworld":
    assert "success" in rows[0], "MetaWorld evaluations must log success"


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.train_runs(f"e2e_{name}"))
                                  for name in sorted(CASES)])
def test_trains_end_to_end(name, train_runs):
  result = train_runs.get(f"e2e_{name}")
  assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
  assert "[decqn] done: " in result.stdout, result.stdout[-2000:]
  _check_logs(name, pathlib.Path(result.workdir))


def test_local_mt_matrix_trains_end_to_end(tmp_path):
  workdir = tmp_path / "run"
  result = _train(workdir, LOCAL_MT)
  assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
  _check_logs("local_mt_matrix", workdir)
