"""Merge scenario f_m, paper §2: a highway with an on-ramp on the right.

Road (x along the highway, lanes 0..n-1 from the left, 4 m wide)::

    a ──────────────── b ═══ merge lane (slot n) ═══ c ──────────────── d
                      /                               ▮ obstacle (ramp end)
    j ───── ramp ── k

- highway a→b [0, 480] m, b→c [480, 630] m (plus the merge lane, slot n), c→d [630, 1200] m;
- ramp j→k [200, 400] m, converging sine k→b [400, 480] m, then the 150 m merge lane;
- the ramp and the merge lane are limited to 25 m/s, the highway to ``speed_limit``.

Those are the default ``ramp_lengths`` (200, 80, 150) m: straight ramp, converging section,
merge lane. Other lengths keep node b at 480 m and move the ramp's start to
``480 - converging - ramp`` and the merge lane's end (the obstacle) to ``480 + merge lane``; the
paper authors' public set-up uses (100, 120, 110) m.

The mission HV starts on the ramp, half-way along its straight part (x = 300 m by default)
+ U(-10, 10) m, at 20 + U(-1, 1) m/s. Its route names the rightmost highway lane, so it merges as
soon as MOBIL's safety test allows.

With ``spawn="avs_ahead"`` the AV block is placed so that the last AV would reach node b
together with the mission HV if everyone kept going: the mission HV needs about
``(b - x_m) / ((v_m + v_ramp) / 2)`` seconds to reach b (it accelerates from v_m toward the
ramp's limit v_ramp), in which the highway traffic covers ``initial_speed`` times as many metres.
Left alone, the mission HV then meets the last AV and the HV platoon right behind it; one AV that
drops back (holding back the HVs behind it) opens the gap it needs.

Mission: *accomplished* once its current lane is a highway lane; *failed* if it crashes, if it
halts on the merge lane (speed < 1 m/s: the AVs did not let it in while it drove), or if the
episode ends first. The forcing driver (``mission_lane_end="force"``) is stuck then (highway-env's
MOBIL never changes lane that slowly); the default waiting driver still merges from standstill
once a gap its MOBIL safety test accepts comes (:class:`MissionDriver`), but the mission stays
failed: a car that had to stop and wait was not let in.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.lane import LineType, SineLane, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork
from highway_env.vehicle.objects import Obstacle

from mixedtraffic.traffic.behaviours import DriverBehaviour, HumanDriver
from mixedtraffic.traffic.scenarios.base import (
    MISSION_COLOUR,
    AutonomousVehicle,
    HighwayScenario,
    MissionDriver,
    MissionStatus,
    ScenarioHost,
    place_traffic,
)

__all__ = ["MergeScenario"]

LANE_WIDTH = StraightLane.DEFAULT_WIDTH  # [m]


class MergeScenario(HighwayScenario):
    """Highway with an on-ramp; the mission HV must merge before the merge lane ends.

    :param lanes_count: number of highway lanes (1 allowed)
    :param speed_limit: speed limit of every lane [m/s]
    :param classes: the road and vehicle classes to build with
    :param ramp_lengths: straight ramp, converging section and merge lane [m]; None:
        :attr:`DEFAULT_RAMP_LENGTHS`
    """

    name = "merge"
    MERGE_START = 480.0  # [m] node b: the merge lane begins
    # [m] straight ramp j→k, converging k→b, merge lane b→c
    DEFAULT_RAMP_LENGTHS = (200.0, 80.0, 150.0)
    RAMP_SPEED_LIMIT = 25.0  # [m/s] ramp and merge lane (capped by speed_limit)
    ROAD_LENGTH = 1200.0  # [m] node d
    MISSION_SPEED = 20.0  # [m/s] mean initial speed of the mission HV
    AMPLITUDE = 3.25  # [m] half the lateral offset of the converging section

    def __init__(
        self,
        *args: Any,
        ramp_lengths: tuple[float, float, float] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        ramp, converging, merge = (
            ramp_lengths if ramp_lengths is not None else self.DEFAULT_RAMP_LENGTHS
        )
        self.ramp_length = float(ramp)  # [m] straight ramp j→k
        self.converging_length = float(converging)  # [m] sine section k→b
        self.merge_length = float(merge)  # [m] merge lane b→c
        self.merge_start = self.MERGE_START  # [m] node b
        self.merge_end = self.merge_start + self.merge_length  # [m] node c, the obstacle
        self.ramp_start = self.merge_start - self.converging_length - self.ramp_length  # [m] node j
        self.mission_start = self.ramp_start + self.ramp_length / 2  # [m] 300 m by default

    @property
    def merge_lane(self) -> LaneIndex:
        return ("b", "c", self.lanes_count)

    def make_road(self, env: ScenarioHost) -> Road:
        n, limit = self.lanes_count, self.speed_limit
        b, c = self.merge_start, self.merge_end
        solid, striped, none = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
        ramp_limit = min(self.RAMP_SPEED_LIMIT, limit)
        net = RoadNetwork()
        for k in range(n):
            y = k * LANE_WIDTH
            left = solid if k == 0 else striped
            right = solid if k == n - 1 else none
            for _from, _to, x0, x1, right_line in (
                ("a", "b", 0.0, b, right),
                ("b", "c", b, c, none if k == n - 1 else right),
                ("c", "d", c, self.ROAD_LENGTH, right),
            ):
                lane = StraightLane(
                    [x0, y], [x1, y], line_types=(left, right_line), speed_limit=limit
                )
                net.add_lane(_from, _to, lane)
        y_merge = n * LANE_WIDTH
        y_ramp = y_merge + 2 * self.AMPLITUDE
        k_x = b - self.converging_length
        ramp = StraightLane(
            [self.ramp_start, y_ramp],
            [k_x, y_ramp],
            line_types=(solid, solid),
            speed_limit=ramp_limit,
        )
        converging = SineLane(
            ramp.position(k_x - self.ramp_start, -self.AMPLITUDE),
            ramp.position(b - self.ramp_start, -self.AMPLITUDE),
            self.AMPLITUDE,
            2 * np.pi / (2 * self.converging_length),
            np.pi / 2,
            line_types=(solid, solid),
            speed_limit=ramp_limit,
        )
        merge_lane = StraightLane(
            [b, y_merge], [c, y_merge], line_types=(striped, solid), speed_limit=ramp_limit
        )
        net.add_lane("j", "k", ramp)
        net.add_lane("k", "b", converging)
        net.add_lane("b", "c", merge_lane)
        road = self.make_road_of(env, net)
        road.objects.append(Obstacle(road, merge_lane.position(self.merge_length, 0)))
        road.restricted_lanes = {self.merge_lane}
        return road

    def _highway_lane(self, lane_id: int, x: float) -> LaneIndex:
        if x < self.merge_start:
            return ("a", "b", lane_id)
        if x < self.merge_end:
            return ("b", "c", lane_id)
        return ("c", "d", lane_id)

    def platoon_humans(self, humans_count: int) -> int:
        """The platoons place every HV but the mission HV, which starts on the ramp."""
        return humans_count - 1

    def make_vehicles(
        self, env: ScenarioHost, behaviours: list[DriverBehaviour]
    ) -> tuple[list[AutonomousVehicle], list[HumanDriver], MissionDriver]:
        road, rng, n = env.road, env.np_random, self.lanes_count
        if env.config["spawn"] == "avs_ahead":  # the AV block is placed from the mission's speed
            x_mission = self.mission_start_x(env)
            mission_speed = self.MISSION_SPEED + rng.uniform(-1.0, 1.0)
            x_mission, plan = self.plan(env, behaviours[:-1], x_mission, mission_speed)
        else:  # today's draw order: position, platoons, then speed
            x_mission, plan = self.plan(env, behaviours[:-1])
            mission_speed = self.MISSION_SPEED + rng.uniform(-1.0, 1.0)
        avs, humans = place_traffic(env, road, plan, self._highway_lane, self.classes)
        ramp = road.network.get_lane(("j", "k", 0))
        mission = self.classes.mission(
            road,
            ramp.position(x_mission - self.ramp_start, 0.0),
            ramp.heading_at(0.0),
            mission_speed,
            behaviour=self.mission_behaviour or behaviours[-1],
            route=[("j", "k", 0), ("k", "b", 0), ("b", "c", n - 1), ("c", "d", n - 1)],
        )
        mission.color = MISSION_COLOUR
        road.vehicles.append(mission)
        return avs, humans, mission

    def mission_speed_range(self, config: dict[str, Any]) -> tuple[float, ...]:
        """The mission HV starts on the ramp at ``MISSION_SPEED + U(-1, 1)`` [m/s]."""
        return (self.MISSION_SPEED - 1.0, self.MISSION_SPEED + 1.0)

    def avs_ahead_front(self, env: ScenarioHost, x_mission: float, mission_speed: float) -> float:
        """Leading AV's abscissa [m]: the last AV reaches node b with the mission HV (docstring)."""
        ramp_limit = min(self.RAMP_SPEED_LIMIT, self.speed_limit)
        time_to_b = (self.merge_start - x_mission) / (
            (mission_speed + max(ramp_limit, mission_speed)) / 2
        )
        last_av = self.merge_start - env.config["initial_speed"] * time_to_b
        return float(last_av + (env.config["controlled_vehicles"] - 1) * env.config["av_spacing"])

    def lane_slot(self, lane_index: LaneIndex) -> int:
        if lane_index[:2] in (("j", "k"), ("k", "b")):
            return self.lanes_count
        return int(lane_index[2])

    def mission_status(self, mission: MissionDriver) -> MissionStatus:
        if mission.crashed:
            return "failed"
        if mission.lane_index[:2] == ("c", "d") or (
            mission.lane_index[:2] == ("b", "c") and mission.lane_index[2] < self.lanes_count
        ):
            return "accomplished"
        if mission.lane_index == self.merge_lane and mission.speed < 1.0:
            # halted: not let in (a forcing driver is stuck; a waiting one waits on)
            return "failed"
        return "pending"
