"""
Reward components, objective specs and the ``MultiObjectiveReward`` wrapper.

A *reward component* is a small named function ``fn(prev_info, action, info, env) -> float`` of the previous
step's info, the action, the new info and the wrapper (``env``; ``env.unwrapped`` is the MuJoCo env).
An *objective* is a weighted component; a spec such as ``"[5FWD,HLT,CST]"`` lists objectives in priority order.
``MultiObjectiveReward`` computes the objectives at every step, puts the weighted vector in
``info["vector_reward"]`` and returns a scalar reward, so that Monitor, ``check_env`` and SB3 keep working.
"""

import math
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from numbers import Real
from types import MappingProxyType
from typing import Any, SupportsFloat, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = [
    "REWARD_COMPONENTS",
    "ComponentUnavailableError",
    "MultiObjectiveReward",
    "Objective",
    "RewardComponent",
    "format_objectives",
    "parse_objectives",
    "register_reward_component",
]

#: ``fn(prev_info, action, info, env) -> float``: the per-step function of a reward component
RewardFn = Callable[[dict[str, Any], Any, dict[str, Any], "MultiObjectiveReward"], SupportsFloat]
#: ``bind(env, info) -> RewardFn``: chooses the per-step function once, at the first step, from the first info
BindFn = Callable[["MultiObjectiveReward", dict[str, Any]], RewardFn]
#: ``check(env) -> None``: called at construction, raises ``ComponentUnavailableError`` if the env cannot provide it
CheckFn = Callable[["MultiObjectiveReward"], None]
#: What ``parse_objectives`` accepts
ObjectivesSpec = Union[str, "Objective", Sequence[Union[str, "Objective", tuple[float, str]]]]

SCALAR_REWARDS = ("sum", "env")

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# R0, R1, ...: the entries of the wrapped env's own reward vector (mo-gymnasium envs); reserved names
_VECTOR_ENTRY = re.compile(r"R(0|[1-9][0-9]*)")
# one term of a spec string: an optional weight (optionally followed by '*'), then a component name
_TERM = re.compile(
    r"\s*(?:(?P<weight>[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)\s*\*?\s*)?(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*"
)
# a name that would be read as the exponent of the weight before it ("2E5X" is 2e5 * X): tags write "2*E5X"
_EXPONENT_LIKE = re.compile(r"[eE][0-9]")


class ComponentUnavailableError(ValueError):
    """The wrapped env cannot provide a reward component (missing info key, attribute or action space)."""


