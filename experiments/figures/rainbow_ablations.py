"""Figure 'Ablations of the DecQN agent on multi-step returns, double Q-learning, and prioritized experience
replay' (fig:ablation_components): remove one Rainbow component at a time.

`no_double_q` is what the authors' code ran for this ablation (`use_double_q=False`): ONE critic, still selecting
the next action with the online critic and evaluating it with the target critic (README fidelity table).
"""
from experiments import spec

FIGURE = spec.Figure(
    name="rainbow_ablations",
    title="Rainbow-component ablations: n-step 1, no double Q, no PER",
    tasks=spec.steps_for(spec.SELECTION),
    variants={
        "decqn": {},
        "n_step_1": {"n_step": 1},
        "no_double_q": {"double_q": False},
        "no_per": {"prioritized": False},
    },
    seeds=10,
    paper_ref="fig:ablation_components",
)
