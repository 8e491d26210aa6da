"""The safety prioritizer, paper §7: a time-to-collision action mask.

- :mod:`~mixedtraffic.safety.mask`: the planner and TTC (Algorithm 2) and the safe-action
  selection (Algorithm 3);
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
    Intervention,
    SafetyAssessment,
    SafetyMask,
    apply_safety,
    select_action,
)
from mixedtraffic.safety.wrapper import SafeActions

__all__ = ["FASTER", "IDLE", "Intervention", "LANE_LEFT", "LANE_RIGHT", "OTHERS", "SLOWER", "SafeActions", "SafetyAssessment", "SafetyMask", "apply_safety", "select_action", "ttc_scores"]
