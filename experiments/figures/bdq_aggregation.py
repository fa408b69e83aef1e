"""Figure 'Comparison of DecQN with the original and BDQ loss for 3 (top) and 21 bins (bottom)'
(fig:ablation_bdqloss): no aggregation over action dimensions = BDQ-style independent per-dimension learners.

(fig:bdq, the original BDQ agent with its dueling branches and scheduled Gaussian exploration, is a different
agent and not part of this project.)
"""
from experiments import spec

TASKS = spec.SELECTION + ("dmc:dog_walk",)

FIGURE = spec.Figure(
    name="bdq_aggregation",
    title="DecQN (mean aggregation) vs BDQ-style independent learners, 3 and 21 bins",
    tasks=spec.steps_for(TASKS),
    variants={
        "decqn_3bins": {"num_bins": 3},
        "bdq_loss_3bins": {"num_bins": 3, "aggregation": "none"},
        "decqn_21bins": {"num_bins": 21},
        "bdq_loss_21bins": {"num_bins": 21, "aggregation": "none"},
    },
    seeds=10,
    paper_ref="fig:ablation_bdqloss",
)
