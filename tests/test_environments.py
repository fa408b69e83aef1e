"""Environment suites: specs, discretization, matrix-game payoffs/dynamics, pixels, replay memory check, noise."""
import os

import dm_env
import numpy as np
import pytest
from acme import core, specs
from acme import environment_loop

from decqn_acme import environments
from decqn_acme.environments import matrix_games, memory, pixels, wrappers
from decqn_acme.environments.metaworld import MetaWorldEnvironment, SuccessObserver
from decqn_acme.errors import ConfigError

Options = environments.EnvironmentOptions


def _random_steps(env, num_steps, seed=0):
  spec = env.action_spec()
  rng = np.random.default_rng(seed)
  timestep = env.reset()
  assert timestep.first()
  timesteps = [timestep]
  for _ in range(num_steps):
    timestep = env.step(rng.integers(0, spec.maximum + 1, size=spec.shape).astype(spec.dtype))
    timesteps.append(timestep)
  return timesteps


# --- every suite builds through make_environment, with the expected dims -------------------------------------

# (name, options, obs shape, action dims). Paper table vs here: metaworld 39/4 and HalfCheetah-v5 17/6 agree;
# for dmc:cheetah_run the paper says 18/6 but dm_control's flat observation is 17 (position 8 + velocity 9: the
# root x position is excluded); we assert the actual dm_control value.
SUITE_CASES = [
    ("metaworld:assembly-v3", None, (39,), 4),
    ("gym:HalfCheetah-v5", None, (17,), 6),
    ("dmc:cheetah_run", None, (17,), 6),
    ("matrix:two_step", None, (3,), 2),
    ("matrix:penalty", None, (1,), 2),
    ("matrix:climbing_1kstep", None, (4,), 2),
]


@pytest.mark.parametrize("name,options,obs_shape,action_dims", SUITE_CASES)
def test_suite_builds_with_expected_specs(name, options, obs_shape, action_dims):
  env = environments.make_environment(name, seed=0, num_bins=3, options=options)
  spec = specs.make_environment_spec(env)
  assert spec.observations.shape == obs_shape
  assert spec.observations.dtype == np.float32
  assert spec.actions.shape == (action_dims,)
  assert spec.actions.dtype == np.int32 and spec.actions.minimum == 0 and spec.actions.maximum == 2
  for timestep in _random_steps(env, 4):
    assert timestep.observation.shape == obs_shape and timestep.observation.dtype == np.float32
    if not timestep.first():
      assert timestep.reward.dtype == np.float32 and timestep.discount.dtype == np.float32
  env.close()


def test_all_suites_registered_and_mujoco_gl_default():
  assert set(environments.SUITES) >= {"dmc", "metaworld", "gym", "matrix"}
  assert os.environ.get("MUJOCO_GL")  # 'egl' unless the user chose another backend


def test_metaworld_task_names_aliases_and_seeding():
  from decqn_acme.environments import metaworld  # pylint: disable=g-import-not-at-top
  names = metaworld.task_names()
  assert len(names) == 50
  for name in ("assembly-v3", "door-open-v3", "drawer-open-v3", "hammer-v3", "pick-place-v3"):
    assert name in names
  environments.check_name("metaworld:door-open")  # alias without -v3
  a = environments.make_environment("metaworld:door-open", seed=3, num_bins=3)
  b = environments.make_environment("metaworld:door-open-v3", seed=3, num_bins=3)
  c = environments.make_environment("metaworld:door-open-v3", seed=4, num_bins=3)
  obs_a, obs_b, obs_c = a.reset().observation, b.reset().observation, c.reset().observation
  np.testing.assert_array_equal(obs_a, obs_b)
  assert not np.array_equal(obs_a, obs_c)  # another seed, other goals
  np.testing.assert_array_equal(a.environment.action_spec().minimum, -np.ones(4, np.float32))
  np.testing.assert_array_equal(a.environment.action_spec().maximum, np.ones(4, np.float32))


def test_metaworld_episode_is_500_steps_truncated():
  env = environments.make_environment("metaworld:reach-v3", seed=0, num_bins=3)
  timesteps = _random_steps(env, 501)
  assert all(t.mid() for t in timesteps[1:500])
  assert timesteps[500].last() and timesteps[500].discount == 1.0  # truncation: bootstrap
  assert timesteps[501].first()  # the next step resets (MetaWorld itself would raise)


