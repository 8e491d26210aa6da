"""The fast vehicle classes of :mod:`mixedtraffic.sim.fast_road`: highway-env's, reading the frame.

While :class:`~mixedtraffic.sim.fast_road.FastRoad` acts, a vehicle's own decisions (MOBIL's
``change_lane_policy``, IDM's ``acceleration`` and ``desired_gap``, ``lane_distance_to``) read the
frame's lane projection and frozen headings instead of recomputing them (MOBIL itself runs
compiled, :func:`~mixedtraffic.sim.kernels.mobil`), and ``_is_colliding`` reads the polygon
test FastRoad batched; outside ``act`` each is highway-env's own.
``set_behaviour`` calls its road's ``invalidate_params``, which tells FastRoad to re-read the
IDM/MOBIL
constants.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex
from highway_env.utils import not_zero

from mixedtraffic.sim.frame import _ActState
from mixedtraffic.sim.kernels import mobil
from mixedtraffic.traffic.behaviours import DriverBehaviour, HumanDriver
from mixedtraffic.traffic.scenarios import AutonomousVehicle, MissionDriver

__all__ = ["FastAutonomousVehicle", "FastHumanDriver", "FastMissionDriver"]


class _PrecomputedCollisions:
    """Reads the polygon test of a pair from the frame's batch, when FastRoad computed it."""

    road: Any
    lane: Any

    def lane_distance_to(self, other: Any, lane: Any = None) -> float:
        road = self.road
        if other and getattr(road, "batches_frames", False):  # a FastRoad
            distance = road.frame_lane_distance(self, other, lane or self.lane)
            if distance is not None:
                return distance
        return super().lane_distance_to(other, lane)  # type: ignore[misc]

    def _is_colliding(self, other: Any, dt: float) -> Any:
        results = getattr(self.road, "_collision_results", None)
        if results is not None:
            result = results.get((id(self), id(other)))
            if result is not None:
                return result
        return super()._is_colliding(other, dt)  # type: ignore[misc]


class FastAutonomousVehicle(_PrecomputedCollisions, AutonomousVehicle):
    """:class:`~mixedtraffic.traffic.scenarios.AutonomousVehicle` whose frame loop :class:`FastRoad`
    batches.

    On a FastRoad, a meta-action (``act(action)``) only updates the target lane and speed: its
    steering and acceleration commands are left at 0, since the road's next ``act`` computes every
    vehicle's (highway-env computes them twice, and the first is overwritten before it is used).
    """

    _deferred = False

    def act(self, action: dict | str | None = None) -> None:
        if action is None or not getattr(self.road, "batches_frames", False):  # not on a FastRoad
            super().act(action)
            return
        self._deferred = True
        try:
            super().act(action)
        finally:
            self._deferred = False

    def steering_control(self, target_lane_index: LaneIndex) -> Any:
        return 0.0 if self._deferred else super().steering_control(target_lane_index)

    def speed_control(self, target_speed: float) -> Any:
        return 0.0 if self._deferred else super().speed_control(target_speed)


