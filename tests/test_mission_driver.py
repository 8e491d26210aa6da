"""The mission driver at the end of its lane: ``mission_lane_end="wait"`` (default) and ``"force"``.

Constructed merge scenes: every vehicle but the mission car, one HV and the AVs is removed, the
AVs are parked far ahead, and the mission car and the HV are put where the scene needs them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic  # noqa: F401  (registers the ids)
from mixedtraffic.actions import IDLE
from mixedtraffic.traffic.scenarios import MissionDriver

MERGE_END = 630.0  # [m] the obstacle at the merge lane's end


def scene(
    lane_end: str, fast: bool, mission_x: float, mission_v: float, hv: tuple[float, float] | None
) -> Any:
    """A merge env with the mission car at ``mission_x`` [m], ``mission_v`` [m/s] on the merge lane
    and, if given, one aggressive HV at (x [m], v [m/s]) in the rightmost highway lane."""
    env = gym.make(
        "mixedtraffic/merge-v0",
        config={
            "mission_lane_end": lane_end,
            "fast": fast,
            "behaviour": "aggressive",
            "safety": None,
        },
    )
    env.reset(seed=3)
    unwrapped: Any = env.unwrapped
    road, mission = unwrapped.road, unwrapped.mission_vehicle
    n = unwrapped.config["lanes_count"]
    humans = [v for v in unwrapped.humans if v is not mission]
    keep = humans[:1] if hv is not None else []
    road.vehicles = [v for v in road.vehicles if v not in humans or v in keep]
    for k, av in enumerate(unwrapped.agents_vehicles):  # parked far ahead, out of the way
        place(road, av, ("c", "d", 0), 1000.0 + 30 * k, 20.0)
    place(road, mission, ("b", "c", n), mission_x, mission_v)
    if hv is not None:
        place(road, keep[0], ("b", "c", n - 1), *hv)
    unwrapped._scene_cache = None  # the env's snapshot of the road, now out of date
    return env


def place(
    road: Any, vehicle: Any, lane_index: tuple[str, str, int], x: float, speed: float
) -> None:
    lane = road.network.get_lane(lane_index)
    vehicle.position = lane.position(x - lane.start[0], 0.0)
    vehicle.heading = lane.heading_at(0.0)
    vehicle.lane_index = vehicle.target_lane_index = lane_index
    vehicle.lane = lane
    vehicle.speed = speed
    if hasattr(vehicle, "target_speed"):
        vehicle.target_speed = speed


@pytest.mark.parametrize("fast", [True, False])
def test_a_waiting_driver_stops_before_the_lane_end_and_does_not_roll_back(fast: bool) -> None:
    # a wall of one car kept alongside: no gap comes
    env = scene("wait", fast, mission_x=560.0, mission_v=15.0, hv=(560.0, 15.0))
    unwrapped: Any = env.unwrapped
    hv = next(v for v in unwrapped.humans if v is not unwrapped.mission_vehicle)
    mission: MissionDriver = unwrapped.mission_vehicle
    assert mission.waits and mission.MIN_SPEED == 0.0
    beside = ("b", "c", unwrapped.config["lanes_count"] - 1)  # the lane next to the mission car
    speeds, xs = [], []
    for _ in range(8):  # the HV is held beside the mission car: no gap comes
        place(unwrapped.road, hv, beside, mission.position[0], 15.0)
        unwrapped._scene_cache = None
        _, _, terminated, truncated, info = env.step((IDLE,) * len(unwrapped.agents_vehicles))
        speeds.append(mission.speed)
        xs.append(mission.position[0])
        assert not mission.crashed
        assert mission.lane_index[2] == unwrapped.config["lanes_count"]  # still on the merge lane
    assert info["mission"]["status"] == "failed"  # it had to stop: the AVs did not let it in
    # never backwards (highway-env bounds the speed softly, through the acceleration, so it can
    # undershoot 0 by a few cm/s for a frame; with highway-env's MIN_SPEED it backs away at -0.7
    # m/s)
    assert min(speeds) > -0.1
    assert np.all(np.diff(xs) > -0.05)
    assert speeds[-1] < 1.0 and max(xs) < MERGE_END - mission.LENGTH / 2  # stopped before the end
    # the wall goes: from standstill it merges into the gap
    place(unwrapped.road, hv, ("c", "d", 0), 1500.0, 30.0)
    unwrapped._scene_cache = None
    for _ in range(10):
        env.step((IDLE,) * len(unwrapped.agents_vehicles))
        if mission.lane_index[2] < unwrapped.config["lanes_count"]:
            break
    assert mission.lane_index[2] == unwrapped.config["lanes_count"] - 1 and not mission.crashed


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize(("lane_end", "changes"), [("wait", False), ("force", True)])
def test_a_waiting_driver_does_not_change_lane_into_a_faster_car_alongside(
    fast: bool, lane_end: str, changes: bool
) -> None:
    # the state that crashed a forcing driver: an aggressive HV alongside, 14 m/s faster
    env = scene(lane_end, fast, mission_x=590.0, mission_v=13.6, hv=(590.8, 27.7))
    unwrapped: Any = env.unwrapped
    mission, n = unwrapped.mission_vehicle, unwrapped.config["lanes_count"]
    hv = next(v for v in unwrapped.humans if v is not mission)
    started: list[bool] = []

    def watch() -> None:  # every simulation frame: steering into the HV's lane while they overlap?
        overlap = abs(hv.position[0] - mission.position[0]) < 0.5 * (hv.LENGTH + mission.LENGTH)
        started.append(bool(overlap and mission.target_lane_index[2] == n - 1))

    unwrapped._automatic_rendering = watch
    env.step((IDLE,) * len(unwrapped.agents_vehicles))
    assert started and any(started) == changes


@pytest.mark.parametrize("fast", [True, False])
def test_a_forcing_driver_that_halts_on_the_merge_lane_has_failed(fast: bool) -> None:
    env = scene("force", fast, mission_x=560.0, mission_v=15.0, hv=(560.0, 15.0))
    unwrapped: Any = env.unwrapped
    hv = next(v for v in unwrapped.humans if v is not unwrapped.mission_vehicle)
    mission = unwrapped.mission_vehicle
    beside = ("b", "c", unwrapped.config["lanes_count"] - 1)  # the lane next to the mission car
    status = "pending"
    for _ in range(15):
        if mission.lane_index[2] == unwrapped.config["lanes_count"]:
            place(unwrapped.road, hv, beside, mission.position[0], 15.0)
        unwrapped._scene_cache = None
        _, _, terminated, truncated, info = env.step((IDLE,) * len(unwrapped.agents_vehicles))
        status = info["mission"]["status"]
        if status != "pending" or terminated or truncated:
            break
    assert status == "failed"


def test_mission_lane_end_is_validated_and_paper_setup_forces() -> None:
    with pytest.raises(ValueError, match="mission_lane_end"):
        gym.make("mixedtraffic/merge-v0", config={"mission_lane_end": "yield"}).reset(seed=0)
    assert mixedtraffic.paper_setup("merge")["mission_lane_end"] == "force"
    env = gym.make("mixedtraffic/exit-v0", config={"mission_lane_end": "force"})
    env.reset(seed=0)
    assert not env.unwrapped.mission_vehicle.waits