class _RandomActor(core.Actor):

  def __init__(self, spec, seed=0):
    self._spec, self._rng = spec, np.random.default_rng(seed)

  def select_action(self, observation):
    return self._rng.integers(0, self._spec.maximum + 1, size=self._spec.shape).astype(self._spec.dtype)

  def observe_first(self, timestep):
    pass

  def observe(self, action, next_timestep):
    pass

  def update(self, wait=False):
    pass


def test_metaworld_success_tracking_and_observer():
  env = environments.make_environment("metaworld:reach-v3", seed=0, num_bins=3,
                                      options=Options.create(max_episode_steps=10))
  loop = environment_loop.EnvironmentLoop(env, _RandomActor(env.action_spec()), observers=[SuccessObserver()],
                                          logger=_NullLogger())
  result = loop.run_episode()
  assert result["episode_length"] == 10
  assert result["success"] in (0.0, 1.0) and isinstance(result["success"], float)
  # the max over the episode, reset on reset (driven by MetaWorld's info['success'])
  inner = env.environment
  assert isinstance(inner, MetaWorldEnvironment)
  inner._observe_info({}, first=True)  # pylint: disable=protected-access
  for success in (0.0, 1.0, 0.0):
    inner._observe_info({"success": success}, first=False)  # pylint: disable=protected-access
  assert inner.episode_success == 1.0
  observer = SuccessObserver()
  observer.observe_first(env, None)  # attribute access goes through the discretization wrapper
  assert observer.get_metrics() == {"success": 1.0}
  inner._observe_info({}, first=True)  # pylint: disable=protected-access
  observer.observe_first(env, None)
  assert observer.get_metrics() == {"success": 0.0}


class _NullLogger:

  def write(self, data):
    pass

  def close(self):
    pass


def test_gym_task_names_and_seeding():
  from decqn_acme.environments import gymnasium as gym_suite  # pylint: disable=g-import-not-at-top
  names = gym_suite.task_names()
  assert "HalfCheetah-v5" in names and "Humanoid-v5" in names
  assert not any(name.endswith(("-v2", "-v3")) for name in names)  # those need mujoco-py
  a = environments.make_environment("gym:HalfCheetah-v5", seed=5, num_bins=3)
  b = environments.make_environment("gym:HalfCheetah-v5", seed=5, num_bins=3)
  np.testing.assert_array_equal(a.reset().observation, b.reset().observation)
  spec = a.environment.action_spec()
  np.testing.assert_array_equal(spec.minimum, -np.ones(6))
  np.testing.assert_array_equal(spec.maximum, np.ones(6))


def test_gym_time_limit_is_truncation():
  env = environments.make_environment("gym:HalfCheetah-v5", seed=0, num_bins=3,
                                      options=Options.create(max_episode_steps=5))
  timesteps = _random_steps(env, 6)
  assert timesteps[5].last() and timesteps[5].discount == 1.0 and timesteps[6].first()


# --- names and options ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("name,allowed", [
    ("metaworld:no-such-task-v3", "metaworld:assembly-v3"),
    ("gym:NoSuchEnv-v5", "gym:HalfCheetah-v5"),
    ("dmc:cheetah_fly", "dmc:cheetah_run"),
    ("matrix:prisoners", "matrix:penalty_1kstep"),
    ("nosuite:task", "allowed suites: dmc, metaworld, gym, matrix"),
    ("cheetah_run", "expected SUITE:TASK"),
])
def test_unknown_names_list_what_is_allowed(name, allowed):
  with pytest.raises(ConfigError) as error:
    environments.make_environment(name, seed=0, num_bins=3)
  message = str(error.value)
  assert allowed in message and "\n" not in message


def test_options_create_and_unused_options():
  assert Options.create(variant="1kstep", k=None, reward_space="state").extra == (
      ("reward_space", "state"), ("variant", "1kstep"))
  environments.make_environment("dmc:cartpole_swingup", seed=0, num_bins=3,
                                options=Options(extra=(("variant", None),)))  # None: ignored
  for name in ("dmc:cartpole_swingup", "gym:HalfCheetah-v5"):
    with pytest.raises(ConfigError, match=r"variant='1step' do not apply to the (dmc|gym) suite"):
      environments.make_environment(name, seed=0, num_bins=3, options=Options.create(variant="1step"))
  with pytest.raises(ConfigError, match="state observations only"):
    environments.make_environment("gym:HalfCheetah-v5", seed=0, num_bins=3, options=Options(obs="pixels"))