@dataclass(frozen=True)
class RewardComponent:
    """
    A registered reward component.

    :param name: the name used in objective specs (case-sensitive)
    :param fn: the per-step function ``fn(prev_info, action, info, env) -> float`` (or None when ``bind`` is given)
    :param bind: ``bind(env, info) -> fn``, called once at the first step with the first step's info,
        for components whose function depends on what the env reports; raises ``ComponentUnavailableError``
    :param check: ``check(env)``, called when the wrapper is built; raises ``ComponentUnavailableError``
    :param description: one line for documentation and error messages
    """

    name: str
    fn: RewardFn | None = None
    bind: BindFn | None = None
    check: CheckFn | None = None
    description: str = ""

    def make_fn(self, env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
        """
        :param env: the wrapper
        :param info: the info of the first step
        :return: the per-step function for this env
        """
        if self.bind is not None:
            return self.bind(env, info)
        assert self.fn is not None
        return self.fn


_REGISTRY: dict[str, RewardComponent] = {}
#: Read-only view of the registered components, name -> ``RewardComponent`` (``R0``, ``R1``, ... are not listed:
#: they exist on vector-reward envs only)
REWARD_COMPONENTS: Mapping[str, RewardComponent] = MappingProxyType(_REGISTRY)


def register_reward_component(
    name: str,
    fn: RewardFn | None = None,
    *,
    bind: BindFn | None = None,
    check: CheckFn | None = None,
    description: str = "",
    overwrite: bool = False,
) -> RewardComponent:
    """
    Register a reward component so that objective specs can name it.

    A ``KeyError`` raised by ``fn`` (a missing info key) becomes a ``ComponentUnavailableError`` naming the env
    and its info keys. Registration is per process: register in a module that the env's process imports
    (e.g. the one defining ``fn``) when using ``SubprocVecEnv`` with the ``spawn`` start method.

    :param name: a name such as ``"SPD"``: letters, digits and ``_``, not starting with a digit,
        case-sensitive; ``R0``, ``R1``, ... are reserved for the entries of a vector reward
    :param fn: ``fn(prev_info, action, info, env) -> float``; ``env`` is the ``MultiObjectiveReward`` wrapper
        (``env.unwrapped``, ``env.spawn_xy``, ``env.env_reward`` are available)
    :param bind: instead of ``fn``: ``bind(env, info) -> fn``, called once at the first step, so that the
        choice of info keys or attributes is made once, not at every step
    :param check: optional ``check(env)`` run when the wrapper is built, raising ``ComponentUnavailableError``
    :param description: one line describing the component
    :param overwrite: allow replacing an already registered component
    :return: the registered component
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise ValueError(f"A reward component name must be letters, digits and '_', not starting with a digit, got {name!r}")
    if _VECTOR_ENTRY.fullmatch(name):
        raise ValueError(f"{name!r} is reserved for entry {name[1:]} of a vector reward (R0, R1, ...)")
    if (fn is None) == (bind is None):
        raise ValueError(f"Give exactly one of fn and bind for reward component {name!r}")
    for label, value in (("fn", fn), ("bind", bind), ("check", check)):
        if value is not None and not callable(value):
            raise ValueError(f"{label} of reward component {name!r} must be callable, got {value!r}")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"Reward component {name!r} is already registered; pass overwrite=True to replace it")
    component = RewardComponent(name=name, fn=fn, bind=bind, check=check, description=description)
    _REGISTRY[name] = component
    return component


def _known_components() -> str:
    return ", ".join(sorted(_REGISTRY)) + ", and R0, R1, ... (the entries of a vector reward)"


def _check_name(name: str, where: str) -> None:
    if name in _REGISTRY or _VECTOR_ENTRY.fullmatch(name):
        return
    hint = ""
    matches = [known for known in _REGISTRY if known.lower() == name.lower()]
    if matches:
        hint = f" (names are case-sensitive: did you mean {matches[0]!r}?)"
    raise ValueError(f"Unknown reward component {name!r} in {where}{hint}; known components: {_known_components()}")


# ----------------------------------------------------------------------------------------------------------------
# Objectives and their spec syntax


def _format_weight(weight: float) -> str:
    text = format(weight, "g")
    if float(text) != weight:  # "g" keeps 6 significant digits: fall back to the shortest exact form
        text = repr(weight)
        if text.endswith(".0"):
            text = text[:-2]
    return text


@dataclass(frozen=True)
class Objective:
    """
    A weighted reward component: the objective ``weight * component``.

    :param component: the component's name, e.g. ``"FWD"`` (checked against the registry by ``parse_objectives``)
    :param weight: a finite, non-zero real number
    """

    component: str
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.component, str) or _NAME.fullmatch(self.component) is None:
            raise ValueError(f"An objective's component must be a name such as 'FWD', got {self.component!r}")
        weight = self.weight
        if isinstance(weight, bool) or not isinstance(weight, Real):
            raise ValueError(f"The weight of objective {self.component!r} must be a real number, got {weight!r}")
        weight = float(weight)
        if not math.isfinite(weight) or weight == 0.0:
            raise ValueError(f"The weight of objective {self.component!r} must be finite and non-zero, got {weight!r}")
        object.__setattr__(self, "weight", weight)

    @property
    def tag(self) -> str:
        """The canonical short form: ``"5FWD"``, ``"HLT"`` (weight 1), ``"0.5CST"``, ``"-1DST"``."""
        if self.weight == 1.0:
            return self.component
        separator = "*" if _EXPONENT_LIKE.match(self.component) else ""
        return f"{_format_weight(self.weight)}{separator}{self.component}"


def _parse_string(spec: str) -> list[Objective]:
    text = spec.strip()
    if text.startswith("[") and text.endswith("]"):
        text = text[1:-1]
    if "[" in text or "]" in text:
        raise ValueError(f"Unbalanced brackets in objective spec {spec!r}: expected e.g. '[5FWD,HLT,CST]'")
    if not text.strip():
        raise ValueError(
            f"Empty objective spec {spec!r}: expected e.g. '[5FWD,HLT,CST]'; known components: {_known_components()}"
        )
    objectives = []
    position = 0
    while True:
        match = _TERM.match(text, position)
        if match is None:
            raise ValueError(
                f"Cannot read an objective at {text[position:]!r} in spec {spec!r}: expected [weight]NAME "
                f"such as '5FWD' or 'HLT', separated by ',' or '+'"
            )
        weight = 1.0 if match["weight"] is None else float(match["weight"])
        try:
            objectives.append(Objective(match["name"], weight))
        except ValueError as error:
            raise ValueError(f"{error} (term {match.group().strip()!r} of spec {spec!r})") from None
        position = match.end()
        if position == len(text):
            return objectives
        if text[position] not in ",+":
            raise ValueError(
                f"Expected ',' or '+' after {match.group().strip()!r} in objective spec {spec!r}, got {text[position:]!r}"
            )
        position += 1


def _parse_item(item: Any, spec: Any) -> Objective:
    if isinstance(item, Objective):
        return item
    if isinstance(item, str):
        parsed = _parse_string(item)
        if len(parsed) != 1:
            raise ValueError(f"Each item of objective list {spec!r} must be one objective, got {item!r}")
        return parsed[0]
    if isinstance(item, tuple | list) and len(item) == 2 and isinstance(item[1], str):
        return Objective(item[1], item[0])
    raise ValueError(f"Cannot read objective {item!r} in {spec!r}: expected 'NAME', '5NAME', (weight, 'NAME') or an Objective")


def parse_objectives(spec: ObjectivesSpec) -> tuple[Objective, ...]:
    """
    Parse an objective spec: weighted reward components in priority order.

    Accepted forms: ``"[5FWD,HLT,CST]"``, ``"5FWD+HLT+CST"``, ``"[2.5*FWD, -1e-2CST]"``,
    ``[(5, "FWD"), "HLT", "CST"]``, an ``Objective`` or a sequence of them (returned as a tuple).
    A weight is a decimal number before the name (optionally followed by ``*``); no weight means 1.
    Names are case-sensitive. ``R0``, ``R1``, ... name the entries of a vector reward (mo-gymnasium envs):
    whether the env has them is checked by ``MultiObjectiveReward``.

    :param spec: the spec
    :return: the objectives, in priority order
    :raises ValueError: on an empty spec, an unknown or duplicated component, or a zero or non-finite weight
    """
    if isinstance(spec, str):
        objectives = _parse_string(spec)
    elif isinstance(spec, Objective):
        objectives = [spec]
    elif isinstance(spec, Sequence):
        objectives = [_parse_item(item, spec) for item in spec]
    else:
        raise ValueError(f"An objective spec must be a string such as '[5FWD,HLT,CST]' or a sequence, got {spec!r}")
    if not objectives:
        raise ValueError(f"Empty objective spec {spec!r}; known components: {_known_components()}")
    seen = set()
    for objective in objectives:
        _check_name(objective.component, f"objective spec {spec!r}")
        if objective.component in seen:
            raise ValueError(f"Reward component {objective.component!r} appears more than once in objective spec {spec!r}")
        seen.add(objective.component)
    return tuple(objectives)


def format_objectives(objectives: ObjectivesSpec) -> str:
    """
    The canonical tag string of a spec, e.g. ``"[5FWD,HLT,CST]"``: ``parse_objectives`` reads it back exactly.

    :param objectives: anything ``parse_objectives`` accepts
    :return: the tag string
    """
    return "[" + ",".join(objective.tag for objective in parse_objectives(objectives)) + "]"


# ----------------------------------------------------------------------------------------------------------------
# The built-in components


def _first_key(info: dict[str, Any], keys: Sequence[str]) -> str | None:
    return next((key for key in keys if key in info), None)


def _bind_forward(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    # Ant/Hopper/Walker2d/Humanoid-v5, Ant-v4: reward_forward; HalfCheetah-v4: reward_run; Humanoid-v4: forward_reward
    key = _first_key(info, ("reward_forward", "reward_run", "forward_reward"))
    if key is not None:
        return lambda prev_info, action, info, env: info[key]
    base = env.unwrapped
    if "x_velocity" in info and hasattr(base, "_forward_reward_weight"):  # Hopper-v4, Walker2d-v4
        weight = float(base._forward_reward_weight)
        return lambda prev_info, action, info, env: weight * info["x_velocity"]
    raise ComponentUnavailableError(
        "needs info 'reward_forward' (or 'reward_run', 'forward_reward'), "
        "or info 'x_velocity' and the env's _forward_reward_weight"
    )


def _bind_healthy(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    base = env.unwrapped
    key = _first_key(info, ("reward_survive", "reward_alive"))
    if key is None and not hasattr(base, "healthy_reward"):
        raise ComponentUnavailableError("needs info 'reward_survive' (or 'reward_alive') or the env's healthy_reward")
    if not hasattr(base, "is_healthy"):
        return lambda prev_info, action, info, env: info[key]
    # 0 on an unhealthy step: v4 envs pay healthy_reward on their terminal unhealthy step (terminate_when_unhealthy)
    if key is None:  # Hopper-v4, Walker2d-v4 do not report it in info
        return lambda prev_info, action, info, env: base.healthy_reward if base.is_healthy else 0.0
    return lambda prev_info, action, info, env: info[key] if base.is_healthy else 0.0


def _check_ctrl(env: "MultiObjectiveReward") -> None:
    if not isinstance(env.env.action_space, spaces.Box):
        raise ComponentUnavailableError(f"needs a Box action space, got {env.env.action_space}")
    if not hasattr(env.unwrapped, "_ctrl_cost_weight"):
        raise ComponentUnavailableError("needs the env's _ctrl_cost_weight")


def _bind_ctrl(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    weight = float(env.unwrapped._ctrl_cost_weight)

    def ctrl_cost(prev_info: dict[str, Any], action: Any, info: dict[str, Any], env: "MultiObjectiveReward") -> float:
        flat = np.asarray(action, dtype=np.float64)
        return -weight * float(np.vdot(flat, flat))

    return ctrl_cost


def _distance_fn(info: dict[str, Any]) -> Callable[[dict[str, Any], "MultiObjectiveReward"], float]:
    """xy distance of the position in an info from the spawn point; planar envs (no 'y_position') use x only."""
    if "x_position" not in info:
        raise ComponentUnavailableError("needs info 'x_position' (and 'y_position' where the env is not planar)")
    if "y_position" in info:
        return lambda info, env: math.hypot(info["x_position"] - env._spawn_x, info["y_position"] - env._spawn_y)
    return lambda info, env: abs(info["x_position"] - env._spawn_x)


def _check_spawn(env: "MultiObjectiveReward") -> None:
    if env._spawn_x is None:
        raise ComponentUnavailableError("needs a spawn point: reset info with 'x_position' or a MuJoCo root joint")


def _bind_distance(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    distance = _distance_fn(info)
    _check_spawn(env)
    return lambda prev_info, action, info, env: distance(info, env)


def _check_dt(env: "MultiObjectiveReward") -> None:
    if not isinstance(getattr(env.unwrapped, "dt", None), Real):
        raise ComponentUnavailableError("needs the env's time step dt")


def _bind_origin_rate(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    distance = _distance_fn(info)
    _check_spawn(env)
    dt = float(env.unwrapped.dt)
    # prev_info of the first step is the reset info, completed with the spawn point when it lacks the position
    return lambda prev_info, action, info, env: (distance(info, env) - distance(prev_info, env)) / dt


def _check_contact(env: "MultiObjectiveReward") -> None:
    if getattr(env.unwrapped, "_use_contact_forces", True) is False:
        raise ComponentUnavailableError("the env was made with use_contact_forces=False (Ant-v4): it has no contact cost")


def _bind_contact(env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
    if "reward_contact" in info:  # v5
        return lambda prev_info, action, info, env: info["reward_contact"]
    base = env.unwrapped
    if getattr(base, "_use_contact_forces", False) and hasattr(base, "contact_cost"):  # Ant-v4, use_contact_forces=True
        return lambda prev_info, action, info, env: -base.contact_cost
    raise ComponentUnavailableError("needs info 'reward_contact' (v5) or an Ant-v4 made with use_contact_forces=True")


register_reward_component("FWD", bind=_bind_forward, description="forward velocity reward (info 'reward_forward')")
register_reward_component("HLT", bind=_bind_healthy, description="healthy / survive reward, 0 on an unhealthy step")
register_reward_component(
    "CST", bind=_bind_ctrl, check=_check_ctrl, description="control cost, negative: -ctrl_cost_weight * sum(action**2)"
)
register_reward_component(
    "ORG",
    bind=_bind_origin_rate,
    check=_check_dt,
    description="rate of change of the xy distance from the spawn point, per second",
)
register_reward_component("DST", bind=_bind_distance, description="xy distance from the spawn point")
register_reward_component(
    "CNT", bind=_bind_contact, check=_check_contact, description="contact cost, negative (info 'reward_contact')"
)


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


# ----------------------------------------------------------------------------------------------------------------
# The wrapper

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
