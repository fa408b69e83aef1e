"""Figure 'Performance for state-based control on DeepMind Control Suite and MetaWorld' (fig:dmc_state_step).

DecQN with bang-off-bang (3-bin) actions and the paper's single set of hyperparameters on every state-based task of
the environment table, 10 seeds. (The D4PG / DMPO baselines of the figure are not part of this project.)
"""
from experiments import spec

FIGURE = spec.Figure(
    name="state_benchmark",
    title="State-based control: DeepMind Control Suite and MetaWorld (DecQN, 3 bins)",
    tasks={**spec.STATE_STEPS, **spec.METAWORLD_STEPS},
    variants={"decqn": {}},
    seeds=10,
    paper_ref="fig:dmc_state_step",
    notes="MetaWorld reports success in logs/evaluator/logs.csv next to the return.",
)
