"""DecQNConfig: the paper's defaults and one-line ConfigErrors for impossible settings."""
import dataclasses

import pytest

from decqn_acme import defaults
from decqn_acme.agents.decqn.config import DecQNConfig
from decqn_acme.defaults import suite_defaults
from decqn_acme.errors import ConfigError


def test_defaults_equal_paper_table():
  c = DecQNConfig()
  assert c.learning_rate == 1e-4
  assert c.batch_size == 256
  assert c.n_step == 3
  assert c.discount == 0.99
  assert c.hidden_size == 512  # the authors' code (the paper's table says 500; README fidelity table)
  assert c.exploration == "authors"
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


def test_suite_bins_follow_the_papers_task_table():
  """dim(A) of the paper's table = bins ** agents: two-step 4 = 2 x 2, penalty and climbing 9 = 3 x 3."""
  from experiments import spec  # pylint: disable=g-import-not-at-top
  paper_joint_actions = {"matrix:two_step": 4, "matrix:penalty": 9, "matrix:climbing": 9}
  for env, joint in paper_joint_actions.items():
    bins = defaults.resolve({"env": env}, set()).num_bins
    assert bins ** 2 == joint, (env, bins)
  assert defaults.resolve({"env": "matrix:two_step", "num_bins": 3}, {"num_bins"}).num_bins == 3  # explicit wins
  for env in spec.STATE_STEPS:
    assert defaults.resolve({"env": env}, set()).num_bins == 3
  for env in spec.PIXEL_STEPS:
    assert defaults.resolve({"env": env, "obs": "pixels"}, {"obs"}).num_bins == 2
  for env in spec.METAWORLD_STEPS:
    assert defaults.resolve({"env": env}, set()).num_bins == 3


def test_nodouble_q_means_one_critic():
  assert defaults.resolve({"double_q": False}, {"double_q"}).num_critics == 1
  assert defaults.resolve({}, set()).num_critics == 2
  with pytest.raises(ConfigError, match="single critic"):
    defaults.resolve({"double_q": False, "num_critics": 2}, {"double_q", "num_critics"}).validate()


def test_c51_support_holds_every_return_of_the_task():
  dmc = defaults.resolve({"head": "c51"}, {"head"})
  assert (dmc.v_min, dmc.v_max) == pytest.approx((-150.0, 150.0), rel=1e-3)  # [0, 100] returns x 1.5
  penalty = defaults.resolve({"head": "c51", "env": "matrix:penalty_1kstep"}, {"head"})
  assert penalty.v_max > 100 * 99 and penalty.v_min < -100 * 99  # k = -100 per step over 1000 steps
  two_step = defaults.resolve({"head": "c51", "env": "matrix:two_step"}, {"head"})
  assert 8 <= two_step.v_max <= 30  # 8 over a 2-step episode, x 1.5
  metaworld = defaults.resolve({"head": "c51", "env": "metaworld:door-open-v3"}, {"head"})
  assert metaworld.v_max > 990
  user = defaults.resolve({"head": "c51", "v_min": -5.0, "v_max": 5.0}, {"head", "v_min", "v_max"})
  assert (user.v_min, user.v_max) == (-5.0, 5.0)
  with pytest.raises(ConfigError, match="v_min"):
    defaults.resolve({"head": "c51", "env": "gym:HalfCheetah-v5"}, {"head"})


def test_optimistic_with_c51_is_refused():
  assert "--optimistic" in _error(optimistic=True, head="c51")


def test_exploration_values_are_checked():
  assert "--exploration" in _error(exploration="boltzmann")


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


def test_seed_scheme_depends_only_on_seed_role_and_index():
  from decqn_acme import seeding  # pylint: disable=g-import-not-at-top
  import numpy as np  # pylint: disable=g-import-not-at-top
  assert seeding.actor_seeds(0, 0) == seeding.actor_seeds(0, 0)  # deterministic
  seeds = [seeding.actor_seeds(0, i) for i in range(4)] + [seeding.evaluator_seeds(0)]
  values = [v for s in seeds for v in (s.environment, s.actor)]
  assert len(set(values)) == len(values)  # no two roles share a stream
  assert seeding.actor_seeds(1, 0) != seeding.actor_seeds(0, 0)
  np.testing.assert_array_equal(seeding.learner_key(3), seeding.learner_key(3))
  assert not np.array_equal(seeding.learner_key(3), seeding.learner_key(4))
  assert all(0 <= v < 2 ** 32 for v in values)  # valid numpy / dm_control seeds
