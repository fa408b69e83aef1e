"""Short real training runs (single process, real MuJoCo physics) that must reach a return random play does not.

Both are TRAIN_RUNS of tests/conftest.py: trained (through decqn-train's own parse -> main path) in the one
background subprocess of the suite's single-process runs, while earlier tests run."""
import csv
import os

import pytest

TRAIN_RUNS = {
    # Smaller network and a higher update ratio than the paper so it fits in a test (~2 minutes on 2 cores).
    "learning_cartpole_balance": ["--env=dmc:cartpole_balance", "--num_steps=15000", "--eval_every=2500",
                                  "--eval_episodes=2", "--hidden_size=128", "--batch_size=64",
                                  "--samples_per_insert=64", "--min_replay_size=500", "--learning_rate=1e-3"],
    "learning_two_step": ["--env=matrix:two_step", "--num_steps=3000", "--eval_every=500", "--eval_episodes=1",
                          "--hidden_size=64", "--batch_size=32", "--min_replay_size=100", "--learning_rate=1e-3"],
}


def _curve(train_runs, name):
  result = train_runs.get(name)
  assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
  with open(os.path.join(result.workdir, "logs", "evaluator", "logs.csv")) as f:
    return result.workdir, [(int(r["actor_steps"]), float(r["episode_return"])) for r in csv.DictReader(f)]


@pytest.mark.train_runs("learning_cartpole_balance")
def test_cartpole_balance_learns(train_runs):
  """Untrained greedy and random play score ~200-350 on balance; DecQN passes 550 within 15k steps."""
  _, curve = _curve(train_runs, "learning_cartpole_balance")
  assert curve[0][0] == 0 and curve[-1][0] == 15000
  assert curve[0][1] < 400, f"untrained policy already good? {curve}"
  assert max(r for _, r in curve[1:]) > 550, f"did not learn: {curve}"


@pytest.mark.train_runs("learning_two_step")
def test_two_step_matrix_game_reaches_the_optimum(train_runs):
  """Paper, matrix games: with epsilon 0.5 (the matrix-game default) DecQN finds the optimal return 8."""
  workdir, curve = _curve(train_runs, "learning_two_step")
  assert curve[-1][1] == 8.0, f"final greedy return {curve[-1][1]} != 8: {curve}"
  with open(os.path.join(workdir, "config.json")) as f:
    text = f.read()
  assert '"epsilon": 0.5' in text and '"n_step": 1' in text, "matrix-game defaults not applied"
