"""Tests of the reward components, the objective specs and the MultiObjectiveReward wrapper."""

import math
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env

from sb3_lex.common.rewards import (
    REWARD_COMPONENTS,
    ComponentUnavailableError,
    MultiObjectiveReward,
    Objective,
    format_objectives,
    parse_objectives,
    register_reward_component,
)
from sb3_lex.common.rewards import registry as rewards_registry

BUILTINS = ("FWD", "HLT", "CST", "ORG", "DST", "CNT")
N_STEPS = 300


@pytest.fixture(autouse=True)
def _outside_the_repo(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """MuJoCo appends its compiler warnings (HalfCheetah, Hopper, Humanoid...) to MUJOCO_LOG.TXT in the cwd."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def clean_registry() -> Iterator[None]:
    """Undo the registrations a test makes."""
    saved = dict(rewards_registry._REGISTRY)
    yield
    rewards_registry._REGISTRY.clear()
    rewards_registry._REGISTRY.update(saved)


def random_actions(env: gym.Env, n: int, seed: int = 0) -> np.ndarray:
    space = env.action_space
    return np.random.default_rng(seed).uniform(space.low, space.high, (n, *space.shape)).astype(space.dtype)


# ----------------------------------------------------------------------------------------------------------------
# Components recomputed independently from the env's state, step by step


def ant_healthy(u: Any) -> bool:
    low, high = u._healthy_z_range
    return bool(np.isfinite(u.state_vector()).all() and low <= u.data.qpos[2] <= high)


def ant_contact_cost(u: Any) -> float:
    return -u._contact_cost_weight * float(np.sum(np.square(np.clip(u.data.cfrc_ext, *u._contact_force_range))))


class EnvCase:
    """How to recompute each component of one env from its state, without reading the wrapper's code paths."""

    def __init__(
        self,
        env_id: str,
        kwargs: dict[str, Any],
        spec: str,
        body_x: Callable[[Any], float],
        position: Callable[[Any], np.ndarray],
        healthy: Callable[[Any], bool],
        contact: Callable[[Any], float] | None = None,
    ) -> None:
        self.env_id, self.kwargs, self.spec = env_id, kwargs, spec
        self.body_x, self.position, self.healthy, self.contact = body_x, position, healthy, contact

    def __repr__(self) -> str:
        return self.env_id


CASES = [
    # Ant-v4 reports the torso's xpos; a narrow healthy range gives several terminal unhealthy steps
    EnvCase(
        "Ant-v4",
        {"healthy_z_range": (0.3, 0.9)},
        "[5FWD,HLT,CST,ORG,DST]",
        body_x=lambda u: u.get_body_com("torso")[0],
        position=lambda u: u.get_body_com("torso")[:2].copy(),
        healthy=ant_healthy,
    ),
    # Ant-v5 reports qpos[0:2] as its position but the torso's xpos velocity as its forward reward
    EnvCase(
        "Ant-v5",
        {"healthy_z_range": (0.3, 0.9)},
        "[2FWD,HLT,0.5CST,ORG,DST,CNT]",
        body_x=lambda u: u.data.body(u._main_body).xpos[0],
        position=lambda u: u.data.qpos[:2].copy(),
        healthy=ant_healthy,
        contact=ant_contact_cost,
    ),
    # planar: the distance is |x - x_spawn|
    EnvCase(
        "Hopper-v5",
        {},
        "[FWD,3HLT,CST,-1ORG,DST]",
        body_x=lambda u: u.data.qpos[0],
        position=lambda u: np.array([u.data.qpos[0], 0.0]),
        healthy=lambda u: u.is_healthy,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=repr)
def test_components_match_their_definitions(case: EnvCase) -> None:
    env = MultiObjectiveReward(gym.make(case.env_id, **case.kwargs), case.spec)
    u = env.unwrapped
    weights = np.array([objective.weight for objective in env.objectives])
    forward_weight = getattr(u, "_forward_reward_weight", 1.0)
    _, info = env.reset(seed=1)
    spawn = case.position(u)
    np.testing.assert_array_equal(env.spawn_xy, spawn)
    prev_distance = 0.0
    n_unhealthy = 0
    for action in random_actions(env, N_STEPS):
        x_before = case.body_x(u)
        _, reward, terminated, truncated, info = env.step(action)
        distance = float(np.linalg.norm(case.position(u) - spawn))
        healthy = case.healthy(u)
        expected = {
            "FWD": forward_weight * (case.body_x(u) - x_before) / u.dt,
            "HLT": u._healthy_reward if healthy else 0.0,
            "CST": -u._ctrl_cost_weight * float(np.sum(np.square(action.astype(np.float64)))),
            "ORG": (distance - prev_distance) / u.dt,
            "DST": distance,
        }
        if case.contact is not None:
            expected["CNT"] = case.contact(u)
        components = info["reward_components"]
        assert set(components) == set(expected)
        for name, value in expected.items():
            np.testing.assert_allclose(components[name], value, rtol=1e-9, atol=1e-9, err_msg=name)
        # the env's own terms agree (its control cost is summed in float32)
        np.testing.assert_allclose(components["FWD"], info["reward_forward"], rtol=1e-12)
        np.testing.assert_allclose(components["CST"], info["reward_ctrl"], rtol=1e-5)
        vector = info["vector_reward"]
        assert vector.dtype == np.float32 and vector.shape == (len(weights),)
        raw = np.array([components[objective.component] for objective in env.objectives])
        np.testing.assert_allclose(vector, (weights * raw).astype(np.float32), rtol=1e-6)
        assert isinstance(reward, float)
        np.testing.assert_allclose(reward, float(np.sum(weights * raw)), rtol=1e-12, atol=1e-12)
        prev_distance = distance
        if not healthy:
            n_unhealthy += 1
            assert components["HLT"] == 0.0
        if terminated or truncated:
            env.reset()
            spawn = case.position(u)
            np.testing.assert_array_equal(env.spawn_xy, spawn)
            prev_distance = 0.0
    assert n_unhealthy >= 1, "the test should cover unhealthy (terminal) steps"


def test_done_when_ant_v4_vector_reward() -> None:
    """``[5FWD,HLT,CST]`` on Ant-v4 is [5 * forward, healthy, -ctrl_cost] at every step, 0 healthy when unhealthy."""
    env = MultiObjectiveReward(gym.make("Ant-v4"), "[5FWD,HLT,CST]")
    u = env.unwrapped
    env.reset(seed=0)
    n_terminal = 0
    for t, action in enumerate(random_actions(env, N_STEPS, seed=3)):
        if t % 100 == 99:  # lift the torso above healthy_z_range: the next step is a terminal unhealthy one
            qpos = u.data.qpos.copy()
            qpos[2] = 1.5
            u.set_state(qpos, u.data.qvel.copy())
        _, reward, terminated, truncated, info = env.step(action)
        healthy = 0.0 if terminated else info["reward_survive"]
        ctrl_cost = 0.5 * float(np.sum(np.square(action.astype(np.float64))))
        expected = np.array([5 * info["reward_forward"], healthy, -ctrl_cost])
        np.testing.assert_allclose(info["vector_reward"], expected, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(reward, expected.sum(), rtol=1e-9, atol=1e-9)
        if terminated:
            n_terminal += 1
            assert not u.is_healthy
            assert info["reward_survive"] == 1.0  # Ant-v4 still pays it: HLT does not
            assert info["vector_reward"][1] == 0.0
        if terminated or truncated:
            env.reset()
    assert n_terminal >= 3


def test_ant_v4_contact_forces() -> None:
    """CNT is the env's contact cost; CST comes from the action although Ant-v4 overwrites info reward_ctrl."""
    env = MultiObjectiveReward(gym.make("Ant-v4", use_contact_forces=True), "[CST,CNT]")
    u = env.unwrapped
    env.reset(seed=0)
    for action in random_actions(env, 50):
        _, _, terminated, truncated, info = env.step(action)
        components = info["reward_components"]
        np.testing.assert_allclose(components["CNT"], ant_contact_cost(u), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(components["CNT"], info["reward_ctrl"], rtol=1e-12, atol=1e-12)  # sic, in Ant-v4
        np.testing.assert_allclose(components["CST"], -0.5 * np.sum(np.square(action.astype(np.float64))), rtol=1e-12)
        assert components["CST"] < 0.0
        if terminated or truncated:
            env.reset()


def test_v4_aliases_and_fallbacks() -> None:
    """HalfCheetah-v4 reward_run, Humanoid-v4 forward_reward / reward_alive / centre of mass, Hopper-v4 fallbacks."""
    env = MultiObjectiveReward(gym.make("HalfCheetah-v4"), "[FWD,DST]")
    env.reset(seed=0)
    x_spawn = env.unwrapped.data.qpos[0]
    for action in random_actions(env, 20):
        _, _, _, _, info = env.step(action)
        assert info["reward_components"]["FWD"] == info["reward_run"]
        np.testing.assert_allclose(info["reward_components"]["DST"], abs(env.unwrapped.data.qpos[0] - x_spawn), rtol=1e-12)

    env = MultiObjectiveReward(gym.make("Humanoid-v4"), "[FWD,HLT,ORG]")
    u = env.unwrapped
    env.reset(seed=0)
    mass_center = gym.envs.mujoco.humanoid_v4.mass_center
    spawn = mass_center(u.model, u.data)
    np.testing.assert_allclose(env.spawn_xy, spawn, rtol=1e-12)
    assert not np.allclose(spawn, u.data.qpos[:2])  # the centre of mass, not the root
    prev_distance = 0.0
    for action in random_actions(env, 20):
        _, _, terminated, _, info = env.step(action)
        components = info["reward_components"]
        assert components["FWD"] == info["forward_reward"]
        assert components["HLT"] == (0.0 if terminated else info["reward_alive"])
        distance = float(np.linalg.norm(mass_center(u.model, u.data) - spawn))
        np.testing.assert_allclose(components["ORG"], (distance - prev_distance) / u.dt, rtol=1e-9, atol=1e-12)
        prev_distance = distance
        if terminated:
            break

    env = MultiObjectiveReward(gym.make("Hopper-v4"), "[FWD,HLT]")
    u = env.unwrapped
    env.reset(seed=0)
    n_terminal = 0
    for action in random_actions(env, 100):
        _, _, terminated, _, info = env.step(action)
        assert "reward_forward" not in info
        np.testing.assert_allclose(info["reward_components"]["FWD"], u._forward_reward_weight * info["x_velocity"], rtol=1e-12)
        assert info["reward_components"]["HLT"] == (0.0 if terminated else 1.0)
        if terminated:
            n_terminal += 1
            assert u.healthy_reward == 1.0  # what Hopper-v4 paid
            env.reset()
    assert n_terminal >= 1


def test_properties_and_reset() -> None:
    env = MultiObjectiveReward(gym.make("Ant-v5"), [(5, "FWD"), "HLT", Objective("CST", 0.5)])
    assert env.objectives == (Objective("FWD", 5.0), Objective("HLT"), Objective("CST", 0.5))
    assert env.objective_names == ("5FWD", "HLT", "0.5CST")
    assert env.reward_space == gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    assert env.get_wrapper_attr("reward_space").shape == (3,)
    assert env.spawn_xy is None
    spawns = []
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        np.testing.assert_array_equal(env.spawn_xy, [info["x_position"], info["y_position"]])
        spawns.append(env.spawn_xy)
    assert not np.allclose(spawns[0], spawns[1])


# ----------------------------------------------------------------------------------------------------------------
# Scalar reward


def test_scalar_reward_env_keeps_the_env_reward() -> None:
    env = MultiObjectiveReward(gym.make("Ant-v5"), "[5FWD,HLT]", scalar_reward="env")
    twin = gym.make("Ant-v5")
    env.reset(seed=0)
    twin.reset(seed=0)
    for action in random_actions(env, 10):
        _, reward, _, _, info = env.step(action)
        _, twin_reward, _, _, _ = twin.step(action)
        assert isinstance(reward, float)
        assert reward == twin_reward
        assert reward != pytest.approx(5 * info["reward_forward"] + info["reward_survive"])


def test_bad_scalar_reward() -> None:
    with pytest.raises(ValueError, match=r"'mean'.*\('sum', 'env'\)|\('sum', 'env'\).*'mean'"):
        MultiObjectiveReward(gym.make("Ant-v5"), "[FWD]", scalar_reward="mean")


# ----------------------------------------------------------------------------------------------------------------
# Errors


def test_unavailable_component_at_first_step() -> None:
    env = MultiObjectiveReward(gym.make("HalfCheetah-v5"), "[FWD,HLT]")
    env.reset(seed=0)
    with pytest.raises(ComponentUnavailableError, match=r"HLT.*HalfCheetah-v5") as error:
        env.step(random_actions(env, 1)[0])
    for key in ("reward_forward", "reward_ctrl", "x_position", "x_velocity"):
        assert key in str(error.value)
    assert isinstance(error.value, ValueError)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "spec", "match"),
    [
        ("CartPole-v1", {}, "[CST]", r"CST.*CartPole-v1.*Box.*Discrete"),
        ("CartPole-v1", {}, "[ORG]", r"ORG.*CartPole-v1.*dt"),
        ("CartPole-v1", {}, "[R0]", r"R0.*CartPole-v1.*reward_space"),
        ("Ant-v4", {}, "[FWD,CNT]", r"CNT.*Ant-v4.*use_contact_forces"),
    ],
)
def test_unavailable_component_at_construction(env_id: str, kwargs: dict[str, Any], spec: str, match: str) -> None:
    with pytest.raises(ComponentUnavailableError, match=match):
        MultiObjectiveReward(gym.make(env_id, **kwargs), spec)


def test_unavailable_position_components() -> None:
    env = MultiObjectiveReward(gym.make("Pendulum-v1"), "[DST]")
    env.reset(seed=0)
    assert env.spawn_xy is None
    with pytest.raises(ComponentUnavailableError, match=r"DST.*Pendulum-v1.*x_position"):
        env.step(random_actions(env, 1)[0])


class SpoilInfo(gym.Wrapper):
    """Replace one info value at one step."""

    def __init__(self, env: gym.Env, key: str, value: float, at_step: int) -> None:
        super().__init__(env)
        self.key, self.value, self.at_step, self.n_steps = key, value, at_step, 0

    def step(self, action: Any) -> tuple[Any, ...]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.n_steps += 1
        if self.n_steps == self.at_step:
            info[self.key] = self.value
        return observation, reward, terminated, truncated, info


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_component_raises(value: float) -> None:
    env = MultiObjectiveReward(SpoilInfo(gym.make("Ant-v5"), "reward_survive", value, at_step=3), "[FWD,HLT,CST]")
    env.reset(seed=0)
    env.step(random_actions(env, 1)[0])
    env.step(random_actions(env, 1)[0])
    with pytest.raises(FloatingPointError, match=rf"HLT is {value}"):
        env.step(random_actions(env, 1)[0])


def test_missing_info_key_later_raises() -> None:
    """An info key that was there at the first step (when FWD chose it) and is gone later."""

    class DropKey(gym.Wrapper):
        n_steps = 0

        def step(self, action: Any) -> tuple[Any, ...]:
            observation, reward, terminated, truncated, info = self.env.step(action)
            self.n_steps += 1
            if self.n_steps > 1:
                del info["reward_forward"]
            return observation, reward, terminated, truncated, info

    env = MultiObjectiveReward(DropKey(gym.make("Ant-v5")), "[HLT,FWD]")
    env.reset(seed=0)
    env.step(random_actions(env, 1)[0])
    with pytest.raises(ComponentUnavailableError, match=r"FWD.*Ant-v5"):
        env.step(random_actions(env, 1)[0])


# ----------------------------------------------------------------------------------------------------------------
# Registration


def test_register_reward_component(clean_registry: None) -> None:
    def speed(prev_info: dict, action: Any, info: dict, env: MultiObjectiveReward) -> float:
        return math.hypot(info["x_velocity"], info["y_velocity"])

    component = register_reward_component("SPD", speed, description="planar speed")
    assert REWARD_COMPONENTS["SPD"] is component
    assert component.description == "planar speed"
    env = MultiObjectiveReward(gym.make("Ant-v5"), "[2SPD,HLT]")
    env.reset(seed=0)
    for action in random_actions(env, 20):
        _, reward, terminated, _, info = env.step(action)
        spd = math.hypot(info["x_velocity"], info["y_velocity"])
        assert info["reward_components"]["SPD"] == spd
        np.testing.assert_allclose(info["vector_reward"], [2 * spd, info["reward_survive"]], rtol=1e-6)
        np.testing.assert_allclose(reward, 2 * spd + info["reward_survive"], rtol=1e-12)
        if terminated:
            env.reset()

    with pytest.raises(ValueError, match=r"'SPD' is already registered.*overwrite=True"):
        register_reward_component("SPD", speed)
    with pytest.raises(ValueError, match=r"'FWD' is already registered"):
        register_reward_component("FWD", speed)
    register_reward_component("SPD", lambda prev_info, action, info, env: 7.0, overwrite=True)
    env = MultiObjectiveReward(gym.make("Ant-v5"), "[SPD]")
    env.reset(seed=0)
    assert env.step(random_actions(env, 1)[0])[1] == 7.0


@pytest.mark.parametrize("name", ["R3", "1AB", "", "A-B", "FW D"])
def test_register_bad_names(name: str, clean_registry: None) -> None:
    with pytest.raises(ValueError, match=repr(name)):
        register_reward_component(name, lambda prev_info, action, info, env: 0.0)
    assert name not in REWARD_COMPONENTS


def test_register_bind_and_check(clean_registry: None) -> None:
    def check(env: MultiObjectiveReward) -> None:
        if not hasattr(env.unwrapped, "_ctrl_cost_weight"):
            raise ComponentUnavailableError("needs _ctrl_cost_weight")

    def bind(env: MultiObjectiveReward, info: dict) -> Callable[..., float]:
        key = "x_velocity"
        if key not in info:
            raise ComponentUnavailableError("needs x_velocity")
        return lambda prev_info, action, info, env: -abs(info[key])

    register_reward_component("ABSV", bind=bind, check=check)
    with pytest.raises(ComponentUnavailableError, match=r"ABSV.*CartPole-v1.*_ctrl_cost_weight"):
        MultiObjectiveReward(gym.make("CartPole-v1"), "[ABSV]")
    env = MultiObjectiveReward(gym.make("HalfCheetah-v5"), "[ABSV]")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(random_actions(env, 1)[0])
    assert reward == -abs(info["x_velocity"]) != 0.0
    with pytest.raises(ValueError, match="exactly one of fn and bind"):
        register_reward_component("XYZ", lambda *args: 0.0, bind=bind)


def test_user_component_key_error_names_info_keys(clean_registry: None) -> None:
    register_reward_component("Z", lambda prev_info, action, info, env: info["z_position"])
    env = MultiObjectiveReward(gym.make("Ant-v5"), "[Z]")
    env.reset(seed=0)
    with pytest.raises(ComponentUnavailableError, match=r"Z.*Ant-v5.*z_position.*'x_position'"):
        env.step(random_actions(env, 1)[0])


# ----------------------------------------------------------------------------------------------------------------
# Objective specs


@pytest.mark.parametrize(
    "spec",
    [
        "[5FWD,HLT,CST]",
        "5FWD+HLT+CST",
        " [ 5 FWD , HLT,CST ] ",
        "[5*FWD,1HLT,1.0CST]",
        "[5.0FWD,HLT,1e0CST]",
        [(5, "FWD"), "HLT", "CST"],
        ("5FWD", (1, "HLT"), Objective("CST")),
        (Objective("FWD", 5), Objective("HLT"), Objective("CST")),
    ],
)
def test_parse_equivalent_specs(spec: Any) -> None:
    objectives = parse_objectives(spec)
    assert objectives == (Objective("FWD", 5.0), Objective("HLT", 1.0), Objective("CST", 1.0))
    assert isinstance(objectives, tuple)
    assert format_objectives(spec) == "[5FWD,HLT,CST]"


def test_parse_weights_and_tags() -> None:
    objectives = parse_objectives("[0.5CST,-1DST,+2.5e-3ORG,.25FWD,1e+20HLT]")
    assert [objective.weight for objective in objectives] == [0.5, -1.0, 2.5e-3, 0.25, 1e20]
    assert [objective.tag for objective in objectives] == ["0.5CST", "-1DST", "0.0025ORG", "0.25FWD", "1e+20HLT"]
    assert format_objectives(objectives) == "[0.5CST,-1DST,0.0025ORG,0.25FWD,1e+20HLT]"
    assert parse_objectives("HLT+1e+20FWD+-2CST") == (Objective("HLT"), Objective("FWD", 1e20), Objective("CST", -2.0))
    assert Objective("FWD", 0.1 + 0.2).tag == "0.30000000000000004FWD"  # "g" would lose it
    assert Objective("FWD", 123456789.0).tag == "123456789FWD"
    assert parse_objectives(Objective("DST", 3)) == (Objective("DST", 3.0),)


def test_exponent_like_names_round_trip(clean_registry: None) -> None:
    register_reward_component("E5X", lambda prev_info, action, info, env: 1.0)
    objective = Objective("E5X", 2.0)
    assert objective.tag == "2*E5X"
    assert parse_objectives(format_objectives([objective])) == (objective,)
    assert parse_objectives("E5X") == (Objective("E5X"),)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("[fwd,HLT]", r"'fwd'.*case-sensitive.*'FWD'.*known components: CNT, CST, DST, FWD, HLT, ORG"),
        ("[5FWD,XYZ]", r"'XYZ'.*known components: CNT, CST, DST, FWD, HLT, ORG"),
        ("[0FWD,HLT]", r"'FWD'.*non-zero.*0FWD"),
        ("[-0.0FWD]", r"non-zero"),
        ("[1e999FWD]", r"finite.*inf"),
        ("[5FWD,HLT,5FWD]", r"'FWD' appears more than once"),
        ("[5FWD,FWD]", r"'FWD' appears more than once"),
        ("", r"Empty.*known components"),
        ("[]", r"Empty"),
        ("  ", r"Empty"),
        ([], r"Empty"),
        ("[FWD,,HLT]", r"',HLT'"),
        ("[FWD,]", r"Cannot read"),
        ("[FWD-CST]", r"after 'FWD'.*'-CST'"),
        ("[FWD HLT]", r"after 'FWD'.*'HLT'"),
        ("[FWD", r"[Bb]rackets"),
        ("[[FWD]]", r"[Bb]rackets"),
        ("nanFWD", r"'nanFWD'.*known components"),
        ("inf*FWD", r"Cannot read|after"),
        ([("five", "FWD")], r"real number.*'five'"),
        ([(True, "FWD")], r"real number.*True"),
        ([("FWD", 5)], r"Cannot read objective"),
        (["5FWD+HLT"], r"one objective"),
        ([5], r"Cannot read objective 5"),
        (5, r"must be a string"),
    ],
)
def test_bad_specs(spec: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_objectives(spec)


def test_objective_validation() -> None:
    for weight in (0, 0.0, math.nan, math.inf, "5", None, True):
        with pytest.raises(ValueError, match="weight"):
            Objective("FWD", weight)  # type: ignore[arg-type]
    for component in ("", "5FWD", "FWD,HLT", 5):
        with pytest.raises(ValueError, match="component"):
            Objective(component)  # type: ignore[arg-type]
    objective = Objective("FWD", 5)
    assert objective.weight == 5.0 and isinstance(objective.weight, float)
    with pytest.raises(AttributeError):
        objective.weight = 2.0  # type: ignore[misc]


def test_unknown_component_vs_vector_entries() -> None:
    """R0, R1, ... parse anywhere; the wrapper checks them against the env."""
    assert parse_objectives("[R1,2R0]") == (Objective("R1"), Objective("R0", 2.0))
    with pytest.raises(ValueError, match="R01"):
        parse_objectives("[R01]")


weights = st.one_of(
    st.just(1.0),
    st.integers(-1000, 1000).filter(bool).map(float),
    st.floats(allow_nan=False, allow_infinity=False).filter(bool),
)


@settings(max_examples=200, deadline=None)
@given(st.permutations((*BUILTINS, "R0", "R12")), st.integers(1, 8), st.lists(weights, min_size=8, max_size=8))
def test_spec_round_trip(names: list[str], k: int, weight_list: list[float]) -> None:
    objectives = tuple(Objective(name, weight) for name, weight in zip(names[:k], weight_list[:k], strict=True))
    text = format_objectives(objectives)
    assert parse_objectives(text) == objectives
    assert format_objectives(text) == text
    assert parse_objectives("+".join(objective.tag for objective in objectives)) == objectives
    assert parse_objectives([(objective.weight, objective.component) for objective in objectives]) == objectives
    assert parse_objectives([objective.tag for objective in objectives]) == objectives
    assert text.startswith("[") and text.endswith("]") and " " not in text


# ----------------------------------------------------------------------------------------------------------------
# SB3 integration


@pytest.mark.parametrize("env_id", ["Ant-v4", "Ant-v5"])
def test_check_env(env_id: str) -> None:
    env = MultiObjectiveReward(gym.make(env_id), "[5FWD,HLT,CST,ORG]")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not even a warning
        check_env(env, warn=True)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(random_actions(env, 1)[0])
    raw = info["reward_components"]
    assert reward == pytest.approx(5 * raw["FWD"] + raw["HLT"] + raw["CST"] + raw["ORG"], rel=1e-12)


def test_make_vec_env() -> None:
    vec_env = make_vec_env(
        "Ant-v5", n_envs=2, seed=0, wrapper_class=MultiObjectiveReward, wrapper_kwargs={"objectives": "[5FWD,HLT,CST]"}
    )
    vec_env.reset()
    weights = np.array([5.0, 1.0, 1.0])
    for action in random_actions(vec_env, 20):
        actions = np.stack([action, -action])
        _, rewards_, _, infos = vec_env.step(actions)
        for i, info in enumerate(infos):
            raw = np.array([info["reward_components"][name] for name in ("FWD", "HLT", "CST")])
            np.testing.assert_allclose(info["vector_reward"], weights * raw, rtol=1e-6)
            np.testing.assert_allclose(raw[2], -0.5 * np.sum(np.square(actions[i].astype(np.float64))), rtol=1e-9)
            np.testing.assert_allclose(rewards_[i], np.sum(weights * raw), rtol=1e-6, atol=1e-6)
    assert vec_env.get_attr("objective_names") == [("5FWD", "HLT", "CST")] * 2
    assert vec_env.get_attr("reward_space")[0].shape == (3,)
    vec_env.close()


# ----------------------------------------------------------------------------------------------------------------
# mo-gymnasium adapter


def test_mo_deep_sea_treasure_order() -> None:
    mo_gym = pytest.importorskip("mo_gymnasium")
    env = MultiObjectiveReward(mo_gym.make("deep-sea-treasure-v0"), "[R1,2R0]")
    twin = mo_gym.make("deep-sea-treasure-v0")
    assert env.reward_space.shape == (2,)
    assert env.objective_names == ("R1", "2R0")
    env.reset(seed=0)
    twin.reset(seed=0)
    n_treasures = 0
    # down, right, down, ... reaches treasures: their reward makes R0 non-zero
    for action in [1, 3, 1, 1, 3, 1, 1, 1, 3, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1]:
        _, reward, terminated, truncated, info = env.step(action)
        _, vector, twin_terminated, _, _ = twin.step(action)
        assert isinstance(reward, float)
        np.testing.assert_array_equal(info["vector_reward"], np.array([vector[1], 2 * vector[0]], dtype=np.float32))
        assert info["reward_components"] == {"R1": float(vector[1]), "R0": float(vector[0])}
        assert reward == pytest.approx(vector[1] + 2 * vector[0])
        assert terminated == twin_terminated
        n_treasures += vector[0] > 0
        if terminated or truncated:
            env.reset()
            twin.reset()
    assert n_treasures >= 1
    check_env(env, warn=True)


def test_mo_errors() -> None:
    mo_gym = pytest.importorskip("mo_gymnasium")
    with pytest.raises(ComponentUnavailableError, match=r"R2.*deep-sea-treasure-v0.*2 entries: R0\.\.R1"):
        MultiObjectiveReward(mo_gym.make("deep-sea-treasure-v0"), "[R2]")
    with pytest.raises(ComponentUnavailableError, match=r"CST.*deep-sea-treasure-v0.*Box"):
        MultiObjectiveReward(mo_gym.make("deep-sea-treasure-v0"), "[R0,CST]")
    env = MultiObjectiveReward(mo_gym.make("deep-sea-treasure-v0"), "[R0]", scalar_reward="env")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"scalar_reward='env'.*deep-sea-treasure-v0.*\(2,\)"):
        env.step(1)


