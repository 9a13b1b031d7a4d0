"""
:class:`MultiObjectiveReward`: the gymnasium wrapper that computes the objectives at every step, puts the weighted
vector in ``info["vector_reward"]`` and returns a scalar reward, so that Monitor, ``check_env`` and SB3 keep working.
"""

import math
import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_lex.common.rewards.objectives import Objective, ObjectivesSpec, format_objectives, parse_objectives
from sb3_lex.common.rewards.registry import (
    _REGISTRY,
    _VECTOR_ENTRY,
    BindFn,
    ComponentUnavailableError,
    RewardComponent,
    RewardFn,
    _check_name,
)

__all__ = ["SCALAR_REWARDS", "MultiObjectiveReward"]

SCALAR_REWARDS = ("sum", "env")

_MJ_FREE, _MJ_SLIDE = 0, 2  # mujoco.mjtJoint values, without importing mujoco


def _state_xy(base: gym.Env) -> tuple[float, float] | None:
    """
    The xy position a v4 MuJoCo env reports in info, read from its state at reset (v4 reset infos are empty).

    Humanoid-v4 reports its centre of mass; Ant-v4 the torso, which after reset's ``mj_forward`` sits at
    ``qpos[0:2]`` (free root joint); planar envs (HalfCheetah, Hopper, Walker2d) their root x slide joint.
    """
    model, data = getattr(base, "model", None), getattr(base, "data", None)
    if model is None or not hasattr(data, "qpos") or not hasattr(model, "jnt_type") or model.njnt == 0:
        return None
    for cls in type(base).__mro__:  # gymnasium's humanoid_v4 module defines the mass_center it reports
        mass_center = getattr(sys.modules.get(cls.__module__), "mass_center", None)
        if callable(mass_center):
            xy = mass_center(model, data)
            return float(xy[0]), float(xy[1])
    qpos = data.qpos
    if model.jnt_type[0] == _MJ_FREE:
        return float(qpos[0]), float(qpos[1])
    if model.jnt_type[0] == _MJ_SLIDE and np.array_equal(model.jnt_axis[0], (1, 0, 0)):
        has_y = model.njnt > 1 and model.jnt_type[1] == _MJ_SLIDE and np.array_equal(model.jnt_axis[1], (0, 1, 0))
        return float(qpos[model.jnt_qposadr[0]]), (float(qpos[model.jnt_qposadr[1]]) if has_y else 0.0)
    return None


