"""Scenarios, paper §2: road geometry, spawning and the mission rule, one file per scenario.

A scenario builds its road, places the vehicles and judges the mission vehicle.
:mod:`~mixedtraffic.traffic.scenarios.base` holds what both share (the AV vehicle class, the mission
driver, the interleaved, jittered spawning of traffic around the mission vehicle);
:mod:`~mixedtraffic.traffic.scenarios.merge` and :mod:`~mixedtraffic.traffic.scenarios.exit` the two
roads.
"""

from __future__ import annotations

from typing import Any

from mixedtraffic.traffic.behaviours import DriverBehaviour
from mixedtraffic.traffic.scenarios.base import (
    AV_COLOUR,
    BEHAVIOUR_COLOURS,
    MISSION_COLOUR,
    MISSION_LANE_ENDS,
    PLAIN_CLASSES,
    AutonomousVehicle,
    HighwayScenario,
    MissionDriver,
    MissionLaneEnd,
    MissionStatus,
    Scenario,
    ScenarioHost,
    SimulationClasses,
    SpawnPlan,
    check_platoon_capacity,
    colour_for,
    place_traffic,
    plan_avs_ahead,
    plan_platoons,
    platoon_gaps,
)
from mixedtraffic.traffic.scenarios.exit import ExitScenario
from mixedtraffic.traffic.scenarios.merge import MergeScenario

__all__ = [
    "AV_COLOUR",
    "BEHAVIOUR_COLOURS",
    "MISSION_COLOUR",
    "MISSION_LANE_ENDS",
    "PLAIN_CLASSES",
    "AutonomousVehicle",
    "ExitScenario",
    "HighwayScenario",
    "MergeScenario",
    "MissionDriver",
    "MissionLaneEnd",
    "MissionStatus",
    "Scenario",
    "ScenarioHost",
    "SimulationClasses",
    "SpawnPlan",
    "check_platoon_capacity",
    "colour_for",
    "place_traffic",
    "plan_avs_ahead",
    "plan_platoons",
    "platoon_gaps",
    "scenario_from_name",
]


def scenario_from_name(
    name: str,
    lanes_count: int,
    speed_limit: float,
    classes: SimulationClasses = PLAIN_CLASSES,
    mission_behaviour: DriverBehaviour | None = None,
    ramp_lengths: tuple[float, float, float] | None = None,
    exit_length: float | None = None,
) -> Scenario:
    """The scenario called ``name`` ("merge" or "exit"), building with ``classes``.

    :param mission_behaviour: the mission HV's behaviour (None: drawn like every other HV's)
    :param ramp_lengths: merge only: straight ramp, converging section and merge lane [m]
        (None: the scenario's defaults)
    :param exit_length: exit only: length of the exit lane [m] (None: the scenario's default)
    """
    common: dict[str, Any] = {
        "lanes_count": lanes_count,
        "speed_limit": speed_limit,
        "classes": classes,
        "mission_behaviour": mission_behaviour,
    }
    scenario: Scenario
    if name == "merge":
        scenario = MergeScenario(**common, ramp_lengths=ramp_lengths)
    elif name == "exit":
        scenario = ExitScenario(**common, exit_length=exit_length)
    else:
        raise ValueError(f"scenario={name!r} is unknown; choose one of ['exit', 'merge']")
    return scenario


