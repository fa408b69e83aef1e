"""Figure 'Comparison between DecQN and regular DQN' (fig:perf_dqn).

DecQN vs the non-decoupled DQN (both 3 bins), plus DecQN with 21 bins. DQN enumerates 3**dims joint actions: on
Quadruped (12 dims), Humanoid (21) and Dog (38) its output layer exceeds the memory guard and decqn-train refuses
to start (the paper's "dotted blue = memory error"); the sweep reports those cells as `memory-error`.
"""
from experiments import spec

TASKS = ("dmc:cartpole_swingup", "dmc:finger_spin", "dmc:walker_walk", "dmc:cheetah_run", "dmc:quadruped_run",
         "dmc:humanoid_walk", "dmc:dog_walk")

FIGURE = spec.Figure(
    name="dqn_scaling",
    title="DecQN vs DQN (3 bins) and DecQN with 21 bins",
    tasks=spec.steps_for(TASKS),
    variants={
        "decqn_3bins": {"num_bins": 3},
        "dqn_3bins": {"algorithm": "dqn", "num_bins": 3},
        "decqn_21bins": {"num_bins": 21},
    },
    seeds=10,
    paper_ref="fig:perf_dqn",
)
