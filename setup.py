"""decqn-acme: DecQN (Seyde et al., ICLR 2023) as an Acme-style distributed actor/learner system."""
from setuptools import find_packages, setup

setup(
    name="decqn-acme",
    version="0.1.0",
    description="Decoupled Q-Networks (DecQN) on Acme, Reverb, Launchpad, Haiku and Optax.",
    python_requires=">=3.10,<3.11",
    packages=find_packages(include=["decqn_acme", "decqn_acme.*", "launch", "launch.*", "experiments", "experiments.*",
                                    "benchmarks", "benchmarks.*"]),
    # The pinned stack lives in requirements/lock.txt and is installed by scripts/setup_env.sh.
    install_requires=[],
    entry_points={
        "console_scripts": [
            "decqn-train=launch.train:run",
            "decqn-video=launch.video:run",
            "decqn-bench=benchmarks.bench:run",
            "decqn-bench-distributed=benchmarks.bench_distributed:run",
            "decqn-sweep=experiments.sweep:run",
            "decqn-plot=experiments.plot:run",
        ],
    },
)
