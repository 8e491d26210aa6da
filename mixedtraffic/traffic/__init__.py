"""The traffic, paper §2–3: human-driver behaviours, the road and the scenarios.

- :mod:`~mixedtraffic.traffic.behaviours`: IDM + MOBIL presets and graded aggressiveness (§3);
- :mod:`~mixedtraffic.traffic.road`: highway-env's Road with neighbour search along whole lane
  lines;
- :mod:`~mixedtraffic.traffic.scenarios`: merge and exit, their roads, spawning and mission rule
  (§2).
"""

from __future__ import annotations

from mixedtraffic.traffic.behaviours import (
    AGGRESSIVE,
    CONSERVATIVE,
    EMERGENCY_BRAKING,
    MODERATE,
    PAPER_AGGRESSIVE,
    PRESETS,
    TYPICAL,
    VARIANTS,
    DriverBehaviour,
    HumanDriver,
    graded,
    idm_attributes,
    preset,
    resolve_behaviour,
)
from mixedtraffic.traffic.road import NEIGHBOUR_SEARCHES, MixedRoad, NeighbourSearch, lane_lines

__all__ = [
    "AGGRESSIVE",
    "CONSERVATIVE",
    "DriverBehaviour",
    "EMERGENCY_BRAKING",
    "HumanDriver",
    "MODERATE",
    "MixedRoad",
    "NEIGHBOUR_SEARCHES",
    "NeighbourSearch",
    "PAPER_AGGRESSIVE",
    "PRESETS",
    "TYPICAL",
    "VARIANTS",
    "graded",
    "idm_attributes",
    "lane_lines",
    "preset",
    "resolve_behaviour",
]
