"""Shared checks of configuration values (the env, the safety mask and the observations use
them)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["increasing_speeds", "is_finite_number"]


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite real number, Python's or numpy's (not a bool, a string, NaN
    or an infinity)."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    return real and math.isfinite(value)


def increasing_speeds(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf
) -> np.ndarray:
    """``value`` as at least two finite, strictly increasing speeds [m/s] in [``low``, ``high``].

    :raises ValueError: naming ``name`` and its value otherwise (strings and nested lists too)
    """
    bounds = "" if math.isinf(low) and math.isinf(high) else f" in [{low:g}, {high:g}]"
    message = f"{name}={value!r} must list at least two increasing speeds{bounds} [m/s]"
    try:
        speeds = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if (
        speeds.ndim != 1
        or speeds.size < 2
        or not np.all(np.isfinite(speeds))
        or np.any(np.diff(speeds) <= 0)
        or speeds[0] < low
        or speeds[-1] > high
    ):
        raise ValueError(message)
    return speeds
