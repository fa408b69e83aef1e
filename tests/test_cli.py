"""decqn-train's bad-input contract: one clear error line on stderr, exit code 2, nothing started or written.

Every bad input goes through decqn-train's own parse -> main path (what absl's app.run calls) in this process, with
the absl flags reset before and after; a few cases also run as the real `python -m launch.train` subprocess, so the
process exit code path stays tested (a subprocess pays ~5-15 s of imports per case).
"""
import os
import subprocess
import sys
import types

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BAD_INPUTS = [
    (["--env=dmc:walker_wlak"], "unknown dmc task 'walker_wlak'; allowed: dmc:acrobot_swingup"),
    (["--env=atari:pong"], "unknown suite 'atari'; allowed suites: dmc"),
    (["--env=walker_walk"], "expected SUITE:TASK"),
    (["--num_bins=1"], "--num_bins=1: need at least 2 bins"),
    (["--batch_size=0"], "--batch_size=0: must be a positive integer"),
    (["--num_steps=-5"], "--num_steps=-5: must be a positive integer"),
    (["--learning_rate=0"], "--learning_rate=0.0: must be > 0"),
    (["--num_steps=abc"], "flag --num_steps=abc"),
    (["--no_such_flag=1"], "no_such_flag"),
    (["--head=iqn"], "--head='iqn' is not supported; allowed: scalar, c51"),
    (["--aggregation=max"], "allowed: mean, sum, none"),
    (["--epsilon=1.5"], "--epsilon=1.5: must be in [0, 1]"),
    (["--min_replay_size=2000000"], "exceeds --max_replay_size"),
    (["--launch=slurm"], "--launch='slurm' is not supported; allowed: single, local_mp"),
    (["--num_actors=0", "--launch=local_mp"], "--num_actors=0"),
    (["--algorithm=dqn", "--env=dmc:dog_run"], "3**38"),
    (["--obs=pixels", "--env=dmc:cartpole_swingup", "--max_replay_size=100000000"], "the largest --max_replay_size"),
    (["--env=matrix:penalty", "--variant=2step"], "variant"),
    (["positional"], "unexpected arguments"),
    (["--video_every=-1"], "--video_every=-1: must be >= 0"),
    (["--env=matrix:two_step", "--video_every=100"], "'matrix' tasks have no rendering"),
]
# Also run as a real subprocess: a validation error, an absl flag-parse error and main's own argv check.
SUBPROCESS_CASES = ["--env=dmc:walker_wlak", "--num_steps=abc", "positional"]


def _check(returncode, stderr, expected, workdir):
  assert returncode == 2, stderr[-2000:]
  errors = [line for line in stderr.splitlines() if line.startswith("decqn-train: error:")]
  assert len(errors) == 1, stderr[-2000:]
  assert expected in errors[0]
  assert not workdir.exists(), "nothing may be written before the configuration is valid"


class _Started(Exception):
  """A bad input got past validation: the run would have started."""


@pytest.fixture
def train_in_process(monkeypatch):
  """argv -> exit code of decqn-train's parse -> main path, run in this process; nothing may start."""
  from absl import flags
  import launch
  from launch import train

  def started(*args, **kwargs):
    raise _Started("decqn-train started a run on a bad input")

  for name, attr in (("single", "run"), ("program", "launch")):  # the launch modules main imports lazily
    fake = types.ModuleType(f"launch.{name}")
    setattr(fake, attr, started)
    monkeypatch.setitem(sys.modules, f"launch.{name}", fake)
    monkeypatch.setattr(launch, name, fake, raising=False)
  monkeypatch.setattr(train.signals, "stop_on_signals", started)

  def run(argv):
    flags.FLAGS.unparse_flags()
    try:
      train.main(train._parse(["decqn-train", *argv]))  # pylint: disable=protected-access
    except SystemExit as exit_:
      return exit_.code
    finally:
      flags.FLAGS.unparse_flags()
    return 0

  return run


@pytest.mark.parametrize("args,expected", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_clear_line_and_exit_2(args, expected, tmp_path, train_in_process, capsys):
  workdir = tmp_path / "run"
  code = train_in_process([f"--workdir={workdir}", *args])
  _check(code, capsys.readouterr().err, expected, workdir)


@pytest.mark.parametrize("args,expected", [case for case in BAD_INPUTS if case[0][0] in SUBPROCESS_CASES],
                         ids=[a[0] for a, _ in BAD_INPUTS if a[0] in SUBPROCESS_CASES])
def test_bad_input_exits_2_from_the_real_command(args, expected, tmp_path):
  workdir = tmp_path / "run"
  result = subprocess.run([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *args], cwd=ROOT,
                          env=dict(os.environ, JAX_PLATFORMS="cpu"), capture_output=True, text=True, timeout=120)
  _check(result.returncode, result.stderr, expected, workdir)
