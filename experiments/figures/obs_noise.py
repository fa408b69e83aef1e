"""Figure 'Stochastic observation tasks' (fig:obsnoise): additive Gaussian observation noise, sigma 0.1.

DecQN and DecQN + C51 (the figure's D4PG baseline is not part of this project). The noiseless reference curves
are the same tasks in `state_benchmark` / `c51`.
"""
from experiments import spec

FIGURE = spec.Figure(
    name="obs_noise",
    title="Observation noise (Gaussian, sigma 0.1)",
    tasks=spec.steps_for(spec.SELECTION),
    variants={
        "decqn": {"obs_noise": 0.1},
        "decqn_c51": {"obs_noise": 0.1, "head": "c51"},
    },
    seeds=10,
    paper_ref="fig:obsnoise",
)
