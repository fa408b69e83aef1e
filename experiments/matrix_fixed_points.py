"""Which joint actions can DecQN settle at in a 1-step matrix game? A closed-form answer, to read next to the runs.

In a 1-step game the TD target is the reward itself (the episode terminates), so a decoupled critic
Q(a1, a2) = (Q1(a1) + Q2(a2)) / 2 fitted by least squares to data from a product behaviour policy p1 x p2 has the
closed form (the additive / ANOVA projection under independent inputs):

    Q1(a1) = 2 E_{a2 ~ p2}[R(a1, a2)] + c,    Q2(a2) = 2 E_{a1 ~ p1}[R(a1, a2)] - c.

Per-dimension epsilon-greedy (the project's actor) gives p_j = epsilon / n + (1 - epsilon) onehot(g_j) around the
greedy joint action g = (g1, g2). g is a *fixed point* of training when each agent's greedy action is still the
argmax of its own fitted utility. This ignores what the real learner adds (Huber loss, prioritized replay's
reweighting, function approximation, the path from the initial network), so it predicts where the dynamics can
rest, not which of several rest points a seed reaches.

    python -m experiments.matrix_fixed_points            # the table for the climbing and penalty games

What it shows: with the paper's epsilon = 0.5, the climbing game's fixed points are (-1,-1) and (+1,+1) and the
penalty game (k = -100) has only (0,0); with a small per-dimension epsilon (0.05), (0,0) replaces (+1,+1) in the
climbing game and the penalty game's two optima become fixed points as well.
"""
import argparse
import itertools
import sys
from typing import List, Optional, Sequence, Tuple

import numpy as np

from decqn_acme.environments.matrix_games import CLIMBING, penalty_matrix

ACTIONS = (-1, 0, 1)  # the rows / columns of the 3x3 games, in index order


def behaviour(greedy: int, epsilon: float, num_actions: int = 3) -> np.ndarray:
  """Per-dimension epsilon-greedy: uniform with probability epsilon, else the greedy action."""
  p = np.full(num_actions, epsilon / num_actions)
  p[greedy] += 1.0 - epsilon
  return p


def fitted_utilities(payoff: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
  """Least-squares decoupled utilities (up to the constant that cancels in each argmax)."""
  return payoff @ p2, p1 @ payoff


def fixed_points(payoff: np.ndarray, epsilon: float) -> List[Tuple[Tuple[int, int], float]]:
  """[((a1, a2), payoff)] for every greedy joint action that is its own best response under the fit."""
  n1, n2 = payoff.shape
  points = []
  for g1, g2 in itertools.product(range(n1), range(n2)):
    u1, u2 = fitted_utilities(payoff, behaviour(g1, epsilon, n1), behaviour(g2, epsilon, n2))
    if np.argmax(u1) == g1 and np.argmax(u2) == g2:
      points.append(((ACTIONS[g1], ACTIONS[g2]), float(payoff[g1, g2])))
  return points


def table(epsilons: Sequence[float]) -> str:
  games = (("climbing", CLIMBING), ("penalty k=-100", penalty_matrix(-100.0)), ("penalty k=0", penalty_matrix(0.0)))
  lines = ["| game | epsilon | fixed points (a1, a2): payoff |", "|---|---|---|"]
  for (name, payoff), epsilon in itertools.product(games, epsilons):
    cells = ", ".join(f"({a1:+d},{a2:+d}): {r:g}" for (a1, a2), r in fixed_points(payoff, epsilon))
    lines.append(f"| {name} | {epsilon:g} | {cells} |")
  return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--epsilons", default="0.5,0.3,0.1,0.05",
                      help="comma-separated per-dimension epsilons (each in [0, 1])")
  args = parser.parse_args(argv)
  try:
    epsilons = [float(e) for e in args.epsilons.split(",")]
  except ValueError:
    parser.error(f"--epsilons={args.epsilons!r}: expected comma-separated numbers in [0, 1]")
  if not all(0.0 <= e <= 1.0 for e in epsilons):
    parser.error(f"--epsilons={args.epsilons!r}: every epsilon must be in [0, 1]")
  print(table(epsilons))
  return 0


if __name__ == "__main__":
  sys.exit(main())
