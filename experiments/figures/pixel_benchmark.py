"""Figure 'Performance on pixel-based control tasks' (fig:dmc_pixel_step).

DecQN from 84x84 pixels (3 stacked frames, DrQ-v2 encoder, shift augmentation) with bang-bang (2-bin) actions and
hidden size 1024 -- decqn-train's suite defaults for --obs=pixels -- on the pixel column of the environment table.
(DrQ-v2 / Dreamer-v2 baselines are not part of this project.)

Memory: a 1e6-transition pixel replay needs up to ~118 GiB by decqn-train's conservative estimate, so on a
smaller machine decqn-train refuses to start and names the largest --max_replay_size that fits; add e.g.
`--set max_replay_size=100000` to the sweep there (and say so when reporting results).
"""
from experiments import spec

FIGURE = spec.Figure(
    name="pixel_benchmark",
    title="Pixel-based control: DeepMind Control Suite (DecQN, 2 bins)",
    tasks=dict(spec.PIXEL_STEPS),
    variants={"decqn": {}},
    common_flags={"obs": "pixels"},
    seeds=10,
    paper_ref="fig:dmc_pixel_step",
)
