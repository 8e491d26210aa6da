"""Per-agent observations, paper §4: the protocol and registry, kinematics, the VelocityMap.

- :mod:`~mixedtraffic.observations.registry`: the observation protocol, the kinematics
  observation, the registry by name and the config a policy needs;
- :mod:`~mixedtraffic.observations.velocity_map`: the stacked ego-centred images.
"""

from __future__ import annotations

from mixedtraffic.observations.registry import (
    KINEMATICS_FEATURES,
    KinematicsObservation,
    ObservationModel,
    env_config_for,
    observation_from_config,
    policy_observation,
    register_observation,
)
from mixedtraffic.observations.velocity_map import (
    CHANNELS,
    SPEED_MAPS,
    VelocityMap,
    linear_speed_map,
    signed_log_speed_map,
)

__all__ = [
    "CHANNELS",
    "KINEMATICS_FEATURES",
    "KinematicsObservation",
    "ObservationModel",
    "SPEED_MAPS",
    "VelocityMap",
    "env_config_for",
    "linear_speed_map",
    "observation_from_config",
    "policy_observation",
    "register_observation",
    "signed_log_speed_map",
]
