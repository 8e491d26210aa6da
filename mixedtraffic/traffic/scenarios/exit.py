"""Exit scenario f_e, paper §2: a highway with an off-ramp on the right.

Road (x along the highway, lanes 0..n-1 from the left, 4 m wide)::

    0 ─────────────── 1 ═══ exit lane (slot n) ═══ 2 ──────────────── 3
                                                    ╲ off-ramp ("2" → "exit")

- highway 0→1 [0, 500] m, 1→2 [500, 600] m (plus the exit lane, slot n), 2→3 [600, 1200] m;
- the off-ramp is a quarter circle of radius 150 m leaving from the end of the exit lane.

100 m is the default ``exit_length``; other lengths keep node 1 at 500 m and move node 2 (and the
off-ramp) to ``500 + exit_length``. The paper authors' public set-up uses 35 m.

The mission HV takes the leftmost-lane slot nearest to x = 300 + U(-10, 10) m (or, with no HV
planned there, the HV slot nearest to it).
Its route names the rightmost highway lane, then the exit lane, so each lane change toward the
exit is made as soon as MOBIL's safety test allows. The other HVs change lanes with MOBIL but
never into the exit lane; the AVs cannot enter it either.

With ``spawn="avs_ahead"`` the mission HV starts in the leftmost lane at x = 300 + U(-10, 10) m and
``initial_speed``, alongside the AV block (centred on it) in the rightmost lane, with every other
HV behind the AVs: the AVs beside it must let it cross.

Mission: *accomplished* once the mission HV is on the exit lane or the off-ramp; *failed* if it
crashes, if it reaches the end of the exit section in another lane (it then drives on along the
highway), or if the episode ends first.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, LineType, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork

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

__all__ = ["ExitScenario"]

LANE_WIDTH = StraightLane.DEFAULT_WIDTH  # [m]


class ExitScenario(HighwayScenario):
    """Highway with an off-ramp; the mission HV must reach it from the leftmost lane.

    :param lanes_count: number of highway lanes
    :param speed_limit: speed limit of every lane [m/s]
    :param classes: the road and vehicle classes to build with
    :param exit_length: length of the exit lane [m]; None: :attr:`DEFAULT_EXIT_LENGTH`
    """

    name = "exit"
    EXIT_START = 500.0  # [m] node 1: the exit lane begins
    DEFAULT_EXIT_LENGTH = 100.0  # [m] length of the exit lane 1→2
    ROAD_LENGTH = 1200.0  # [m] node 3
    RAMP_RADIUS = 150.0  # [m] radius of the off-ramp

    def __init__(self, *args: Any, exit_length: float | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.exit_length = float(
            exit_length if exit_length is not None else self.DEFAULT_EXIT_LENGTH
        )
        self.exit_start = self.EXIT_START  # [m] node 1
        self.exit_end = self.exit_start + self.exit_length  # [m] node 2, where the off-ramp leaves

    @property
    def exit_lane(self) -> LaneIndex:
        return ("1", "2", self.lanes_count)

    def make_road(self, env: ScenarioHost) -> Road:
        n, limit = self.lanes_count, self.speed_limit
        x1, x2 = self.exit_start, self.exit_end
        solid, striped, none = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
        net = RoadNetwork()
        for _from, _to, x0, x_end, count in (
            ("0", "1", 0.0, x1, n),
            ("1", "2", x1, x2, n + 1),
            ("2", "3", x2, self.ROAD_LENGTH, n),
        ):
            for k in range(count):
                y = k * LANE_WIDTH
                lines = (solid if k == 0 else striped, solid if k == count - 1 else none)
                net.add_lane(
                    _from,
                    _to,
                    StraightLane([x0, y], [x_end, y], line_types=lines, speed_limit=limit),
                )
        start = np.array([x2, n * LANE_WIDTH])
        net.add_lane(
            "2",
            "exit",
            CircularLane(
                center=start + np.array([0.0, self.RAMP_RADIUS]),
                radius=self.RAMP_RADIUS,
                start_phase=3 * np.pi / 2,
                end_phase=2 * np.pi,
                line_types=(solid, solid),
                speed_limit=limit,
            ),
        )
        road = self.make_road_of(env, net)
        road.restricted_lanes = {self.exit_lane}
        return road

    def _highway_lane(self, lane_id: int, x: float) -> LaneIndex:
        if x < self.exit_start:
            return ("0", "1", lane_id)
        if x < self.exit_end:
            return ("1", "2", lane_id)
        return ("2", "3", lane_id)

    def make_vehicles(
        self, env: ScenarioHost, behaviours: list[DriverBehaviour]
    ) -> tuple[list[AutonomousVehicle], list[HumanDriver], MissionDriver]:
        road, n = env.road, self.lanes_count
        if env.config["spawn"] == "avs_ahead":  # the mission HV drives alongside the AV block
            x_mission, plan = self.plan(env, behaviours[:-1])
            mission_behaviour = self.mission_behaviour or behaviours[-1]
            speed = float(env.config["initial_speed"])
        else:
            x_mission, plan = self.plan(env, behaviours)
            # the mission HV takes the leftmost-lane HV slot nearest to the platoons' centre
            humans_slots = np.flatnonzero(~plan.is_av)
            left = humans_slots[plan.lane[humans_slots] == 0]
            candidates = left if left.size else humans_slots
            slot = int(candidates[np.argmin(np.abs(plan.x[candidates] - x_mission))])
            slot_behaviour = self.mission_behaviour or plan.behaviour[slot]
            assert slot_behaviour is not None
            mission_behaviour = slot_behaviour
            x_mission, speed = float(plan.x[slot]), float(plan.speed[slot])
            plan = plan.without(slot)
        avs, humans = place_traffic(env, road, plan, self._highway_lane, self.classes)
        lane = road.network.get_lane(("0", "1", 0))
        mission = self.classes.mission(
            road,
            lane.position(x_mission, 0.0),
            0.0,
            speed,
            behaviour=mission_behaviour,
            route=[("0", "1", n - 1), ("1", "2", n), ("2", "exit", 0)],
        )
        mission.missed_route = [("1", "2", None), ("2", "3", None)]
        mission.failed_lanes = {("1", "2", k) for k in range(n)}
        mission.mission_lanes = {self.exit_lane}
        mission.color = MISSION_COLOUR
        road.vehicles.append(mission)
        return avs, humans, mission

    def lane_slot(self, lane_index: LaneIndex) -> int:
        if lane_index[:2] == ("2", "exit"):
            return self.lanes_count
        return int(lane_index[2])

    def mission_status(self, mission: MissionDriver) -> MissionStatus:
        if mission.crashed:
            return "failed"
        if mission.lane_index == self.exit_lane or mission.lane_index[:2] == ("2", "exit"):
            return "accomplished"
        if mission.lane_index[:2] == ("2", "3"):
            return "failed"
        return "pending"
