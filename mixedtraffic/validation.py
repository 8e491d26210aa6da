"""Shared checks of configuration values (the env, the safety mask and the observations use them)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["is_finite_number"]


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite real number, Python's or numpy's (not a bool, a string, NaN
    or an infinity)."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)
    return real and math.isfinite(value)
