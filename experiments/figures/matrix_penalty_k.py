"""The penalty-cost sweep of fig:matrix_games_twostep: "DecQN is unable to consistently solve the 1-step game for
high costs k while it does solve the multi-step variation". DecQN for k in {0, -25, -50, -100} and DQN at
k = -100, on the 1-step and 1K-step penalty games (matrix suite defaults: n-step 1, epsilon 0.5)."""
from experiments import spec

TASKS = ("matrix:penalty_1step", "matrix:penalty_1kstep")

FIGURE = spec.Figure(
    name="matrix_penalty_k",
    title="Penalty game: cost k sweep, 1-step vs 1K-step",
    tasks=spec.steps_for(TASKS, spec.MATRIX_STEPS),
    variants={
        "decqn_k0": {"k": 0.0},
        "decqn_k-25": {"k": -25.0},
        "decqn_k-50": {"k": -50.0},
        "decqn_k-100": {"k": -100.0},
        "dqn_k-100": {"k": -100.0, "algorithm": "dqn"},
    },
    seeds=10,
    common_flags={"eval_every": 5000},
    task_flags={"matrix:penalty_1kstep": {"eval_episodes": 1}},
    paper_ref="fig:matrix_games_twostep (penalty, right)",
)
