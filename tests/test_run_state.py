"""decqn_acme.run_state and its checkpoint format, in process: what a crash, a corrupt file, another run's workdir
or another run's checkpoint do to a resume."""
import json
import os
import signal
import subprocess
import sys
import zipfile

import jax
import numpy as np
import pytest

from decqn_acme import run_state
from decqn_acme.checkpointing import Checkpointer, differences
from decqn_acme.errors import ConfigError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def template():
  """A real learner state (TrainingState of Haiku params, optax states, step, rng) for a tiny network."""
  from acme import specs
  from decqn_acme.agents.decqn.config import DecQNConfig
  spec = specs.EnvironmentSpec(
      observations=specs.Array((5,), np.float32),
      actions=specs.BoundedArray((2,), np.int32, 0, 2), rewards=specs.Array((), np.float32),
      discounts=specs.BoundedArray((), np.float32, 0.0, 1.0))
  return run_state.learner_template(DecQNConfig(hidden_size=16), spec)


SETTINGS = {"agent.num_bins": 3, "agent.env": "dmc:walker_walk", "env.obs_noise": 0.0, "env.extra": {}}
COUNTER = {"counts": {"actor_steps": 100, "learner_steps": 10}, "cache": {}}


def _perturbed(state, offset):
  return jax.tree_util.tree_map(lambda x: np.asarray(x) + np.asarray(offset, np.asarray(x).dtype), state)


def test_round_trip_rebuilds_the_same_pytree_without_pickle(template, tmp_path):
  state = _perturbed(template, 1)
  path = Checkpointer(str(tmp_path), SETTINGS).save(100, state, COUNTER)
  assert path.endswith(".npz")
  with np.load(path, allow_pickle=False) as data:  # every entry reads without pickle
    assert all(data[name] is not None for name in data.files)
  loaded = Checkpointer(str(tmp_path), SETTINGS).latest(template)
  assert loaded.step == 100 and loaded.counter == COUNTER
  assert jax.tree_util.tree_structure(loaded.learner) == jax.tree_util.tree_structure(template)
  assert type(loaded.learner) is type(template)
  for a, b in zip(jax.tree_util.tree_leaves(loaded.learner), jax.tree_util.tree_leaves(state)):
    assert np.array_equal(a, b) and np.asarray(a).dtype == np.asarray(b).dtype


