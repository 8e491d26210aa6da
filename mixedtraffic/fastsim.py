"""Exact speed-ups of highway-env's simulation frame loop, behind the env's ``fast`` switch.

One simulation frame of highway-env 1.12.1 is ``Road.act()`` (every vehicle decides: IDM and
MOBIL for the HVs, the lane and speed controllers for the AVs) then ``Road.step(dt)`` (every
vehicle integrates its bicycle model, looks up its closest lane, then all pairs are tested for
collisions). This module's :class:`FastRoad` accelerates exactly those hot paths:

- **lane projections** (:mod:`~mixedtraffic.fastsim_lanes`): every vehicle and object on every
  lane, once per frame, in one array operation; steering, the end-of-lane test, IDM gaps, the
  neighbour index and the closest lane all read it (the step computes it, the next ``act``
  reuses it);
- **neighbour index** (:mod:`~mixedtraffic.fastsim_frame`): one index per lane sorted by
  longitudinal coordinate; front and rear neighbours are a binary search, not a scan;
- **IDM, steering** (:mod:`~mixedtraffic.fastsim_controllers`) **and kinematics**: over all
  vehicles, written back to the vehicle objects (:mod:`~mixedtraffic.fastsim_vehicles`);
- **collisions** (:mod:`~mixedtraffic.fastsim_collisions`): only the pairs a sort-and-sweep
  pre-filter keeps get the exact polygon test (``handle_collisions``), in the original order.

What stays per vehicle, in Python, with highway-env's own methods: the rare decisions
(MOBIL every ``LANE_CHANGE_DELAY`` seconds, aborting a lane change, switching to the next lane
at a lane's end), the AVs' meta-actions, and the polygon tests.

Exactness: every float operation is highway-env's, in the same order, applied elementwise to
arrays (numpy's ufuncs give an array the same result as a scalar), so trajectories are identical,
not merely close. ``tests/test_fastsim.py`` checks it. A frame falls back to highway-env's own
``Road.act``/``Road.step`` whenever it holds something this module does not reproduce: a vehicle
class other than the three of :mod:`~mixedtraffic.fastsim_vehicles`, a lane type other than
straight, sine and circular lanes, ``record_history`` or ``neighbour_vehicles_connected_lanes``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.objects import Landmark

from mixedtraffic import fastsim_vehicles
from mixedtraffic.fastsim_collisions import (
    PairTable,
    candidate_pairs,
    pair_table,
    polygons_intersecting,
)
from mixedtraffic.fastsim_controllers import idm_acceleration, steering_control, vehicle_params
from mixedtraffic.fastsim_frame import _ActState, _Frame
from mixedtraffic.fastsim_lanes import LaneTable
from mixedtraffic.fastsim_vehicles import (
    _BATCHED,
    FastAutonomousVehicle,
    FastHumanDriver,
    FastMissionDriver,
)
from mixedtraffic.road import MixedRoad
from mixedtraffic.scenarios import SimulationClasses

__all__ = [
    "FAST_CLASSES",
    "FastAutonomousVehicle",
    "FastHumanDriver",
    "FastMissionDriver",
    "FastRoad",
    "LaneTable",
    "reachable_side_lanes",
]


class FastRoad(MixedRoad):
    """:class:`~mixedtraffic.road.MixedRoad` with the frame loop batched over arrays (see the module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._table: LaneTable | None = None
        self._frame: _Frame | None = None
        self._acting = False
        self._pending: tuple[Any, ...] | None = None
        self._params_key: tuple[Any, ...] | None = None
        self._params: dict[str, Any] = {}
        self._index: dict[int, int] = {}
        self._collision_results: dict[tuple[int, int], Any] | None = None
        self._act_state: _ActState | None = None
        self._everyone: list[Any] = []
        self._pairs_key: tuple[Any, list[Any]] | None = None
        self._pairs: tuple[np.ndarray, PairTable | None, tuple[list[float], list[float]]] = (
            np.zeros((3, 0)),
            None,
            ([], []),
        )
        self._headings: tuple[list[Any], list[Any], np.ndarray, list[float], list[float]] | None = None
        self._cos_sin_lists: tuple[list[float], list[float]] = ([], [])
        self._everyone_key: tuple[list[Any], list[Any]] | None = None
        self._members_key: tuple[int, list[Any]] | None = None
        self._moved: tuple[np.ndarray, list[np.ndarray]] | None = None
        self._members_mask: np.ndarray | None = None
        self._lines_ids: tuple[Any, list[np.ndarray]] | None = None

    # ------------------------------------------------------------------ set-up

    def lane_table(self) -> LaneTable:
        """The network's :class:`LaneTable` (rebuilt if lanes were added)."""
        total = sum(len(lanes) for to_dict in self.network.graph.values() for lanes in to_dict.values())
        if self._table is None or self._table.lane_count != total:
            self._table = LaneTable(self.network)
            self._frame = None
        return self._table

    def _batchable(self) -> bool:
        if self.record_history or self.neighbour_vehicles_connected_lanes:
            return False
        key = self._params_key
        checked = key is not None and key[0] == fastsim_vehicles._params_version and key[1] == self.vehicles
        if not checked and not all(type(v) in _BATCHED for v in self.vehicles):
            return False
        return self.lane_table().supported

    def _vehicle_params(self) -> dict[str, Any]:
        key = self._params_key  # the vehicles themselves (not ids, which can be reused)
        if key is not None and key[0] == fastsim_vehicles._params_version and key[1] == self.vehicles:
            return self._params
        vehicles = self.vehicles
        is_idm = np.array([_BATCHED[type(v)] for v in vehicles], dtype=bool)
        self._params = params = vehicle_params(vehicles, is_idm)
        self._params_key = (fastsim_vehicles._params_version, list(vehicles))
        return params

    def _frame_at(self, table: LaneTable, points: np.ndarray, moved: bool = False) -> _Frame:
        frame = self._frame
        if moved or frame is None or frame.points.shape != points.shape or not np.array_equal(frame.points, points):
            frame = self._frame = _Frame(table, points, self._members(), self._line_ids(table))
        return frame

    def _line_ids(self, table: LaneTable) -> list[np.ndarray]:
        """The lane ids of each lane line of :meth:`MixedRoad.lines` (none: highway-env's search)."""
        lines = self.lines()
        key = (table, self.neighbour_search, self.neighbour_vehicles_connected_lanes, self._lines_key)
        if self._lines_ids is None or self._lines_ids[0] != key:
            groups = {tuple(table.id_of[index] for index in members) for members in lines.values()}
            self._lines_ids = (key, [np.array(group, dtype=int) for group in sorted(groups)])
        return self._lines_ids[1]

    def _members(self) -> np.ndarray | None:
        """Which columns the lane index holds (None: all): the vehicles, and the objects but landmarks."""
        n, objects = len(self.vehicles), self.objects
        key = self._members_key
        if key is None or key[0] != n or key[1] != objects:
            landmarks = [isinstance(o, Landmark) for o in objects]
            members = np.array([True] * n + [not landmark for landmark in landmarks]) if any(landmarks) else None
            self._members_key, self._members_mask = (n, list(objects)), members
        return self._members_mask

    def _same_headings(self, headings: list[Any], object_headings: list[Any]) -> bool:
        """Whether the vehicles still hold ``headings`` (the very objects) and the objects theirs."""
        vehicles, objects = self.vehicles, self.objects
        if len(vehicles) != len(headings) or len(objects) != len(object_headings):
            return False
        for v, h in zip(vehicles, headings, strict=True):
            if v.heading is not h:
                return False
        return all(o.heading is h for o, h in zip(objects, object_headings, strict=True))

    def _points(self) -> np.ndarray:
        """The positions [m] of the vehicles then the objects, (m, 2)."""
        vehicles, objects = self.vehicles, self.objects
        moved = self._moved
        if moved is not None:  # the vehicles still hold the rows of the last step's array: it is theirs
            points, rows = moved
            if len(rows) == len(vehicles) and points.shape[0] == len(vehicles) + len(objects):
                for v, row in zip(vehicles, rows, strict=True):
                    if v.position is not row:
                        break
                else:
                    for k, o in enumerate(objects, start=len(vehicles)):
                        points[k] = o.position
                    return points
        return np.array([o.position for o in [*vehicles, *objects]], dtype=float).reshape(-1, 2)

    # ------------------------------------------------------------------ act

    def act(self) -> None:
        """Every vehicle decides, as ``Road.act``, on one frozen projection of all positions."""
        self._pending = None
        if not self._batchable():
            super().act()
            return
        table, params = self._table, self._vehicle_params()
        assert table is not None  # _batchable built it
        vehicles, objects = self.vehicles, self.objects
        id_of = table.id_of
        try:
            target_list = [id_of[v.target_lane_index] for v in vehicles]
        except KeyError:
            super().act()
            return
        frame = self._frame_at(table, self._points())
        s_lists, end = frame.s_lists(), table.end_list
        after_end = [s_lists[t][k] > end[t] for k, t in enumerate(target_list)]
        key = self._everyone_key
        if key is None or key[0] != vehicles or key[1] != objects:
            self._everyone = [*vehicles, *objects]
            self._index = {id(v): k for k, v in enumerate(self._everyone)}
            self._everyone_key = (list(vehicles), list(objects))
        speed_list = [float(v.speed) for v in vehicles]
        crashed_list = [v.crashed for v in vehicles]
        handoff = self._headings
        if handoff is not None and self._same_headings(handoff[0], handoff[1]):
            everyone_heading, cos, sin = handoff[2:]
        else:
            headings = [v.heading for v in vehicles]
            if objects:
                headings += [float(o.heading) for o in objects]
            everyone_heading = np.array(headings, dtype=float)
            cos, sin = np.cos(everyone_heading).tolist(), np.sin(everyone_heading).tolist()
        heading = everyone_heading[: len(vehicles)]
        self._cos_sin_lists = cos, sin
        self._act_state = _ActState(
            self._index, len(vehicles), cos, sin, s_lists, table.id_of_lane, id_of, table.lanes, frame
        )
        self._acting = True
        decided = []
        try:  # the rare decisions, in vehicle order, with highway-env's own methods
            for k, (vehicle, is_idm) in enumerate(zip(vehicles, params["is_idm_list"], strict=True)):
                if is_idm:
                    if crashed_list[k]:
                        continue
                    if after_end[k]:
                        vehicle.follow_road()
                        decided.append(k)
                    if vehicle.enable_lane_change and (
                        vehicle.lane_index != vehicle.target_lane_index
                        or vehicle.timer > vehicle.LANE_CHANGE_DELAY
                    ):
                        vehicle.change_lane_policy()
                        decided.append(k)
                elif after_end[k]:
                    vehicle.follow_road()
                    decided.append(k)
        finally:
            self._acting = False
            self._act_state = None
        try:
            for k in decided:  # only a vehicle's own decisions change its target lane
                target_list[k] = id_of[vehicles[k].target_lane_index]
            current = [id_of[v.lane_index] for v in vehicles]
            id_of_lane = table.id_of_lane
            own_lane = [id_of_lane[id(v.lane)] for v in vehicles]
        except KeyError as error:  # next_lane always resolves a lane id, so this is a bug
            raise RuntimeError(f"lane {error} is not in the road network") from None
        target_speed = [float(getattr(v, "target_speed", 0)) for v in vehicles]
        speed = np.array(speed_list)
        steering = steering_control(table, frame, params, target_list, speed_list, heading)
        acceleration = params["kp_a"] * (np.array(target_speed) - speed)
        drivers = [k for k in params["idm_list"] if not crashed_list[k]]
        if drivers:
            acceleration[drivers] = idm_acceleration(
                table,
                frame,
                params,
                drivers,
                current,
                target_list,
                own_lane,
                speed_list,
                target_speed,
                self._cos_sin_lists,
                self.objects,
            )
        crashed = np.array(crashed_list, dtype=bool)
        high, low = params["max_speed_list"], params["min_speed_list"]
        out_of_range = any(v > h or v < lo for v, h, lo in zip(speed_list, high, low, strict=True))
        flags = (any(crashed_list), out_of_range)
        self._pending = (
            list(vehicles), steering, acceleration, frame.points[: len(vehicles)], speed, heading, crashed, flags
        )

    def frame_lane_distance(self, vehicle: Any, other: Any, lane: Any) -> float | None:
        """``vehicle.lane_distance_to(other, lane)`` [m] from the frame's projection (during ``act``)."""
        frame, table = self._frame, self._table
        if not self._acting or frame is None or table is None:
            return None
        lane_id = table.id_of_lane.get(id(lane))
        ego, target = self._index.get(id(vehicle)), self._index.get(id(other))
        if lane_id is None or ego is None or target is None:
            return None
        row = frame.s_lists()[lane_id]
        return row[target] - row[ego]

    def neighbour_vehicles(
        self, vehicle: Any, lane_index: LaneIndex | None = None
    ) -> tuple[Any | None, Any | None]:
        """Road.neighbour_vehicles from the frame's sorted lane index (during ``act``)."""
        frame = self._frame
        if not self._acting or frame is None or self._table is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self._table.id_of.get(lane_index)
        ego = self._index.get(id(vehicle), -1)
        if lane is None or ego < 0:
            return super().neighbour_vehicles(vehicle, lane_index)
        front, rear = frame.neighbours(lane, frame.s_lists()[lane][ego], ego)
        everyone = self._everyone
        return (everyone[front] if front >= 0 else None), (everyone[rear] if rear >= 0 else None)

    # ------------------------------------------------------------------ step

    def step(self, dt: float) -> None:
        """Every vehicle moves, as ``Road.step``: kinematics, closest lane, collisions."""
        pending, self._pending = self._pending, None
        vehicles = self.vehicles
        n = len(vehicles)
        if pending is not None and pending[0] == vehicles:  # right after our act: its arrays hold
            _, steering, acceleration, position, speed, heading, crashed, (any_crashed, out_of_range) = pending
            params, table = self._params, self._table
            assert table is not None
        else:
            if not self._batchable():
                super().step(dt)
                return
            params, table = self._vehicle_params(), self.lane_table()
            steering = np.array([float(v.action["steering"]) for v in vehicles])
            acceleration = np.array([float(v.action["acceleration"]) for v in vehicles])
            speed = np.array([float(v.speed) for v in vehicles])
            heading = np.array([v.heading for v in vehicles], dtype=float)
            position = np.array([v.position for v in vehicles], dtype=float).reshape(n, 2)
            crashed = np.array([v.crashed for v in vehicles], dtype=bool)
            any_crashed = bool(crashed.any())
            out_of_range = bool((speed > params["max_speed"]).any() or (speed < params["min_speed"]).any())
        # Vehicle.clip_actions
        if any_crashed:
            steering = np.where(crashed, 0.0, steering)
            acceleration = np.where(crashed, -1.0 * speed, acceleration)
        if out_of_range:
            over, under = speed > params["max_speed"], speed < params["min_speed"]
            cap = 1.0 * (params["max_speed"] - speed)
            acceleration = np.where(over & (cap < acceleration), cap, acceleration)
            floor = 1.0 * (params["min_speed"] - speed)
            acceleration = np.where(~over & under & (floor > acceleration), floor, acceleration)
        # Vehicle.step: bicycle model
        beta = np.arctan(1 / 2 * np.tan(steering))
        angle = heading + beta
        objects = self.objects
        points = np.empty((n + len(objects), 2))
        points[:n, 0] = position[:, 0] + speed * np.cos(angle) * dt
        points[:n, 1] = position[:, 1] + speed * np.sin(angle) * dt
        hit = [k for k, v in enumerate(vehicles) if v.impact is not None]
        for k in hit:
            points[k] = points[k] + vehicles[k].impact
        for k, o in enumerate(objects, start=n):
            points[k] = o.position
        new_heading = heading + speed * np.sin(beta) / params["half_length"] * dt
        new_speed = (speed + acceleration * dt).tolist()
        steering_list, acceleration_list = steering.tolist(), acceleration.tolist()
        for k in hit:
            vehicles[k].crashed, vehicles[k].impact = True, None
        # on_state_update: closest lane, from the projection the next act reuses
        frame = self._frame_at(table, points, moved=True)
        wave = None if frame.wave is None else frame.wave[:, :n]
        lanes = table.closest(frame.s[:, :n], frame.r[:, :n], new_heading, wave).tolist()
        indices, lane_objects = table.indices, table.lanes
        headings = list(new_heading)  # np.float64, as Vehicle.step leaves them
        positions = list(points[:n])
        self._moved = points, positions
        rows = zip(vehicles, params["is_idm_list"], positions, headings, new_speed, lanes, strict=True)
        for k, (vehicle, is_idm, vehicle_position, vehicle_heading, vehicle_speed, lane) in enumerate(rows):
            if is_idm:
                vehicle.timer += dt
            vehicle.position = vehicle_position  # a row of this step's own array (the frame holds a copy)
            vehicle.heading = vehicle_heading
            vehicle.speed = vehicle_speed
            vehicle.action = {"steering": steering_list[k], "acceleration": acceleration_list[k]}
            vehicle.lane_index = indices[lane]
            vehicle.lane = lane_objects[lane]
        objects = self.objects
        if objects:
            object_headings = [o.heading for o in objects]
            everyone_heading = np.concatenate([new_heading, [float(h) for h in object_headings]])
            everyone_speed = new_speed + [float(o.speed) for o in objects]
        else:
            object_headings, everyone_heading, everyone_speed = [], new_heading, new_speed
        cos, sin = np.cos(everyone_heading).tolist(), np.sin(everyone_heading).tolist()
        # the next act reads these headings' cos and sin while the vehicles still hold them
        self._headings = (headings, object_headings, everyone_heading, cos, sin)
        self._collisions(frame.points, everyone_heading, everyone_speed, cos, sin, dt)

    def _collisions(
        self,
        points: np.ndarray,
        heading: np.ndarray,
        speed: list[float],
        cos: list[float],
        sin: list[float],
        dt: float,
    ) -> None:
        """Road.step's pairwise collision checks on the pairs :func:`candidate_pairs` leaves.

        Of the vehicles then the objects: ``heading`` [rad] and ``speed`` [m/s], and the heading's
        ``np.cos`` and ``np.sin``.
        """
        vehicles, objects = self.vehicles, self.objects
        n = len(vehicles)
        params = self._params
        key = (params["size"], list(objects))
        if self._pairs_key is None or self._pairs_key[0] is not key[0] or self._pairs_key[1] != key[1]:
            size = params["size"]
            if objects:
                size = np.concatenate([size, [[o.diagonal, o.LENGTH / 2, o.WIDTH / 2] for o in objects]])
            halves = (size[:, 1].tolist(), size[:, 2].tolist())
            self._pairs_key, self._pairs = key, (size.T.copy(), pair_table(size.T, n), halves)
        size, table, halves = self._pairs
        first, second = candidate_pairs(
            points, heading, np.array(speed), size, n, dt, table, lists=(cos, sin, speed, *halves)
        )
        if first.size == 0:
            return
        everyone = [*vehicles, *objects]
        results = polygons_intersecting(everyone, first, second, dt, (cos, sin, speed))
        touching = [k for k, (now, soon, _) in enumerate(results) if now or soon]  # others: nothing happens
        if not touching:
            return
        first_list, second_list = first.tolist(), second.tolist()
        self._collision_results = {
            (id(everyone[first_list[k]]), id(everyone[second_list[k]])): results[k] for k in touching
        }
        try:
            for k in touching:
                vehicles[first_list[k]].handle_collisions(everyone[second_list[k]], dt)
        finally:
            self._collision_results = None


FAST_CLASSES = SimulationClasses(
    road=FastRoad, av=FastAutonomousVehicle, human=FastHumanDriver, mission=FastMissionDriver
)
"""The classes a scenario builds with ``fast=True``."""


def reachable_side_lanes(road: Road, restricted: set[LaneIndex]) -> tuple[np.ndarray, np.ndarray] | None:
    """Whether each vehicle's left and right lanes exist and are reachable (None if not FastRoad).

    Same test as ``lane.is_reachable_from(position)`` on the side lanes; a right lane in
    ``restricted`` counts as unreachable.
    """
    if not isinstance(road, FastRoad):
        return None
    table = road.lane_table()
    if not table.supported:
        return None
    vehicles = road.vehicles
    n = len(vehicles)
    try:
        current = np.array([table.id_of[v.lane_index] for v in vehicles], dtype=int)
    except KeyError:
        return None
    frame = road._frame_at(table, road._points())
    columns = np.arange(n)

    def reachable(side: np.ndarray) -> np.ndarray:
        lane = np.where(side >= 0, side, 0)
        s, r = frame.s[lane, columns], frame.r[lane, columns]
        ok = (np.abs(r) <= 2 * table.width[lane]) & (s >= 0) & (s < table.length[lane] + table.vehicle_length[lane])
        return (side >= 0) & ~table.forbidden[lane] & ok

    left, right = reachable(table.left[current]), reachable(table.right[current])
    if restricted:
        blocked = np.array([i in restricted for i in table.indices] + [False])
        right &= ~blocked[table.right[current]]
    return left, right

