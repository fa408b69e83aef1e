"""Figures 'DecQN and DQN on cooperative matrix games' (fig:matrix_games_twostep) and 'Climbing game with action
(top) or state space (bottom) reward' (fig:climbing).

Every matrix run uses decqn-train's matrix suite defaults: n-step 1 and epsilon 0.5 (paper: "Each agent selects
from three actions and we set epsilon = 0.5"). Grid:

  * two-step game (2 actions per agent -> --num_bins=2), 6e4 steps: DecQN, DQN, and DecQN with a uniform
    behaviour policy (epsilon 1.0, the paper's counter-example);
  * penalty game (k = -100) and climbing game, 2e5 steps, "1-step" (reset every step) and "1K-step" (point-mass
    dynamics, 1000-step episodes) with action-space reward, plus climbing 1K-step with state-space reward:
    DecQN and DQN everywhere, "Optimism" = DecQN with optimistic updates on the 1K-step games.

The matrix games are deterministic and greedy evaluation is deterministic, so one evaluation episode suffices on
the 1K-step games (10 x 1000 evaluation steps at every evaluation would cost more than training). The penalty
cost sweep over k is the separate figure `matrix_penalty_k`.
"""
from experiments import spec

ONE_K_STEP = ("matrix:penalty_1kstep", "matrix:climbing_1kstep", "matrix:climbing_1kstep_state")

FIGURE = spec.Figure(
    name="matrix_games",
    title="Cooperative matrix games: two-step, penalty, climbing (1-step / 1K-step / optimism)",
    tasks=dict(spec.MATRIX_STEPS),
    variants={
        "decqn": {},
        "dqn": {"algorithm": "dqn"},
        "decqn_optimistic": {"optimistic": True},
        "decqn_eps1": {"epsilon": 1.0},
    },
    seeds=10,
    common_flags={"eval_every": 5000},
    task_flags={
        "matrix:two_step": {"num_bins": 2, "eval_every": 2000},
        **{task: {"eval_episodes": 1} for task in ONE_K_STEP},
    },
    variant_tasks={
        "decqn_optimistic": ONE_K_STEP,
        "decqn_eps1": ("matrix:two_step",),
    },
    paper_ref="fig:matrix_games_twostep, fig:climbing",
)
