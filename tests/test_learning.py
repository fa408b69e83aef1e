"""Short real training runs (single process, real MuJoCo physics) that must reach a return random play does not."""
import csv
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _train(workdir, *args):
  result = subprocess.run([sys.executable, "-m", "launch.train", f"--workdir={workdir}", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=900, env=dict(os.environ, JAX_PLATFORMS="cpu"))
  assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
  with open(os.path.join(workdir, "logs", "evaluator", "logs.csv")) as f:
    return [(int(r["actor_steps"]), float(r["episode_return"])) for r in csv.DictReader(f)]


def test_cartpole_balance_learns(tmp_path):
  """Untrained greedy and random play score ~200-350 on balance; DecQN passes 550 within 15k steps.

  Smaller network and a higher update ratio than the paper so it fits in a test (~2 minutes on 2 cores).
  """
  curve = _train(tmp_path / "run", "--env=dmc:cartpole_balance", "--num_steps=15000", "--eval_every=2500",
                 "--eval_episodes=2", "--hidden_size=128", "--batch_size=64", "--samples_per_insert=64",
                 "--min_replay_size=500", "--learning_rate=1e-3")
  assert curve[0][0] == 0 and curve[-1][0] == 15000
  assert curve[0][1] < 400, f"untrained policy already good? {curve}"
  assert max(r for _, r in curve[1:]) > 550, f"did not learn: {curve}"


def test_two_step_matrix_game_reaches_the_optimum(tmp_path):
  """Paper, matrix games: with epsilon 0.5 (the matrix-game default) DecQN finds the optimal return 8."""
  curve = _train(tmp_path / "run", "--env=matrix:two_step", "--num_steps=3000", "--eval_every=500",
                 "--eval_episodes=1", "--hidden_size=64", "--batch_size=32", "--min_replay_size=100",
                 "--learning_rate=1e-3")
  assert curve[-1][1] == 8.0, f"final greedy return {curve[-1][1]} != 8: {curve}"
  with open(os.path.join(tmp_path, "run", "config.json")) as f:
    text = f.read()
  assert '"epsilon": 0.5' in text and '"n_step": 1' in text, "matrix-game defaults not applied"
