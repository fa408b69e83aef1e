"""decqn-train on an existing workdir: a resumed single run keeps its replay and writes status.json; a corrupt,
foreign, old-format or in-use workdir, and bad noise flags, get one line on stderr and exit 2 before anything
starts or is written."""
import glob
import json
import os
import shutil
import subprocess
import sys

import pytest

from decqn_acme import run_state

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARGS = ["--env=dmc:cartpole_balance", "--min_replay_size=200", "--eval_episodes=1", "--eval_every=1000",
        "--hidden_size=32", "--batch_size=32"]
BANNER = "Gym has been unmaintained"


def _train(workdir, *args, timeout=300):
  return subprocess.run([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *ARGS, *args], cwd=ROOT,
                        env=dict(os.environ, JAX_PLATFORMS="cpu"), capture_output=True, text=True, timeout=timeout)


def _one_error(result, expected):
  assert result.returncode == 2, (result.stdout + result.stderr)[-3000:]
  errors = [line for line in result.stderr.splitlines() if line.startswith("decqn-train: error:")]
  assert len(errors) == 1, result.stderr[-3000:]
  assert expected in errors[0], errors[0]
  assert "Traceback" not in result.stderr
  return errors[0]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
  """A short single-process run that finished (1000 actor steps): the workdir the other tests copy."""
  workdir = tmp_path_factory.mktemp("finished") / "run"
  result = _train(workdir, "--num_steps=1000")
  assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
  return workdir, result


def _copy(finished_run, tmp_path):
  workdir = tmp_path / "run"
  shutil.copytree(finished_run[0], workdir)
  return workdir


def test_single_run_writes_status_checkpoints_and_no_gym_banner(finished_run):
  workdir, result = finished_run
  assert BANNER not in result.stderr and BANNER not in result.stdout
  status = json.loads((workdir / "status.json").read_text())
  assert status["status"] == "finished" and status["actor_steps"] >= 1000
  assert glob.glob(str(workdir / "checkpoints" / "learner" / "ckpt-*.npz"))
  assert os.listdir(workdir / "checkpoints" / "replay" / "single"), "the in-process replay table was not saved"


def test_resumed_single_run_continues_with_its_replay(finished_run, tmp_path):
  workdir = _copy(finished_run, tmp_path)
  result = _train(workdir, "--num_steps=2000", "--eval_every=500")  # eval_every may change on resume
  assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
  resumed = [line for line in result.stdout.splitlines() if "resumed from" in line]
  assert resumed and "replay table restored with" in resumed[0], result.stdout[-2000:]
  assert int(resumed[0].split("restored with ")[1].split()[0]) >= 1000, resumed[0]
  assert json.loads((workdir / "status.json").read_text())["actor_steps"] >= 2000


def test_corrupt_newest_checkpoint_is_skipped_and_none_readable_exits_2(finished_run, tmp_path):
  workdir = _copy(finished_run, tmp_path)
  learner_dir = workdir / "checkpoints" / "learner"
  (good,) = glob.glob(str(learner_dir / "ckpt-*.npz"))
  newest = learner_dir / "ckpt-999999999999.npz"
  shutil.copy(good, newest)
  with open(newest, "r+b") as f:  # a crash mid-write / a full disk
    f.truncate(os.path.getsize(newest) // 3)
  result = _train(workdir, "--num_steps=1000")
  assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
  skipped = [line for line in result.stderr.splitlines() if "skipped checkpoint" in line]
  assert len(skipped) == 1 and "ckpt-999999999999.npz" in skipped[0], result.stderr[-2000:]
  assert f"resumed from {good}" in result.stdout

  config_before = (workdir / "config.json").read_text()
  with open(good, "r+b") as f:
    f.truncate(100)
  os.remove(newest)
  _one_error(_train(workdir, "--num_steps=1000"), "no readable learner checkpoint")
  assert (workdir / "config.json").read_text() == config_before


def test_other_agent_flags_are_refused_before_config_json_is_touched(finished_run, tmp_path):
  workdir = _copy(finished_run, tmp_path)
  before = (workdir / "config.json").read_text()
  status_before = (workdir / "status.json").read_text()
  line = _one_error(_train(workdir, "--num_steps=2000", "--num_bins=5"), "--num_bins=5 (the run has 3)")
  assert "new --workdir" in line
  line = _one_error(_train(workdir, "--env=dmc:cartpole_swingup"), "--env='dmc:cartpole_swingup'")
  assert (workdir / "config.json").read_text() == before
  assert (workdir / "status.json").read_text() == status_before


def test_checkpoint_of_other_settings_is_refused(finished_run, tmp_path):
  """config.json replaced (or the checkpoints copied from another run): the checkpoint's fingerprint decides."""
  workdir = _copy(finished_run, tmp_path)
  (workdir / "config.json").unlink()  # as if the run's config.json was lost or replaced
  _one_error(_train(workdir, "--discount=0.5"), "--discount=0.5 (the run has 0.99)")


def test_old_pickle_checkpoints_are_refused(tmp_path):
  learner_dir = tmp_path / "run" / "checkpoints" / "learner"
  learner_dir.mkdir(parents=True)
  (learner_dir / "ckpt-000000001000.pkl").write_bytes(b"not unpickled")
  _one_error(_train(tmp_path / "run"), "old pickle format")


def test_workdir_in_use_is_refused_with_the_other_runs_pid(tmp_path):
  workdir = tmp_path / "run"
  workdir.mkdir()
  lock = run_state.WorkdirLock(str(workdir))  # this test process stands for the running decqn-train
  try:
    _one_error(_train(workdir), f"is in use by another run (pid {os.getpid()}, started ")
  finally:
    lock.release()
  assert not (workdir / "config.json").exists()


def test_workdir_under_a_regular_file_is_refused(tmp_path):
  (tmp_path / "file").write_text("")
  _one_error(_train(tmp_path / "file" / "run"), "cannot be used: Not a directory")


@pytest.mark.parametrize("flag", ["--obs_noise=-0.1", "--reward_noise=-1"])
def test_negative_noise_is_refused(flag, tmp_path):
  _one_error(_train(tmp_path / "run", flag), f"{flag.split('=')[0]}=")
  assert not (tmp_path / "run").exists()