@pytest.mark.parametrize("name,extra,match", [
    ("matrix:penalty", {"k": 5.0}, "must be <= 0"),
    ("matrix:climbing", {"k": -10.0}, "applies to matrix:penalty only"),
    ("matrix:two_step", {"variant": "1kstep"}, "has no variants"),
    ("matrix:penalty", {"reward_space": "state"}, "needs variant='1kstep'"),
    ("matrix:penalty", {"variant": "10step"}, "allowed variants: 1step, 1kstep"),
    ("matrix:penalty_1kstep", {"variant": "1step"}, "in its name"),
    ("matrix:climbing", {"reward_space": "joint"}, "allowed: action, state"),
    ("matrix:climbing", {"episodes": 3}, "do not apply to the matrix suite"),
])
def test_matrix_option_errors(name, extra, match):
  with pytest.raises(ConfigError, match=match):
    environments.make_environment(name, seed=0, num_bins=3, options=Options.create(**extra))


# --- DiscretizeActionWrapper ----------------------------------------------------------------------------------

class _BoxEnv(dm_env.Environment):
  """Records the continuous actions it receives."""

  def __init__(self, minimum, maximum):
    self._spec = specs.BoundedArray(shape=(len(minimum),), dtype=np.float32, minimum=minimum, maximum=maximum)
    self.actions = []

  def reset(self):
    return dm_env.restart(np.zeros(1, np.float32))

  def step(self, action):
    self.actions.append(np.array(action))
    return dm_env.transition(0.0, np.zeros(1, np.float32))

  def observation_spec(self):
    return specs.Array((1,), np.float32)

  def action_spec(self):
    return self._spec


def test_discretize_two_bins_are_the_bounds_per_dimension():
  minimum, maximum = np.array([-1.0, 0.0, -2.0, 0.5]), np.array([1.0, 5.0, 3.0, 0.75])
  inner = _BoxEnv(minimum, maximum)
  env = wrappers.DiscretizeActionWrapper(inner, 2)
  env.reset()
  env.step(np.array([0, 0, 0, 0]))
  env.step(np.array([1, 1, 1, 1]))
  env.step(np.array([0, 1, 0, 1]))
  np.testing.assert_allclose(inner.actions[0], minimum, rtol=0, atol=0)
  np.testing.assert_allclose(inner.actions[1], maximum, rtol=0, atol=0)
  np.testing.assert_allclose(inner.actions[2], [-1.0, 5.0, -2.0, 0.75], rtol=0, atol=0)
  assert inner.actions[0].dtype == np.float32


def test_discretize_three_bins_bang_off_bang_and_asymmetric():
  symmetric = wrappers.DiscretizeActionWrapper(_BoxEnv(np.array([-1.0, -2.0]), np.array([1.0, 2.0])), 3)
  np.testing.assert_array_equal(symmetric.bin_values, [[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0]])
  asymmetric = wrappers.DiscretizeActionWrapper(_BoxEnv(np.array([0.0, -1.0]), np.array([4.0, 3.0])), 3)
  np.testing.assert_array_equal(asymmetric.bin_values, [[0.0, 2.0, 4.0], [-1.0, 1.0, 3.0]])
  np.testing.assert_array_equal(asymmetric.continuous_action(np.array([2, 0])), [4.0, -1.0])
  many = wrappers.DiscretizeActionWrapper(_BoxEnv(np.array([-1.0]), np.array([1.0])), 21).bin_values[0]
  assert many[0] == -1.0 and many[-1] == 1.0 and np.isclose(many[10], 0.0) and len(many) == 21


# --- matrix games ---------------------------------------------------------------------------------------------

ACTION_VALUES = (-1, 0, 1)  # bins 0, 1, 2 with 3 bins over [-1, 1]

PENALTY_TABLE = {  # payoff[(a1, a2)] as in decqn-facts.md, with k
    (-1, -1): 10, (-1, 0): 0, (-1, 1): "k",
    (0, -1): 0, (0, 0): 2, (0, 1): 0,
    (1, -1): "k", (1, 0): 0, (1, 1): 10,
}
CLIMBING_TABLE = {
    (-1, -1): 11, (-1, 0): -30, (-1, 1): 0,
    (0, -1): -30, (0, 0): 7, (0, 1): 6,
    (1, -1): 0, (1, 0): 0, (1, 1): 5,
}


