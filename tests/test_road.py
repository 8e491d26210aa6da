"""Neighbour search along lane lines (mixedtraffic.traffic.road): no blind spot at a segment
boundary."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import pytest

import mixedtraffic  # noqa: F401  (registers the env ids)
from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.sim.fast_road import FastHumanDriver, FastRoad
from mixedtraffic.traffic.behaviours import AGGRESSIVE, HumanDriver
from mixedtraffic.traffic.road import MixedRoad, lane_lines

BOUNDARY = 480.0  # [m] merge's node b: segment a→b ends, b→c begins


def empty_merge(fast: bool, search: str = "lane_line") -> tuple[MixedRoad, type[HumanDriver]]:
    """The merge road with no traffic, and the HV class that drives on it."""
    env = MixedTrafficEnv(
        "merge", config={"fast": fast, "neighbour_search": search, "lanes_count": 2}
    )
    env.reset(seed=0)
    road = env.road
    assert isinstance(road, MixedRoad)
    road.vehicles.clear()
    return road, FastHumanDriver if fast else HumanDriver


def place(
    road: MixedRoad, cls: type[HumanDriver], lane: int, x: float, speed: float
) -> HumanDriver:
    segment = ("a", "b", lane) if x < BOUNDARY else ("b", "c", lane)
    position = road.network.get_lane(segment).position(x - (0.0 if x < BOUNDARY else BOUNDARY), 0.0)
    vehicle = cls(road, position, 0.0, speed, behaviour=AGGRESSIVE)
    vehicle.enable_lane_change = False
    road.vehicles.append(vehicle)
    return vehicle


def acceleration_after_one_frame(road: MixedRoad, vehicle: Any) -> float:
    road.act()
    road.step(1 / 15)
    return float(vehicle.action["acceleration"])


def test_lane_lines_join_the_collinear_highway_segments_only() -> None:
    road, _ = empty_merge(fast=False)
    lines = lane_lines(road.network)
    assert lines[("a", "b", 1)] == (("a", "b", 1), ("b", "c", 1), ("c", "d", 1))
    assert lines[("b", "c", 0)] == (("a", "b", 0), ("b", "c", 0), ("c", "d", 0))
    assert ("b", "c", 2) not in lines  # the merge lane has no partner segment
    assert ("j", "k", 0) not in lines and ("k", "b", 0) not in lines  # the ramp keeps its own


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("past", [1.0, 10.0, 20.0, 30.0])
def test_a_leader_past_a_segment_boundary_is_found(fast: bool, past: float) -> None:
    road, cls = empty_merge(fast)
    follower = place(road, cls, 1, BOUNDARY - 12.0, 25.0)
    leader = place(road, cls, 1, BOUNDARY + past, 10.0)
    assert road.neighbour_vehicles(follower) == (leader, None)
    assert road.neighbour_vehicles(leader) == (None, follower)
    # IDM: the follower brakes for the slow leader (in the fast path, from the frame's index)
    assert acceleration_after_one_frame(road, follower) < 0


@pytest.mark.parametrize("fast", [False, True])
def test_highway_env_segment_search_is_blind_there(fast: bool) -> None:
    """``neighbour_search="segment"`` is highway-env's search: the same leader goes unseen."""
    road, cls = empty_merge(fast, search="segment")
    follower = place(road, cls, 1, BOUNDARY - 12.0, 25.0)
    place(road, cls, 1, BOUNDARY + 20.0, 10.0)
    assert road.neighbour_vehicles(follower) == (None, None)
    assert acceleration_after_one_frame(road, follower) > 0


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("search", ["lane_line", "segment"])
def test_mobil_sees_the_new_follower_behind_the_boundary(fast: bool, search: str) -> None:
    """A driver just past the boundary, stuck behind a slow car, changes lane only when it does
    not see the fast car closing in behind the boundary in the target lane."""
    road, cls = empty_merge(fast, search)
    driver = place(road, cls, 0, BOUNDARY + 8.0, 20.0)
    driver.enable_lane_change = True
    driver.timer = 10.0  # its lane-change delay has passed
    place(road, cls, 0, BOUNDARY + 25.0, 10.0)  # the slow car ahead: an incentive to leave
    fast_follower = place(road, cls, 1, BOUNDARY - 8.0, 30.0)
    new_lane = ("b", "c", 1)
    assert road.neighbour_vehicles(driver, new_lane)[1] is (
        fast_follower if search == "lane_line" else None
    )
    road.act()
    changed = driver.target_lane_index == new_lane
    assert changed == (search == "segment")


def test_fast_and_plain_agree_with_highway_env_search() -> None:
    from tests.test_sim import assert_same_trajectories, rollout

    plain = rollout("merge", "aggressive", fast=False, search="segment")
    assert_same_trajectories(plain, rollout("merge", "aggressive", fast=True, search="segment"))


def test_fast_road_is_a_mixed_road() -> None:
    assert issubclass(FastRoad, MixedRoad)


def test_neighbour_search_is_validated() -> None:
    with pytest.raises(ValueError, match="neighbour_search='v1'.*lane_line"):
        MixedTrafficEnv("merge", config={"neighbour_search": "v1"})


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["merge", "exit"])
def test_human_drivers_alone_do_not_crash_into_each_other(scenario: str) -> None:
    """200 aggressive episodes with AVs that only IDLE: no crash that involves HVs only."""
    env = gym.make(
        f"mixedtraffic/{scenario}-v0",
        config={"behaviour": "aggressive", "safety": None, "terminate_on": "never"},
    )
    human_only = []
    for seed in range(200):
        env.reset(seed=seed)
        seen: set[str] = set()
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step((1,) * 4)
            done = terminated or truncated
            new = [vid for vid in info["crashed"] if vid not in seen]
            seen.update(new)
            if new and not any(vid.startswith("av_") for vid in new):
                human_only.append(seed)
    env.close()
    assert human_only == []
