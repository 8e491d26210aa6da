"""The safety prioritizer, paper §7: a time-to-collision action mask.

- :mod:`~mixedtraffic.safety.mask`: the planner and TTC (Algorithm 2);
- :mod:`~mixedtraffic.safety.selection`: the safe-action selection (Algorithm 3), its two rules:
  :func:`select_action` (among the safe actions by Q: Q-network policies, SafeDQN, the frozen
  partners) and :func:`replace_unsafe` (a scripted action by a safe one: the rollout loop's
  scripted policies, the wrapper);
- :mod:`~mixedtraffic.safety.kernel`: the compiled TTC scoring;
- :mod:`~mixedtraffic.safety.wrapper`: :class:`SafeActions`, the mask in front of any policy.
"""

from __future__ import annotations

from mixedtraffic.safety.kernel import ttc_scores
from mixedtraffic.safety.mask import (
    FASTER,
    IDLE,
    LANE_LEFT,
    LANE_RIGHT,
    OTHERS,
    SLOWER,
    SafetyAssessment,
    SafetyMask,
)
from mixedtraffic.safety.selection import (
    REPLACEMENT_ORDER,
    Intervention,
    replace_unsafe,
    select_action,
)
from mixedtraffic.safety.wrapper import SafeActions

__all__ = [
    "FASTER",
    "IDLE",
    "Intervention",
    "LANE_LEFT",
    "LANE_RIGHT",
    "OTHERS",
    "REPLACEMENT_ORDER",
    "SLOWER",
    "SafeActions",
    "SafetyAssessment",
    "SafetyMask",
    "replace_unsafe",
    "select_action",
    "ttc_scores",
]
