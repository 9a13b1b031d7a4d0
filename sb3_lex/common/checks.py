"""
Argument checks shared by the algorithms' constructors: each raises a ``ValueError`` that names the argument, the
value it got and what is allowed, so a constructor states its rules in one line each.
"""

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def is_number(value: Any) -> bool:
    """:return: whether ``value`` is a finite real number (``True``/``False`` are not numbers here)"""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool) and math.isfinite(value)


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> None:
    """:raises ValueError: unless ``value`` is one of ``allowed``"""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """:raises ValueError: unless ``value`` is True or False"""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be True or False, got {value!r}")


def check_int(name: str, value: Any, minimum: int = 0) -> None:
    """:raises ValueError: unless ``value`` is an int >= ``minimum``"""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


def _range_text(low: float, high: float, low_open: bool, high_open: bool) -> str:
    if high == math.inf:
        return f"> {low:g}" if low_open else f">= {low:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def check_number(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf, *, low_open: bool = False, high_open: bool = False
) -> None:
    """
    :raises ValueError: unless ``value`` is a finite number from ``low`` to ``high`` (each end closed unless
        ``low_open`` / ``high_open``)
    """
    inside = is_number(value) and (value > low if low_open else value >= low)
    if not (inside and (value < high if high_open else value <= high)):
        raise ValueError(f"{name} must be a finite number {_range_text(low, high, low_open, high_open)}, got {value!r}")


def check_numbers(name: str, value: Any, low: float = 0.0, high: float = math.inf, *, high_open: bool = False) -> None:
    """:raises ValueError: unless ``value`` is one number from ``low`` to ``high`` or a non-empty list of them"""
    values = list(value) if isinstance(value, list | tuple) else [value]
    if not values or not all(is_number(v) and low <= v and (v < high if high_open else v <= high) for v in values):
        range_text = _range_text(low, high, False, high_open)
        raise ValueError(f"{name} must be a finite number {range_text} or a list of them, got {value!r}")