def _vector_entry(index: int, dim: int) -> BindFn:
    def bind(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
        if np.shape(env.env_reward) == (dim,):
            return lambda prev_info, action, info, env: env.env_reward[index]
        if np.shape(info.get("vector_reward")) == (dim,):  # behind a scalarising wrapper (mo-gymnasium's LinearReward)
            return lambda prev_info, action, info, env: info["vector_reward"][index]
        raise ComponentUnavailableError(
            f"the env's reward_space has shape ({dim},) but it returned reward {env.env_reward!r} and no info 'vector_reward'"
        )

    return bind


class MultiObjectiveReward(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Compute weighted reward components (objectives) at every step, in priority order.

    ``step`` returns a float scalar reward, puts the weighted objectives in ``info["vector_reward"]``
    (float32, shape (K,), the mo-gymnasium convention) and the raw, unweighted values of the components used
    in ``info["reward_components"]`` (name -> float). ``reward_space`` is ``Box(-inf, inf, (K,), float32)``.

    Built-in components (see ``REWARD_COMPONENTS``; add your own with ``register_reward_component``):

    - ``FWD``: forward velocity reward, info ``reward_forward`` (``reward_run``, ``forward_reward``,
      or ``_forward_reward_weight * x_velocity`` on envs that report none of them, e.g. Hopper-v4);
    - ``HLT``: healthy reward, info ``reward_survive`` (``reward_alive``, or the env's ``healthy_reward``),
      0.0 when ``env.unwrapped.is_healthy`` is False after the step (Ant-v4 pays it on its terminal step);
    - ``CST``: control cost, ``-_ctrl_cost_weight * sum(action**2)`` from the action given to ``step``
      (not info ``reward_ctrl``, which Ant-v4 overwrites with the contact cost); needs a Box action space;
    - ``ORG``: ``(dist_t - dist_{t-1}) / dt``, the rate of change of the xy distance from the spawn point;
    - ``DST``: ``dist_t``, the xy distance of info (``x_position``, ``y_position``) from the spawn point
      (planar envs, which report no ``y_position``, use ``|x - x_spawn|``);
    - ``CNT``: contact cost, negative, info ``reward_contact`` (Ant-v4: ``-contact_cost`` with ``use_contact_forces``).

    The spawn point is the position at reset: the reset info's ``x_position``/``y_position`` (v5 envs),
    else the env's state (v4 envs, whose reset info is empty, see ``spawn_xy``).

    Vector-reward envs (mo-gymnasium: ``env.get_wrapper_attr("reward_space")`` has shape (M,)) also offer
    components ``R0`` .. ``R{M-1}``, the entries of their reward vector, so that
    ``MultiObjectiveReward(mo_gymnasium.make("deep-sea-treasure-v0"), "[R1,2R0]")`` selects and orders them
    (named components remain available where the env's info has them, e.g. on ``mo-ant-v5``).

    A component the env cannot provide raises ``ComponentUnavailableError`` (a ``ValueError``) naming the env:
    at construction where knowable (CST on a non-Box action space, ORG without ``dt``, CNT on Ant-v4 without
    contact forces, ``R5`` on a 2-objective env), else at the first step, with the info keys the env does have.
    A NaN or infinite component raises ``FloatingPointError`` naming it.
    ``info["vector_reward"]`` replaces any value the env put there (read first, by ``R0``..).
    The components are bound to the env at the first step (which info keys and attributes to read), so each
    later step only calls them: about 10 us per step for four components.

    :param env: the environment; put this wrapper directly around it, inside any action wrapper such as
        ``MultiDiscreteToBox``, so that CST sees the action the env receives
    :param objectives: the objectives in priority order: a spec such as ``"[5FWD,HLT,CST]"``, see ``parse_objectives``
    :param scalar_reward: the reward ``step`` returns: ``"sum"``, the sum of the weighted objectives, or ``"env"``,
        the env's own scalar reward (an env that returns a vector reward raises ``ValueError`` at the first step:
        use ``"sum"``)
    """

    def __init__(self, env: gym.Env, objectives: ObjectivesSpec, scalar_reward: str = "sum") -> None:
        self.objectives: tuple[Objective, ...] = parse_objectives(objectives)
        gym.utils.RecordConstructorArgs.__init__(
            self, objectives=format_objectives(self.objectives), scalar_reward=scalar_reward
        )
        gym.Wrapper.__init__(self, env)
        if scalar_reward not in SCALAR_REWARDS:
            raise ValueError(f"scalar_reward must be one of {SCALAR_REWARDS}, got {scalar_reward!r}")
        self.scalar_reward = scalar_reward
        self.objective_names: tuple[str, ...] = tuple(objective.tag for objective in self.objectives)
        self.reward_space = spaces.Box(-np.inf, np.inf, shape=(len(self.objectives),), dtype=np.float32)
        self.env_id = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
        #: the wrapped env's own reward at the last step (a float, or the reward vector of a vector-reward env)
        self.env_reward: Any = None
        self._spawn_x: float | None = None
        self._spawn_y: float = 0.0
        self._prev_info: dict[str, Any] = {}
        self._weights = tuple((objective.component, objective.weight) for objective in self.objectives)
        self._components = {name: self._component(name) for name, _ in self._weights}
        self._fns: tuple[tuple[str, RewardFn], ...] | None = None  # bound at the first step
        for component in self._components.values():
            if component.check is not None:
                try:
                    component.check(self)
                except ComponentUnavailableError as error:
                    raise ComponentUnavailableError(
                        f"Reward component {component.name} is not available on {self.env_id}: {error}"
                    ) from None

    def _env_reward_dim(self) -> int | None:
        try:
            reward_space = self.env.get_wrapper_attr("reward_space")
        except AttributeError:
            return None
        shape = getattr(reward_space, "shape", None)
        return int(shape[0]) if shape is not None and len(shape) == 1 else None

    def _component(self, name: str) -> RewardComponent:
        if _VECTOR_ENTRY.fullmatch(name):
            dim = self._env_reward_dim()
            index = int(name[1:])
            if dim is None or index >= dim:
                available = "it has no reward_space" if dim is None else f"its reward vector has {dim} entries: R0..R{dim - 1}"
                raise ComponentUnavailableError(f"Reward component {name} is not available on {self.env_id}: {available}")
            return RewardComponent(
                name, bind=_vector_entry(index, dim), description=f"entry {index} of the env's reward vector"
            )
        _check_name(name, f"objectives of MultiObjectiveReward on {self.env_id}")  # registry changed since parsing
        return _REGISTRY[name]

    @property
    def spawn_xy(self) -> np.ndarray | None:
        """The xy position recorded at the last reset (None when the env reports no position)."""
        return None if self._spawn_x is None else np.array([self._spawn_x, self._spawn_y])

    def _unavailable(self, name: str, reason: Any, info: dict[str, Any]) -> ComponentUnavailableError:
        return ComponentUnavailableError(
            f"Reward component {name} is not available on {self.env_id}: {reason}. Its info keys are {sorted(info)}"
        )

    def _bind(self, info: dict[str, Any]) -> None:
        if self.scalar_reward == "env" and np.ndim(self.env_reward) != 0:
            raise ValueError(
                f"scalar_reward='env' needs a scalar reward, but {self.env_id} returns a reward of shape "
                f"{np.shape(self.env_reward)}: use scalar_reward='sum'"
            )
        fns = []
        for name, component in self._components.items():
            try:
                fns.append((name, component.make_fn(self, info)))
            except ComponentUnavailableError as error:
                raise self._unavailable(name, error, info) from None
        self._fns = tuple(fns)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        Reset the env and record the spawn point.

        :param seed: forwarded to the env
        :param options: forwarded to the env
        :return: the env's observation and info
        """
        observation, info = self.env.reset(seed=seed, options=options)
        self._prev_info = info
        if "x_position" in info:
            self._spawn_x, self._spawn_y = float(info["x_position"]), float(info.get("y_position", 0.0))
            return observation, info
        xy = _state_xy(self.env.unwrapped)
        self._spawn_x, self._spawn_y = (None, 0.0) if xy is None else xy
        if xy is not None:  # components see the spawn point as the previous position
            self._prev_info = {**info, "x_position": xy[0], "y_position": xy[1]}
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """
        Step the env and compute the objectives.

        :param action: the action, forwarded unchanged
        :return: observation, scalar reward (float), terminated, truncated, info with ``vector_reward`` and
            ``reward_components``
        """
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.env_reward = reward
        if self._fns is None:
            self._bind(info)
        prev_info, self._prev_info = self._prev_info, info
        components = {}
        try:
            for name, fn in self._fns:  # type: ignore[union-attr]
                value = float(fn(prev_info, action, info, self))
                if not math.isfinite(value):
                    raise FloatingPointError(f"Reward component {name} is {value} on {self.env_id}")
                components[name] = value
        except KeyError as error:
            raise self._unavailable(name, f"missing info key {error}", info) from error
        weighted = [weight * components[name] for name, weight in self._weights]
        info["reward_components"] = components
        info["vector_reward"] = np.array(weighted, dtype=np.float32)
        scalar = sum(weighted) if self.scalar_reward == "sum" else float(reward)
        return observation, scalar, terminated, truncated, info