def test_mo_ant_named_and_vector_components() -> None:
    mo_gym = pytest.importorskip("mo_gymnasium")
    env = MultiObjectiveReward(mo_gym.make("mo-ant-v5"), "[R2,5FWD,R0,HLT]")
    twin = mo_gym.make("mo-ant-v5")
    env.reset(seed=0)
    twin.reset(seed=0)
    for action in random_actions(env, 30):
        _, reward, terminated, truncated, info = env.step(action)
        _, vector, _, _, twin_info = twin.step(action)
        expected = np.array([vector[2], 5 * twin_info["reward_forward"], vector[0], twin_info["reward_survive"]])
        np.testing.assert_allclose(info["vector_reward"], expected.astype(np.float32), rtol=1e-6)
        np.testing.assert_allclose(reward, expected.sum(), rtol=1e-6)
        if terminated or truncated:
            break
    check_env(env, warn=True)


def test_mo_behind_linear_reward() -> None:
    """Behind mo-gymnasium's LinearReward (scalar reward), R0.. come from info["vector_reward"]."""
    mo_gym = pytest.importorskip("mo_gymnasium")
    inner = mo_gym.wrappers.LinearReward(mo_gym.make("mo-ant-v5"), weight=np.array([1.0, 0.0, 0.0]))
    env = MultiObjectiveReward(inner, "[R1,R0]", scalar_reward="env")
    env.reset(seed=0)
    for action in random_actions(env, 5):
        _, reward, _, _, info = env.step(action)
        assert reward == info["reward_components"]["R0"] != info["reward_components"]["R1"]
        assert info["vector_reward"].shape == (2,)