class _FastIDM(_PrecomputedCollisions):
    """IDMVehicle.acceleration and desired_gap (MOBIL's hot path) from the frame's arrays.

    While :class:`FastRoad` acts, speeds and headings are frozen; these read them, and the
    frame's lane projection, instead of building velocity vectors, with highway-env's float
    operations in highway-env's order (the powers with Python's ``**``, the C library's ``pow``,
    which may differ from numpy's in the last bit). Outside ``act`` they are highway-env's own.
    """

    COMFORT_ACC_MAX: float
    COMFORT_ACC_MIN: float
    DELTA: float
    DISTANCE_WANTED: float
    TIME_WANTED: float
    LANE_CHANGE_DELAY: float
    timer: float
    speed: float
    position: np.ndarray
    lane_index: LaneIndex
    target_lane_index: LaneIndex

    def set_behaviour(self, behaviour: DriverBehaviour) -> None:
        super().set_behaviour(behaviour)  # type: ignore[misc]
        invalidate = getattr(getattr(self, "road", None), "invalidate_params", None)
        if callable(invalidate):  # a FastRoad re-reads the IDM/MOBIL constants at its next frame
            invalidate()

    def change_lane_policy(self) -> None:
        """IDMVehicle.change_lane_policy; the reachability test reads the frame's projection.

        While FastRoad acts, every vehicle is a ControlledVehicle (it batches only those), so the
        abort test's isinstance check always holds.
        """
        road = self.road
        state: _ActState | None = getattr(road, "_act_state", None)
        if state is None:
            super().change_lane_policy()  # type: ignore[misc]
            return
        lane_index, target = self.lane_index, self.target_lane_index
        # a lane change is ongoing: abort it if another vehicle changes into it
        if lane_index != target:
            if lane_index[:2] == target[:2]:
                for v in road.vehicles:
                    if v is not self and v.lane_index != target and v.target_lane_index == target:
                        d = self.lane_distance_to(v)
                        d_star = self.desired_gap(self, v)
                        if 0 < d < d_star:
                            self.target_lane_index = lane_index
                            break
            return
        if not self.timer > self.LANE_CHANGE_DELAY:  # utils.do_every: DELAY < timer
            return
        self.timer = 0
        network = road.network
        column = state.columns[id(self)]
        for side in network.side_lanes(lane_index):
            lane_id = state.lane_of_index.get(side)
            if lane_id is None:
                reachable = network.get_lane(side).is_reachable_from(self.position)
            else:  # AbstractLane.is_reachable_from
                lane = state.frame_lanes[lane_id]
                s, r = float(state.frame.s[lane_id, column]), float(state.frame.r[lane_id, column])
                reachable = not lane.forbidden and (
                    abs(r) <= 2 * lane.width_at(s) and 0 <= s < lane.length + lane.VEHICLE_LENGTH
                )
            if not reachable:
                continue
            if abs(self.speed) < 1:  # only change lane when moving
                continue
            if self._mobil(state, column, side, lane_id):
                self.target_lane_index = side

    def _mobil(self, state: _ActState, column: int, side: LaneIndex, lane_id: int | None) -> bool:
        """HumanDriver.mobil: the restricted lanes and the route's direction here, then MOBIL
        compiled.

        Any other ``mobil`` (a subclass's), or a lane outside the frame, is the vehicle's own.
        """
        if lane_id is None or getattr(type(self), "mobil", None) is not HumanDriver.mobil:
            return bool(self.mobil(side))  # type: ignore[attr-defined]
        restricted = getattr(self.road, "restricted_lanes", ())
        if side in restricted and side not in self.mission_lanes:  # type: ignore[attr-defined]
            return False
        route: Any = self.route  # type: ignore[attr-defined]
        on_route = bool(route) and route[0][2] is not None
        if on_route:  # the wrong direction for the route
            target = self.target_lane_index[2]
            if np.sign(side[2] - target) != np.sign(route[0][2] - target):
                return False
        return bool(mobil(*state.kernel, column, lane_id, on_route))

    def acceleration(
        self, ego_vehicle: Any = None, front_vehicle: Any = None, rear_vehicle: Any = None
    ) -> Any:
        state: _ActState | None = getattr(self.road, "_act_state", None)
        e = None if state is None or ego_vehicle is None else state.columns.get(id(ego_vehicle))
        # objects are not Vehicles: highway-env's 0
        if state is None or e is None or e >= state.vehicles:
            return super().acceleration(ego_vehicle, front_vehicle, rear_vehicle)  # type: ignore[misc]
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        lane = ego_vehicle.lane
        if lane and lane.speed_limit is not None:
            ego_target_speed = min(max(ego_target_speed, 0), lane.speed_limit)  # np.clip
        speed = ego_vehicle.speed
        acceleration = self.COMFORT_ACC_MAX * (
            1 - (max(speed, 0) / abs(not_zero(ego_target_speed))) ** self.DELTA
        )
        if front_vehicle:
            f, lane_id = state.columns.get(id(front_vehicle)), state.lane_ids.get(id(lane))
            if f is None or lane_id is None:
                d = ego_vehicle.lane_distance_to(front_vehicle)
                gap = self.desired_gap(ego_vehicle, front_vehicle)
            else:  # lane_distance_to and desired_gap, from the frame
                s = state.frame.s
                d = float(s[lane_id, f]) - float(s[lane_id, e])
                gap = self._gap(state, e, f, speed, front_vehicle.speed)
            ratio = gap / not_zero(d)
            acceleration -= self.COMFORT_ACC_MAX * (ratio * ratio)
        return acceleration

    def desired_gap(
        self, ego_vehicle: Any, front_vehicle: Any = None, projected: bool = True
    ) -> Any:
        state: _ActState | None = getattr(self.road, "_act_state", None)
        if state is None or not projected or front_vehicle is None:
            return super().desired_gap(ego_vehicle, front_vehicle, projected)  # type: ignore[misc]
        e, f = state.columns.get(id(ego_vehicle)), state.columns.get(id(front_vehicle))
        if e is None or f is None:
            return super().desired_gap(ego_vehicle, front_vehicle, projected)  # type: ignore[misc]
        return self._gap(state, e, f, ego_vehicle.speed, front_vehicle.speed)

    def _gap(self, state: _ActState, e: int, f: int, speed: float, front_speed: float) -> float:
        """IDMVehicle.desired_gap (projected) of column e behind column f [m]."""
        cos, sin = state.cos, state.sin
        ce, se = cos[e], sin[e]
        # np.dot
        dv = (speed * ce - front_speed * cos[f]) * ce + (speed * se - front_speed * sin[f]) * se
        ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
        return self.DISTANCE_WANTED + speed * self.TIME_WANTED + speed * dv / (2 * math.sqrt(ab))


class FastHumanDriver(_FastIDM, HumanDriver):
    """:class:`~mixedtraffic.traffic.behaviours.HumanDriver` whose IDM :class:`FastRoad` batches."""


class FastMissionDriver(_FastIDM, MissionDriver):
    """:class:`~mixedtraffic.traffic.scenarios.MissionDriver` whose IDM :class:`FastRoad`
    batches."""

    def change_lane_policy(self) -> None:
        """MissionDriver.change_lane_policy: its waiting policy first, then the batched one."""
        if not self.waiting_policy():
            _FastIDM.change_lane_policy(self)


_BATCHED = {FastAutonomousVehicle: False, FastHumanDriver: True, FastMissionDriver: True}
"""The vehicle classes FastRoad batches, and whether each drives with IDM/MOBIL."""
