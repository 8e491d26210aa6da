"""Per-agent rewards, paper §5: reward-term algebra, ego and social terms, SVO.

- :mod:`~mixedtraffic.rewards.terms`: the term algebra and the ego traffic metrics (the r_i);
- :mod:`~mixedtraffic.rewards.svo`: the context a term reads, the social terms and the SVO
  reward that mixes them.
"""

from __future__ import annotations

from mixedtraffic.rewards.svo import (
    DEFAULT_MISSION_WEIGHT,
    DEFAULT_PHI,
    LANE_CHANGE_ACTIONS,
    Cooperation,
    MissionBonus,
    SVOReward,
    Sympathy,
    default_ego_utility,
    default_reward,
    default_social,
    default_vehicle_utility,
    social_sum,
)
from mixedtraffic.rewards.terms import (
    Crash,
    LaneChange,
    MissionAccomplished,
    RewardContext,
    RewardTerm,
    Scaled,
    Speed,
    Sum,
    VehicleMetric,
    recent_mission_credit,
)

__all__ = [
    "Cooperation",
    "Crash",
    "DEFAULT_MISSION_WEIGHT",
    "DEFAULT_PHI",
    "LANE_CHANGE_ACTIONS",
    "LaneChange",
    "MissionAccomplished",
    "MissionBonus",
    "RewardContext",
    "RewardTerm",
    "SVOReward",
    "Scaled",
    "Speed",
    "Sum",
    "Sympathy",
    "VehicleMetric",
    "default_ego_utility",
    "default_reward",
    "default_social",
    "default_vehicle_utility",
    "recent_mission_credit",
    "social_sum",
]
