"""
The built-in reward components, one function each, registered on import: ``FWD`` (forward velocity reward),
``HLT`` (healthy reward, 0 on an unhealthy step), ``CST`` (control cost), ``ORG`` (rate of change of the distance
from the spawn point), ``DST`` (that distance), ``CNT`` (contact cost). Each is bound to the env at the first step
(``bind``), choosing once which info key or attribute it reads.
"""

import math
from collections.abc import Callable, Sequence
from numbers import Real
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from sb3_lex.common.rewards.registry import ComponentUnavailableError, RewardFn, register_reward_component

if TYPE_CHECKING:
    from sb3_lex.common.rewards.wrapper import MultiObjectiveReward

__all__: list[str] = []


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
