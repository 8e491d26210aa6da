"""The environment, paper §1–2: reset, step, per-agent rewards and info, the scene.

:mod:`~mixedtraffic.env.core` holds :class:`MixedTrafficEnv`, its default config and its
validation.
"""

from __future__ import annotations

from mixedtraffic.env.core import (
    ACTIONS,
    AV_ACTIONS,
    SCENARIO_IDS,
    SPAWNS,
    TERMINATE_ON,
    MixedTrafficEnv,
    paper_setup,
)

__all__ = ["ACTIONS", "AV_ACTIONS", "MixedTrafficEnv", "SCENARIO_IDS", "SPAWNS", "TERMINATE_ON", "paper_setup"]
