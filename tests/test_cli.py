"""decqn-train's bad-input contract: one clear error line on stderr, exit code 2, nothing started or written."""
import os
import subprocess
import sys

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


def _run(args, workdir):
  env = dict(os.environ, JAX_PLATFORMS="cpu")
  return subprocess.run([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *args], cwd=ROOT, env=env,
                        capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args,expected", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_clear_line_and_exit_2(args, expected, tmp_path):
  workdir = tmp_path / "run"
  result = _run(args, workdir)
  assert result.returncode == 2, result.stderr[-2000:]
  errors = [line for line in result.stderr.splitlines() if line.startswith("decqn-train: error:")]
  assert len(errors) == 1, result.stderr[-2000:]
  assert expected in errors[0]
  assert not workdir.exists(), "nothing may be written before the configuration is valid"
