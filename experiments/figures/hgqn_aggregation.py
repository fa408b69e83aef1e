"""Figure 'Comparison of DecQN with original and HGQN aggregation' (fig:ablation_hgqnaggregation): the mean of the
per-dimension utilities (DecQN) vs their sum (HGQN, r=1) in the Bellman target and loss."""
from experiments import spec

TASKS = spec.SELECTION + ("dmc:dog_walk",)

FIGURE = spec.Figure(
    name="hgqn_aggregation",
    title="DecQN (mean) vs HGQN (sum) aggregation",
    tasks=spec.steps_for(TASKS),
    variants={
        "decqn_mean": {"aggregation": "mean"},
        "hgqn_sum": {"aggregation": "sum"},
    },
    seeds=10,
    paper_ref="fig:ablation_hgqnaggregation",
)