@pytest.mark.parametrize("name,extra,table,k", [
    ("matrix:penalty", {}, PENALTY_TABLE, -100.0),
    ("matrix:penalty_1step", {"k": -25.0}, PENALTY_TABLE, -25.0),
    ("matrix:penalty", {"variant": "1step", "k": 0.0}, PENALTY_TABLE, 0.0),
    ("matrix:climbing", {}, CLIMBING_TABLE, None),
])
def test_one_step_games_every_cell(name, extra, table, k):
  env = environments.make_environment(name, seed=0, num_bins=3, options=Options.create(**extra))
  for (a1, a2), payoff in table.items():
    expected = k if payoff == "k" else payoff
    first = env.reset()
    assert first.first()
    np.testing.assert_array_equal(first.observation, [1.0])
    bins = np.array([ACTION_VALUES.index(a1), ACTION_VALUES.index(a2)])
    np.testing.assert_array_equal(env.continuous_action(bins), [a1, a2])
    timestep = env.step(bins)
    assert timestep.last() and timestep.discount == 0.0, (a1, a2)
    assert timestep.reward == expected, (a1, a2)
    assert env.step(bins).first()  # resets after every step


def test_action_value_to_index_is_nearest():
  assert [matrix_games.action_index(v) for v in (-1.0, -0.6, -0.4, 0.0, 0.4, 0.6, 1.0)] == [0, 0, 1, 1, 1, 2, 2]
  assert [matrix_games.two_step_index(v) for v in (-1.0, -0.1, 0.0, 1.0)] == [0, 0, 1, 1]


def test_two_step_game_transitions_and_payoffs():
  env = environments.make_environment("matrix:two_step", seed=0, num_bins=2)  # bins 0/1 = actions A/B
  np.testing.assert_array_equal(env.bin_values, [[-1.0, 1.0], [-1.0, 1.0]])
  returns = {}
  for first_a1 in (0, 1):
    for first_a2 in (0, 1):
      for a1 in (0, 1):
        for a2 in (0, 1):
          timestep = env.reset()
          np.testing.assert_array_equal(timestep.observation, [1, 0, 0])
          middle = env.step(np.array([first_a1, first_a2]))
          assert middle.mid() and middle.reward == 0.0 and middle.discount == 1.0
          # agent 1 alone picks the next state: A -> 2A, B -> 2B
          np.testing.assert_array_equal(middle.observation, [0, 1, 0] if first_a1 == 0 else [0, 0, 1])
          last = env.step(np.array([a1, a2]))
          assert last.last() and last.discount == 0.0
          expected = 7.0 if first_a1 == 0 else [[0.0, 1.0], [1.0, 8.0]][a1][a2]
          assert last.reward == expected
          returns[(first_a1, first_a2, a1, a2)] = middle.reward + last.reward
  assert max(returns.values()) == 8.0 and returns[(1, 0, 1, 1)] == 8.0
  assert env.step(np.array([0, 0])).first()


def test_point_mass_dynamics_by_hand():
  env = environments.make_environment("matrix:penalty", seed=0, num_bins=3,
                                      options=Options.create(variant="1kstep", k=-50.0))
  timestep = env.reset()
  np.testing.assert_array_equal(timestep.observation, np.zeros(4))
  timestep = env.step(np.array([2, 0]))  # a = (+1, -1): v = 0 + 0.1 a; p = 0 + 0.1 v
  np.testing.assert_allclose(timestep.observation, [0.01, -0.01, 0.1, -0.1], atol=1e-7)
  assert timestep.mid() and timestep.discount == 1.0 and timestep.reward == -50.0  # payoff(+1, -1) = k
  timestep = env.step(np.array([2, 1]))  # a = (+1, 0)
  np.testing.assert_allclose(timestep.observation, [0.03, -0.02, 0.2, -0.1], atol=1e-7)
  assert timestep.reward == 0.0  # payoff(+1, 0)
  for _ in range(20):  # velocity saturates at 1, position at the wall 1
    timestep = env.step(np.array([2, 1]))
  np.testing.assert_allclose(timestep.observation[[0, 2]], [1.0, 1.0], atol=1e-7)


def test_point_mass_resets_after_1000_steps():
  env = environments.make_environment("matrix:climbing_1kstep", seed=0, num_bins=3)
  timesteps = _random_steps(env, 1001)
  assert all(t.mid() for t in timesteps[1:1000])
  assert timesteps[1000].last() and timesteps[1000].discount == 1.0  # time limit: truncation
  assert timesteps[1001].first()
  np.testing.assert_array_equal(timesteps[1001].observation, np.zeros(4))


def test_point_mass_state_space_reward():
  env = environments.make_environment("matrix:climbing", seed=0, num_bins=3,
                                      options=Options.create(variant="1kstep", reward_space="state"))
  env.reset()
  rewards = [env.step(np.array(bins)).reward for bins in ([1, 1], [0, 0], [2, 1], [2, 2], [2, 2], [1, 1])]
  # velocities after each step: (0,0) (-.1,-.1) (0,-.1) (.1,0) (.2,.1) (.2,.1); |v| < 0.05 counts as 0
  assert rewards == [7.0, 11.0, -30.0, 0.0, 5.0, 5.0]
  assert environments.make_environment("matrix:climbing_1kstep_state", seed=0, num_bins=3).reward_space == "state"