def test_newest_corrupt_checkpoint_is_skipped_with_one_line(template, tmp_path):
  lines = []
  checkpointer = Checkpointer(str(tmp_path), SETTINGS, report=lines.append)
  checkpointer.save(100, _perturbed(template, 1), COUNTER)
  newest = checkpointer.save(200, _perturbed(template, 2), COUNTER)
  size = os.path.getsize(newest)
  with open(newest, "r+b") as f:  # a crash mid-write on a file system without atomic rename / a full disk
    f.truncate(size // 2)
  loaded = checkpointer.latest(template)
  assert loaded.step == 100
  assert len(lines) == 1 and os.path.basename(newest) in lines[0] and "unreadable" in lines[0]


def test_flipped_bytes_fail_the_crc_and_are_skipped(template, tmp_path):
  lines = []
  checkpointer = Checkpointer(str(tmp_path), SETTINGS, report=lines.append)
  checkpointer.save(100, template, COUNTER)
  newest = checkpointer.save(200, _perturbed(template, 2), COUNTER)
  with zipfile.ZipFile(newest) as archive:
    info = max(archive.infolist(), key=lambda i: i.file_size)
  with open(newest, "r+b") as f:
    f.seek(info.header_offset + 200)
    f.write(b"\xff" * 64)
  assert checkpointer.latest(template).step == 100 and len(lines) == 1


def test_no_readable_checkpoint_is_a_config_error(template, tmp_path):
  checkpointer = Checkpointer(str(tmp_path), SETTINGS, report=lambda line: None)
  path = checkpointer.save(100, template, COUNTER)
  with open(path, "wb") as f:
    f.write(b"")
  with pytest.raises(ConfigError, match="no readable learner checkpoint"):
    checkpointer.latest(template)


def test_newest_three_are_kept_and_no_temp_files_remain(template, tmp_path):
  checkpointer = Checkpointer(str(tmp_path), SETTINGS)
  for step in range(1, 6):
    checkpointer.save(step * 100, template, COUNTER)
  assert sorted(os.listdir(tmp_path)) == [f"ckpt-{s:012d}.npz" for s in (300, 400, 500)]


def test_checkpoint_of_other_settings_is_refused(template, tmp_path):
  Checkpointer(str(tmp_path), SETTINGS).save(100, template, COUNTER)
  with pytest.raises(ConfigError, match=r"--num_bins=5 \(the run has 3\)"):
    Checkpointer(str(tmp_path), {**SETTINGS, "agent.num_bins": 5}).latest(template)
  # A setting added since (absent from the checkpoint) does not make it unreadable.
  assert Checkpointer(str(tmp_path), {**SETTINGS, "agent.exploration": "authors"}).latest(template).step == 100


def test_checkpoint_of_another_learner_is_refused(template, tmp_path):
  Checkpointer(str(tmp_path), SETTINGS).save(100, template, COUNTER)
  other = template._replace(params=jax.tree_util.tree_map(lambda x: np.zeros((3,) + np.shape(x)), template.params))
  with pytest.raises(ConfigError, match="does not fit this learner"):
    Checkpointer(str(tmp_path), SETTINGS).latest(other)


def test_old_pickle_checkpoints_are_refused_without_unpickling(tmp_path):
  marker = tmp_path / "ran"
  with open(tmp_path / "ckpt-000000000100.pkl", "wb") as f:  # a pickle that would run code when loaded
    f.write(b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR.")
  with pytest.raises(ConfigError, match="old pickle format"):
    Checkpointer(str(tmp_path), SETTINGS).latest()
  assert not marker.exists()


def _resolved(**agent):
  return {"agent": {"env": "dmc:walker_walk", "num_bins": 3, "num_steps": 1000, "eval_every": 100, **agent},
          "run": {"workdir": "/a", "launch": "single", "num_actors": 1, "checkpoint_every_seconds": 300.0,
                  "env_options": {"obs": "state", "obs_noise": 0.0, "reward_noise": 0.0, "extra": [["k", -100]]}},
          "environment": {"observation_shape": [24], "num_action_dims": 6, "num_bins": 3}}


def test_config_comparison_names_flags_and_ignores_resumable_and_new_fields():
  old = run_state.identity(_resolved())
  resumed = _resolved(num_steps=5000, eval_every=50)
  resumed["run"].update(workdir="/b", launch="local_mp", num_actors=4, checkpoint_every_seconds=10.0)
  assert differences(old, run_state.identity(resumed)) == []
  assert differences(old, run_state.identity(_resolved(exploration="authors"))) == []  # a field added since
  changed = _resolved(num_bins=5, env="dmc:cheetah_run")
  changed["run"]["env_options"].update(obs_noise=0.1, extra=[["k", -10]])
  assert {flag for flag, _, _ in differences(old, run_state.identity(changed))} == {
      "--env", "--num_bins", "--obs_noise", "--k"}


def test_check_same_run_leaves_config_json_alone(tmp_path):
  run_state.write_config(str(tmp_path), _resolved())
  before = (tmp_path / "config.json").read_text()
  with pytest.raises(ConfigError, match=r"--num_bins=5 \(the run has 3\).*new --workdir"):
    run_state.start(str(tmp_path), _resolved(num_bins=5))
  assert (tmp_path / "config.json").read_text() == before
  lock, checkpoint = run_state.start(str(tmp_path), _resolved(num_steps=10_000))
  lock.release()
  assert checkpoint is None and json.loads((tmp_path / "config.json").read_text())["agent"]["num_steps"] == 10_000


def test_lock_refuses_a_second_run_with_its_pid(tmp_path):
  lock = run_state.WorkdirLock(str(tmp_path))
  try:
    with pytest.raises(ConfigError, match=rf"in use by another run \(pid {os.getpid()}, started 20"):
      run_state.WorkdirLock(str(tmp_path))
  finally:
    lock.release()
  run_state.WorkdirLock(str(tmp_path)).release()  # released: free again


def test_lock_of_a_killed_run_is_released(tmp_path):
  code = ("import os, signal, sys; from decqn_acme import run_state; "
          f"lock = run_state.WorkdirLock({str(tmp_path)!r}); print('locked', flush=True); "
          "os.kill(os.getpid(), signal.SIGKILL)")
  result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
  assert result.returncode == -signal.SIGKILL and "locked" in result.stdout, result.stderr
  run_state.WorkdirLock(str(tmp_path)).release()


def test_workdir_under_a_regular_file_is_refused(tmp_path):
  (tmp_path / "file").write_text("")
  with pytest.raises(ConfigError, match="cannot be used: Not a directory"):
    run_state.prepare_workdir(str(tmp_path / "file" / "run"))


def test_read_only_workdir_is_refused(tmp_path):
  directory = tmp_path / "ro"
  directory.mkdir()
  directory.chmod(0o500)
  try:
    probe = directory / "probe"
    try:
      probe.write_text("")
      probe.unlink()
      pytest.skip("running as root: permission bits do not stop writes here")
    except PermissionError:
      pass
    with pytest.raises(ConfigError, match="cannot be used: Permission denied"):
      run_state.prepare_workdir(str(directory))
  finally:
    directory.chmod(0o700)


def test_status_is_written_atomically_and_cleared(tmp_path):
  run_state.write_status(str(tmp_path), status="finished", actor_steps=10)
  assert run_state.read_status(str(tmp_path))["status"] == "finished"
  assert [name for name in os.listdir(tmp_path) if name.endswith(".tmp")] == []
  run_state.clear_status(str(tmp_path))
  assert run_state.read_status(str(tmp_path)) == {}
