"""DecQN agent in Acme's per-agent layout: config, networks, losses, learning, actors, builder."""
from decqn_acme.agents.decqn.builder import DecQNBuilder
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.agents.decqn.learning import DecQNLearner, TrainingState
