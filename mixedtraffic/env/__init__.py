"""The environment, paper §1–2: reset, step, per-agent rewards and info, the scene.

- :mod:`~mixedtraffic.env.core`: :class:`MixedTrafficEnv`, :func:`av_crashed` (the one AV-crash
  predicate) and :func:`multi_agent_env` (the env behind gymnasium's wrappers);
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
from mixedtraffic.env.core import (
    ACTIONS,
    SCENARIO_IDS,
    MixedTrafficEnv,
    av_crashed,
    multi_agent_env,
)

__all__ = [
    "ACTIONS",
    "AV_ACTIONS",
    "MixedTrafficEnv",
    "SCENARIO_IDS",
    "SPAWNS",
    "TERMINATE_ON",
    "av_crashed",
    "default_config",
    "paper_setup",
    "multi_agent_env",
    "safety_mask",
    "validate",
]
