"""Not a paper figure: why plain DecQN settles where it does in the 1-step climbing and penalty games.

The paper reports that DecQN "often settles at (0,0)" in the climbing game; with the paper's epsilon = 0.5 applied
per dimension, this project's DecQN settles at (+1,+1). `python -m experiments.matrix_fixed_points` predicts both
from a closed-form fit: (+1,+1) is a fixed point at epsilon 0.5 and (0,0) replaces it at a small per-dimension
epsilon (0.05; at 0.1 it is (0,+1)), while the penalty game (k = -100) can only rest at (0,0) for epsilon >= 0.3
and also at its optima for epsilon <= 0.1. This grid tests those predictions with the real agent (decqn-train's
matrix defaults, n-step 1, only --epsilon changed), on the paper's 2e5-step budget.

The epsilon variants pin `--exploration=per_dimension`, so epsilon IS the per-dimension random rate the fixed-point
analysis assumes; `decqn_authors` is the default run (the authors' exploration: eps 0.5 on 2 dims = a random bin
1/3 of the time per dimension).
"""
from experiments import spec

TASKS = ("matrix:climbing_1step", "matrix:penalty_1step")

FIGURE = spec.Figure(
    name="matrix_exploration",
    title="1-step climbing / penalty: where DecQN settles vs per-dimension epsilon",
    tasks=spec.steps_for(TASKS, spec.MATRIX_STEPS),
    variants={
        "decqn_eps0.5": {"epsilon": 0.5, "exploration": "per_dimension"},
        "decqn_eps0.1": {"epsilon": 0.1, "exploration": "per_dimension"},
        "decqn_eps0.05": {"epsilon": 0.05, "exploration": "per_dimension"},
        "decqn_authors": {},
    },
    seeds=10,
    common_flags={"eval_every": 5000},
    paper_ref="fig:climbing, fig:matrix_games_twostep (an explanation, not a figure of the paper)",
)
