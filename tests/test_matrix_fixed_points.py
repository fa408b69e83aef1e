"""experiments/matrix_fixed_points.py against utilities computed by hand."""
import numpy as np
import pytest

from experiments import matrix_fixed_points as mfp
from decqn_acme.environments.matrix_games import CLIMBING, penalty_matrix


def test_fitted_utilities_by_hand():
  # Agent 2 greedy at 0 with epsilon 0.5: p2 = (1/6, 2/3, 1/6). Agent 1's fitted utility per row of the climbing
  # game: -1: 11/6 - 30*2/3 + 0 = -18.17; 0: -30/6 + 7*2/3 + 6/6 = 0.67; +1: 0 + 0 + 5/6 = 0.83.
  p2 = mfp.behaviour(1, 0.5)
  np.testing.assert_allclose(p2, [1 / 6, 2 / 3, 1 / 6])
  u1, _ = mfp.fitted_utilities(CLIMBING, mfp.behaviour(1, 0.5), p2)
  np.testing.assert_allclose(u1, [11 / 6 - 20, -5 + 14 / 3 + 1, 5 / 6])
  assert np.argmax(u1) == 2  # so (0, 0) is not a fixed point at epsilon 0.5: agent 1 leaves for +1


@pytest.mark.parametrize("payoff, epsilon, expected", [
    (CLIMBING, 0.5, [((-1, -1), 11.0), ((1, 1), 5.0)]),
    (CLIMBING, 0.1, [((-1, -1), 11.0), ((0, 1), 6.0)]),
    (CLIMBING, 0.05, [((-1, -1), 11.0), ((0, 0), 7.0)]),
    (penalty_matrix(-100.0), 0.5, [((0, 0), 2.0)]),
    (penalty_matrix(-100.0), 0.05, [((-1, -1), 10.0), ((0, 0), 2.0), ((1, 1), 10.0)]),
])
def test_fixed_points(payoff, epsilon, expected):
  assert mfp.fixed_points(payoff, epsilon) == expected


def test_cli_table_and_bad_epsilon(capsys):
  assert mfp.main(["--epsilons=0.5"]) == 0
  out = capsys.readouterr().out
  assert "| climbing | 0.5 | (-1,-1): 11, (+1,+1): 5 |" in out
  with pytest.raises(SystemExit) as exit_info:
    mfp.main(["--epsilons=1.5"])
  assert exit_info.value.code == 2
  assert "every epsilon must be in [0, 1]" in capsys.readouterr().err
