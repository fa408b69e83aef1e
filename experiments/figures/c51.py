"""Figures 'DecQN vs DecQN + C51' and 'DQN vs DQN + C51' (fig:distributional1, fig:distributional2, and
fig:distributional3 which shows the distributional curves of both).

The C51 head (51 atoms on [-150, 150]) decomposed at the logit level; no other parameter changes. DQN (+ C51)
hits the joint-action memory guard on Quadruped and Humanoid (the paper notes the immediate memory error of the
non-decoupled distributional agents on Quadruped Run). The IQN baseline is not part of this project.
"""
from experiments import spec

FIGURE = spec.Figure(
    name="c51",
    title="Distributional critics: DecQN / DQN with and without C51",
    tasks=spec.steps_for(spec.SELECTION),
    variants={
        "decqn": {},
        "decqn_c51": {"head": "c51"},
        "dqn": {"algorithm": "dqn"},
        "dqn_c51": {"algorithm": "dqn", "head": "c51"},
    },
    seeds=10,
    paper_ref="fig:distributional1, fig:distributional2, fig:distributional3",
)
