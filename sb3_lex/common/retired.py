"""
Options that the Ant studies tried and that no shipped recipe or grid kept. Passing one raises a ``ValueError`` that
names the commit that still has it and the section of ``benchmarks/RESULTS.md`` where its rows are, so that they can
be reproduced; options that moved say where to.
"""

import functools
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

InitT = TypeVar("InitT", bound=Callable[..., None])

#: the last commit with every retired option
RETIRED_AT = "70e0d37"

_RECIPE_STUDY = "The Ant recipe study (300k steps)"
_CROSSQ = "Issue 23, eighth session (2026-12-17): CrossQ's ingredients"
_QUANTILES = "Issue 23, sixth session (2026-12-16): how the gait ends, and a distributional head"
_RESIDUAL = "Issue 23, tenth session (2026-12-17): residual blocks and coarse-to-fine bins"

#: constructor arguments and policy_kwargs that left the package, with the RESULTS.md section of their study
RETIRED_OPTIONS: dict[str, str] = {
    "bin_noise_std": _RECIPE_STUDY,
    "critic_target": _RECIPE_STUDY,
    "dim_combination": _RECIPE_STUDY,
    "reward_scale": _RECIPE_STUDY,
    "target_network": _CROSSQ,
    "td_error_decay": "Slack options (issue 12)",
    "bootstrap": _RECIPE_STUDY,
    "scalarised_exploration": _RECIPE_STUDY,
    "lagrangian_greedy_episodes": (
        "Fourth session (2026-12-16): the whole main job, a lexicographic best model, greedy-episode constraints"
    ),
    "lagrangian_priority": (
        "Ninth session (2026-12-17): the FWD-first keys in the recipe, the main job rerun, priority between constraints"
    ),
    # policy_kwargs
    "n_critics": _RECIPE_STUDY,
    "dueling": _RECIPE_STUDY,
    "n_quantiles": _QUANTILES,
    "cvar_quantiles": _QUANTILES,
    "batch_norm": _CROSSQ,
    "batch_norm_momentum": _CROSSQ,
    "renorm_warmup_steps": _CROSSQ,
    "residual_blocks": _RESIDUAL,
    "residual_expansion": _RESIDUAL,
}

#: options that moved: where they are now
MOVED_OPTIONS: dict[str, str] = {
    "reset_interval": "callback PeriodicResetCallback(interval=...) (sb3_lex.common.schedules)",
    "reset_layers": "callback PeriodicResetCallback(layers=...) (sb3_lex.common.schedules)",
    **{
        f"lagrangian_{name}": f"lagrangian_kwargs=dict({name}=...)"
        for name in (
            "base_weights", "tolerance", "absolute_tolerance", "noise_tolerance", "pid", "relax", "smoothing",
            "forgetting", "warmup_steps",
        )
    },
}  # fmt: skip


def check_retired(options: Iterable[str], where: str) -> None:
    """
    :param options: the names given
    :param where: what they were given to, e.g. ``"BinnedDQN"`` or ``"BinnedDQN policy_kwargs"``
    :raises ValueError: for the first retired or moved name
    """
    for name in options:
        if name in MOVED_OPTIONS:
            raise ValueError(f"{where}: {name!r} moved; use {MOVED_OPTIONS[name]}")
        if name in RETIRED_OPTIONS:
            raise ValueError(
                f"{where}: {name!r} was retired (no shipped recipe or grid used it); commit {RETIRED_AT} still has it, and "
                f"its study is in benchmarks/RESULTS.md, section {RETIRED_OPTIONS[name]!r}"
            )


def rejects_retired(init: InitT) -> InitT:
    """
    Decorate a constructor so that a retired or moved keyword argument raises :func:`check_retired`'s error rather
    than Python's "unexpected keyword argument" (``inspect.signature`` still shows the constructor's own arguments).
    """

    @functools.wraps(init)
    def checked_init(self: Any, *args: Any, **kwargs: Any) -> None:
        check_retired(kwargs, type(self).__name__)
        init(self, *args, **kwargs)

    return checked_init  # type: ignore[return-value]


#: the values that the retired options had by default: a model saved with them (and so without their effect) loads
RETIRED_DEFAULTS: dict[str, Any] = {
    "td_error_decay": 0.99,
    "n_critics": 1,
    "dueling": False,
    "n_quantiles": None,
    "cvar_quantiles": None,
    "batch_norm": False,
    "batch_norm_momentum": 0.01,
    "renorm_warmup_steps": 100_000,
    "residual_blocks": 0,
    "residual_expansion": 4,
}


def without_retired_defaults(kwargs: dict[str, Any], where: str) -> dict[str, Any]:
    """
    :param kwargs: e.g. a loaded model's ``policy_kwargs``
    :param where: what they are given to, for the error message
    :return: ``kwargs`` without the retired options that hold their old defaults
    :raises ValueError: :func:`check_retired`'s, for a retired option set to another value
    """
    kept = {key: value for key, value in kwargs.items() if not (key in RETIRED_DEFAULTS and value == RETIRED_DEFAULTS[key])}
    check_retired(kept, where)
    return kept
