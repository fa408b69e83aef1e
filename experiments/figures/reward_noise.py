"""Figure 'Stochastic reward tasks' (fig:rewnoise): additive Gaussian reward noise, sigma 0.1.

DecQN and DecQN + C51 (the figure's D4PG baseline is not part of this project). Evaluation returns are those of
the noisy environment (the evaluator uses the same wrapped task).
"""
from experiments import spec

FIGURE = spec.Figure(
    name="reward_noise",
    title="Reward noise (Gaussian, sigma 0.1)",
    tasks=spec.steps_for(spec.SELECTION),
    variants={
        "decqn": {"reward_noise": 0.1},
        "decqn_c51": {"reward_noise": 0.1, "head": "c51"},
    },
    seeds=10,
    paper_ref="fig:rewnoise",
)
