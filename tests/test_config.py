"""DecQNConfig: the paper's defaults and one-line ConfigErrors for impossible settings."""
import dataclasses

import pytest

from decqn_acme.agents.decqn.config import DecQNConfig, suite_defaults
from decqn_acme.errors import ConfigError


def test_defaults_equal_paper_table():
  c = DecQNConfig()
  assert c.learning_rate == 1e-4
  assert c.batch_size == 256
  assert c.n_step == 3
  assert c.discount == 0.99
  assert c.hidden_size == 500
  assert c.max_gradient_norm == 40.0
  assert c.target_update_period == 100
  assert c.importance_sampling_exponent == 0.2
  assert c.priority_exponent == 0.6
  assert c.epsilon == 0.1
  assert c.max_replay_size == 1_000_000
  assert c.num_bins == 3
  assert c.num_critics == 2
  assert c.huber_delta == 1.0
  assert c.double_q and c.prioritized and not c.optimistic
  assert (c.head, c.algorithm, c.aggregation, c.obs) == ("scalar", "decqn", "mean", "state")
  assert c.bottleneck_size == 100
  assert c.validate() is c  # the defaults are a valid configuration


def test_suite_defaults_for_pixels_and_matrix_games():
  assert suite_defaults("dmc:walker_walk", "state") == {}
  assert suite_defaults("dmc:walker_walk", "pixels") == {"num_bins": 2, "hidden_size": 1024}
  assert suite_defaults("matrix:climbing", "state") == {"n_step": 1, "epsilon": 0.5}


def _error(**overrides) -> str:
  with pytest.raises(ConfigError) as info:
    dataclasses.replace(DecQNConfig(), **overrides).validate()
  message = str(info.value)
  assert "\n" not in message, f"ConfigError should be one line: {message!r}"
  return message


@pytest.mark.parametrize("overrides,flag", [
    ({"num_bins": 1}, "--num_bins"),
    ({"num_bins": 0}, "--num_bins"),
    ({"hidden_size": 0}, "--hidden_size"),
    ({"batch_size": -1}, "--batch_size"),
    ({"n_step": 0}, "--n_step"),
    ({"num_critics": 0}, "--num_critics"),
    ({"target_update_period": 0}, "--target_update_period"),
    ({"max_replay_size": 0}, "--max_replay_size"),
    ({"min_replay_size": 0}, "--min_replay_size"),
    ({"learning_rate": 0.0}, "--learning_rate"),
    ({"max_gradient_norm": -1.0}, "--max_gradient_norm"),
    ({"head": "quantile"}, "--head"),
    ({"algorithm": "sac"}, "--algorithm"),
    ({"aggregation": "max"}, "--aggregation"),
    ({"obs": "depth"}, "--obs"),
    ({"epsilon": -0.01}, "--epsilon"),
    ({"epsilon": 1.5}, "--epsilon"),
    ({"min_replay_size": 2000, "max_replay_size": 1000}, "--min_replay_size"),
    ({"discount": 0.0}, "--discount"),
    ({"priority_exponent": 1.5}, "--priority_exponent"),
    ({"head": "c51", "num_atoms": 1}, "--num_atoms"),
    ({"head": "c51", "v_min": 1.0, "v_max": -1.0}, "--v_min"),
])
def test_validate_names_the_flag(overrides, flag):
  assert flag in _error(**overrides)


def test_min_replay_above_max_names_both_flags():
  message = _error(min_replay_size=2000, max_replay_size=1000)
  assert "--min_replay_size=2000" in message and "--max_replay_size=1000" in message


def test_unknown_choice_lists_allowed_values():
  message = _error(aggregation="max")
  for allowed in ("mean", "sum", "none"):
    assert allowed in message


def test_boundary_values_are_valid():
  for overrides in ({"epsilon": 0.0}, {"epsilon": 1.0}, {"num_bins": 2}, {"min_replay_size": 1000,
                                                                           "max_replay_size": 1000},
                    {"aggregation": "sum"}, {"aggregation": "none"}, {"head": "c51"}, {"algorithm": "dqn"}):
    dataclasses.replace(DecQNConfig(), **overrides).validate()


def test_config_error_is_a_value_error():
  assert issubclass(ConfigError, ValueError)


def test_joint_dqn_on_38_dims_raises_with_number_of_joint_actions():
  config = DecQNConfig(algorithm="dqn")
  with pytest.raises(ConfigError) as info:
    config.validate(num_action_dims=38)  # dog: 3**38 ~ 1.35e18 joint actions
  message = str(info.value)
  assert "\n" not in message
  assert "joint actions" in message
  assert "3**38" in message and "1.35e+18" in message
  assert "--algorithm" in message


def test_joint_dqn_on_small_task_is_fine_and_decqn_never_checks():
  DecQNConfig(algorithm="dqn").validate(num_action_dims=6)  # 3**6 = 729 joint actions
  DecQNConfig(algorithm="decqn").validate(num_action_dims=38)
  with pytest.raises(ConfigError):
    DecQNConfig(algorithm="dqn").validate(num_action_dims=21)  # humanoid: 3**21 ~ 1e10


def test_from_dict_round_trip_and_unknown_keys():
  config = DecQNConfig(num_bins=5, hidden_size=64)
  assert DecQNConfig.from_dict(config.to_dict()) == config
  with pytest.raises(ConfigError) as info:
    DecQNConfig.from_dict({"num_binz": 3})
  assert "num_binz" in str(info.value)
