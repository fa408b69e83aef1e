"""DecQN agent in Acme's per-agent layout: config, networks, losses, learning, actors, builder.

Submodules are imported on first use, so `decqn-train` can validate flags (config.py) in a second instead of
waiting for TensorFlow/Reverb/JAX to import.
"""
import importlib

_EXPORTS = {
    "DecQNBuilder": "decqn_acme.agents.decqn.builder",
    "DecQNConfig": "decqn_acme.agents.decqn.config",
    "DecQNLearner": "decqn_acme.agents.decqn.learning",
    "TrainingState": "decqn_acme.agents.decqn.learning",
}


def __getattr__(name: str):
  if name in _EXPORTS:
    return getattr(importlib.import_module(_EXPORTS[name]), name)
  raise AttributeError(name)
