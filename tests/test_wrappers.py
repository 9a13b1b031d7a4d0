import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.env_checker import check_env

from sb3_lex import MultiDiscreteToBox
from sb3_lex.common.wrappers import bin_values


class BoxActionEnv(gym.Env):
    """Echoes the last action as observation."""

    def __init__(self, low, high) -> None:
        self.action_space = spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32))
        self.observation_space = spaces.Box(-np.inf, np.inf, self.action_space.shape, np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        assert self.action_space.contains(action), action
        return np.asarray(action, np.float32), 0.0, False, False, {}


@pytest.mark.parametrize("n_bins", [2, 3, 11, 20, 21])
def test_bounds_reachable_and_zero_centred(n_bins):
    env = MultiDiscreteToBox(BoxActionEnv([-1.0, -2.0, 0.1], [1.0, 2.0, 0.3]), n_bins)
    assert env.action_space == spaces.MultiDiscrete([n_bins] * 3)
    np.testing.assert_array_equal(env.action(np.zeros(3, dtype=np.int64)), np.array([-1.0, -2.0, 0.1], np.float32))
    np.testing.assert_array_equal(env.action(np.full(3, n_bins - 1)), np.array([1.0, 2.0, 0.3], np.float32))
    if n_bins % 2 == 1:
        middle = env.action(np.full(3, n_bins // 2))
        assert middle[0] == 0.0 and middle[1] == 0.0
    # evenly spaced, as the formula says
    expected = -1.0 + np.arange(n_bins) * 2.0 / (n_bins - 1)
    np.testing.assert_allclose(env.values[0], expected, atol=1e-6)
    assert np.all(np.diff(env.values, axis=1) > 0)


def test_values_symmetric():
    values = bin_values(np.array([-1.0]), np.array([1.0]), 21)[0]
    np.testing.assert_array_equal(values, -values[::-1])
    assert values[10] == 0.0


def test_step_maps_indices_to_box():
    env = MultiDiscreteToBox(BoxActionEnv([-1.0, -1.0], [1.0, 1.0]), 5)
    env.reset()
    obs, *_ = env.step(np.array([0, 3]))
    np.testing.assert_array_equal(obs, np.array([-1.0, 0.5], np.float32))


def test_reverse_action_inverts():
    env = MultiDiscreteToBox(BoxActionEnv([-1.0, -2.0], [1.0, 2.0]), 7)
    rng = np.random.default_rng(0)
    for _ in range(50):
        indices = rng.integers(0, 7, size=2)
        np.testing.assert_array_equal(env.reverse_action(env.action(indices)), indices)
    # nearest bin, clipped to the bounds
    np.testing.assert_array_equal(env.reverse_action(np.array([0.1, 5.0])), [3, 6])


def test_box_of_any_shape_is_flattened():
    env = MultiDiscreteToBox(BoxActionEnv(-np.ones((2, 2)), np.ones((2, 2))), 3)
    assert env.action_space.shape == (4,)
    assert env.action(np.array([0, 1, 2, 1])).shape == (2, 2)


@pytest.mark.parametrize("n_bins", [1, 0, -3, 2.5, True, "11"])
def test_bad_n_bins(n_bins):
    with pytest.raises(ValueError, match="n_bins"):
        MultiDiscreteToBox(BoxActionEnv([-1.0], [1.0]), n_bins)


def test_unbounded_and_non_box_spaces_are_errors():
    with pytest.raises(ValueError, match="finite"):
        MultiDiscreteToBox(BoxActionEnv([-np.inf], [1.0]), 5)
    with pytest.raises(TypeError, match="Box"):
        MultiDiscreteToBox(gym.make("CartPole-v1"), 5)


@pytest.mark.parametrize("bad", [np.array([0, 5]), np.array([-1, 0]), np.array([0]), np.array([0.0, 1.0])])
def test_bad_indices_are_errors(bad):
    env = MultiDiscreteToBox(BoxActionEnv([-1.0, -1.0], [1.0, 1.0]), 5)
    with pytest.raises(ValueError, match="indices"):
        env.action(bad)


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Ant-v4"])
def test_check_env(env_id):
    env = MultiDiscreteToBox(gym.make(env_id), 11)
    check_env(env)
    assert env.action_space == spaces.MultiDiscrete([11] * gym.make(env_id).action_space.shape[0])


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("norm_reward", [False, True])
def test_fast_vec_normalize_matches_sb3(tmp_path, n_envs, norm_reward):
    """The same observations, rewards and statistics as SB3's VecNormalize; no return statistics unless used."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_lex.common.vec_normalize import FastVecNormalize

    classes = (VecNormalize, FastVecNormalize)
    envs = [cls(make_vec_env("Pendulum-v1", n_envs, seed=0), norm_reward=norm_reward) for cls in classes]
    for env in envs:
        env.reset()
    rng = np.random.default_rng(0)
    for _ in range(400):  # two episodes: the terminal observations are normalised too
        actions = rng.uniform(-2, 2, size=(n_envs, 1)).astype(np.float32)
        (obs, rewards, dones, _), (fast_obs, fast_rewards, fast_dones, _) = (env.step(actions) for env in envs)
        np.testing.assert_allclose(fast_obs, obs, rtol=1e-6)
        np.testing.assert_allclose(fast_rewards, rewards, rtol=1e-6)
        assert dones.tolist() == fast_dones.tolist()
    sb3, fast = envs
    for name in ("mean", "var"):
        np.testing.assert_allclose(getattr(fast.obs_rms, name), getattr(sb3.obs_rms, name), rtol=1e-9)
    assert fast.obs_rms.count == pytest.approx(sb3.obs_rms.count) == pytest.approx(401 * n_envs)  # reset + steps
    # the return statistics, read only when rewards are normalised, are kept only then
    assert fast.ret_rms.count == pytest.approx(sb3.ret_rms.count if norm_reward else 1e-4)
    # saved and loaded as SB3's are
    fast.save(tmp_path / "stats.pkl")
    loaded = VecNormalize.load(str(tmp_path / "stats.pkl"), make_vec_env("Pendulum-v1", n_envs))
    assert isinstance(loaded, FastVecNormalize)
    np.testing.assert_array_equal(loaded.obs_rms.mean, fast.obs_rms.mean)