# --- pixels ---------------------------------------------------------------------------------------------------

def test_pixels_shape_dtype_and_frame_stacking():
  env = environments.make_environment("dmc:cheetah_run", seed=0, num_bins=2, options=Options(obs="pixels"))
  spec = specs.make_environment_spec(env)
  assert spec.observations.shape == (84, 84, 9) and spec.observations.dtype == np.uint8
  assert spec.actions.shape == (6,)
  first = env.reset().observation
  assert first.shape == (84, 84, 9) and first.dtype == np.uint8
  np.testing.assert_array_equal(first[..., 0:3], first[..., 6:9])  # reset: the first frame three times
  np.testing.assert_array_equal(first[..., 3:6], first[..., 6:9])
  assert first.std() > 0  # a real render, not a blank frame
  previous = first
  newest_frames = [first[..., 6:9]]
  for step in range(6):
    timestep = env.step(np.full(6, step % 2, np.int32))
    obs = timestep.observation
    np.testing.assert_array_equal(obs[..., 0:6], previous[..., 3:9])  # shifted by one frame, oldest first
    newest_frames.append(obs[..., 6:9])
    previous = obs
  assert not np.array_equal(newest_frames[0], newest_frames[-1])  # the cheetah moved
  assert timestep.reward.dtype == np.float32


def test_pixels_quadruped_uses_camera_2():
  assert pixels.default_camera("quadruped") == 2 and pixels.default_camera("walker") == 0
  env = environments.make_environment("dmc:quadruped_run", seed=0, num_bins=2, options=Options(obs="pixels"))
  assert env.reset().observation.shape == (84, 84, 9)


def test_obs_noise_needs_float_observations():
  with pytest.raises(ConfigError, match="float observations"):
    environments.make_environment("dmc:cartpole_swingup", seed=0, num_bins=2,
                                  options=Options(obs="pixels", obs_noise=0.1))


# --- replay memory --------------------------------------------------------------------------------------------

def test_estimate_replay_bytes():
  assert memory.estimate_replay_bytes((84, 84, 9), np.uint8, 1000) == 2 * 84 * 84 * 9 * 1000
  assert memory.estimate_replay_bytes((17,), np.float32, 10) == 2 * 17 * 4 * 10


def test_check_replay_fits():
  spec = specs.Array((84, 84, 9), np.uint8)
  with pytest.raises(ConfigError) as error:
    memory.check_replay_fits(spec, 1_000_000, available_bytes=16 * 1024 ** 3)
  message = str(error.value)
  largest = int(0.8 * 16 * 1024 ** 3 // (2 * 84 * 84 * 9))
  assert "--max_replay_size=1000000" in message and "118.3 GiB" in message and "16.0 GiB RAM" in message
  assert f"largest --max_replay_size that fits in 80% of it is {largest}" in message and "\n" not in message
  memory.check_replay_fits(spec, largest, available_bytes=16 * 1024 ** 3)  # the suggestion itself fits
  with pytest.raises(ConfigError, match="GiB RAM is available"):  # real RAM: ~10^15 bytes never fit
    memory.check_replay_fits(spec, 10 ** 10)
  assert memory.check_replay_fits(specs.Array((17,), np.float32), 1000) == 2 * 17 * 4 * 1000


# --- noise ----------------------------------------------------------------------------------------------------

def test_gaussian_noise_on_observations_and_rewards():
  env = environments.make_environment("matrix:climbing", seed=0, num_bins=3,
                                      options=Options(obs_noise=0.1, reward_noise=0.5))
  observations, rewards = [], []
  for _ in range(2000):
    observations.append(env.reset().observation[0])
    timestep = env.step(np.array([1, 1]))  # payoff(0, 0) = 7
    observations.append(timestep.observation[0])
    rewards.append(timestep.reward)
  observations, rewards = np.array(observations), np.array(rewards)
  assert observations.dtype == np.float32 and rewards.dtype == np.float32
  assert abs(observations.mean() - 1.0) < 0.02 and 0.09 < observations.std() < 0.11
  assert abs(rewards.mean() - 7.0) < 0.05 and 0.45 < rewards.std() < 0.55
  clean = environments.make_environment("matrix:climbing", seed=0, num_bins=3)
  clean.reset()
  assert clean.step(np.array([1, 1])).reward == 7.0
