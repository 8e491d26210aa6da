"""The environment, paper §1–2: reset, step, per-agent rewards and info, the scene.

- :mod:`~mixedtraffic.env.core`: :class:`MixedTrafficEnv`;
- :mod:`~mixedtraffic.env.config`: its keys and defaults, their bounds and validation, and
  :func:`paper_setup`.
"""

from __future__ import annotations

from mixedtraffic.env.config import (
    AV_ACTIONS,
    SPAWNS,
    TERMINATE_ON,
    default_config,
    paper_setup,
    safety_mask,
    validate,
)
from mixedtraffic.env.core import ACTIONS, SCENARIO_IDS, MixedTrafficEnv

__all__ = [
    "ACTIONS",
    "AV_ACTIONS",
    "MixedTrafficEnv",
    "SCENARIO_IDS",
    "SPAWNS",
    "TERMINATE_ON",
    "default_config",
    "paper_setup",
    "safety_mask",
    "validate",
]
