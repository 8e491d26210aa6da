"""Exact speed-ups of highway-env's simulation frame loop, behind the env's ``fast`` switch.

One simulation frame of highway-env 1.12.1 is ``Road.act()`` (every vehicle decides: IDM and
MOBIL for the HVs, the lane and speed controllers for the AVs) then ``Road.step(dt)`` (every
vehicle integrates its bicycle model, looks up its closest lane, then all pairs are tested for
collisions). This module accelerates exactly those hot paths:

- **lane projections**: every vehicle and object is projected onto every lane once per frame, as
  one array operation (:class:`LaneTable`); steering, the end-of-lane test, IDM gaps, the
  neighbour index and the closest-lane look-up all read that one projection, which the step
  computes at the new positions and the next ``act`` reuses;
- **neighbour index**: one sorted index per lane, ordered by longitudinal coordinate, built once
  per frame (all vehicles act on the same frozen positions); front and rear neighbours are a
  binary search instead of a scan of every vehicle;
- **closest lane**: the argmin of highway-env's distance-with-heading over all lanes, for all
  vehicles at once;
- **IDM, steering, kinematics**: computed as arrays and written back to the vehicle objects;
- **collisions**: a sort-and-sweep distance pre-filter finds the pairs within highway-env's own
  pre-check radius; only those get the exact polygon test (``handle_collisions``), in the
  original pair order.

What stays per vehicle, in Python, with highway-env's own methods: the rare decisions
(MOBIL every ``LANE_CHANGE_DELAY`` seconds, aborting a lane change, switching to the next lane
at a lane's end), the AVs' meta-actions, and the polygon tests.

Exactness: every float operation is highway-env's, in the same order, applied elementwise to
arrays (numpy's ufuncs give an array the same result as a scalar), so trajectories are identical,
not merely close. ``tests/test_fastsim.py`` checks it. A frame falls back to highway-env's own
``Road.act``/``Road.step`` whenever it holds something this module does not reproduce: a vehicle
class other than the three below, a lane type other than straight, sine and circular lanes,
``record_history`` or ``neighbour_vehicles_connected_lanes``.

The IDM/MOBIL constants of a vehicle are read once per set of vehicles (change them with
``set_behaviour``, which refreshes them).
"""

from __future__ import annotations

import bisect
import math
from itertools import count
from typing import Any, NamedTuple

import numpy as np
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork
from highway_env.utils import not_zero
from highway_env.vehicle.objects import Landmark

from mixedtraffic.behaviours import DriverBehaviour, HumanDriver
from mixedtraffic.fastsim_collisions import (
    PairTable,
    candidate_pairs,
    pair_table,
    polygons_intersecting,
)
from mixedtraffic.scenarios import AutonomousVehicle, MissionDriver, SimulationClasses

__all__ = [
    "FAST_CLASSES",
    "FastAutonomousVehicle",
    "FastHumanDriver",
    "FastMissionDriver",
    "FastRoad",
    "LaneTable",
    "reachable_side_lanes",
]

_PARAMS_VERSION = count()
_params_version = next(_PARAMS_VERSION)
_STRAIGHT, _SINE, _CIRCULAR = 0, 1, 2


def _wrap_to_pi(x: np.ndarray) -> np.ndarray:
    """highway_env.utils.wrap_to_pi, elementwise [rad]."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi


def _not_zero(x: np.ndarray, eps: float = 1e-2) -> np.ndarray:
    """highway_env.utils.not_zero, elementwise."""
    return np.where(np.abs(x) > eps, x, np.where(x >= 0, eps, -eps))


class _ActState(NamedTuple):
    """What the vehicles' own decisions read from FastRoad while it acts (positions frozen)."""

    columns: dict[int, int]  # id(vehicle or object) -> column
    vehicles: int  # the first columns are vehicles, then objects
    cos: list[float]  # cos(heading) per column
    sin: list[float]
    s: list[list[float]]  # longitudinal coordinate per lane id, per column [m]
    lane_ids: dict[int, int]  # id(lane) -> lane id
    lane_of_index: dict[LaneIndex, int]  # lane index -> lane id
    frame_lanes: list[Any]  # lane id -> lane
    frame: _Frame


class _PrecomputedCollisions:
    """Reads the polygon test of a pair from the frame's batch, when FastRoad computed it."""

    road: Any
    lane: Any

    def lane_distance_to(self, other: Any, lane: Any = None) -> float:
        road = self.road
        if other and isinstance(road, FastRoad):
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
    """:class:`~mixedtraffic.scenarios.AutonomousVehicle` whose frame loop :class:`FastRoad` batches."""


class _FastIDM(_PrecomputedCollisions):
    """IDMVehicle.acceleration and desired_gap (MOBIL's hot path) from the frame's arrays.

    While :class:`FastRoad` acts, speeds and headings are frozen; these read them, and the
    frame's lane projection, instead of building velocity vectors, with highway-env's float
    operations in highway-env's order. Outside ``act`` they are highway-env's own.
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
        global _params_version
        super().set_behaviour(behaviour)  # type: ignore[misc]
        _params_version = next(_PARAMS_VERSION)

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
        if lane_index != target:  # a lane change is ongoing: abort it if another vehicle changes into it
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
                s, r = state.s[lane_id][column], state.frame.r_lists()[lane_id][column]
                reachable = not lane.forbidden and (
                    abs(r) <= 2 * lane.width_at(s) and 0 <= s < lane.length + lane.VEHICLE_LENGTH
                )
            if not reachable:
                continue
            if abs(self.speed) < 1:  # only change lane when moving
                continue
            if self.mobil(side):  # type: ignore[attr-defined]
                self.target_lane_index = side

    def acceleration(self, ego_vehicle: Any = None, front_vehicle: Any = None, rear_vehicle: Any = None) -> Any:
        state: _ActState | None = getattr(self.road, "_act_state", None)
        e = None if state is None or ego_vehicle is None else state.columns.get(id(ego_vehicle))
        if state is None or e is None or e >= state.vehicles:  # objects are not Vehicles: highway-env's 0
            return super().acceleration(ego_vehicle, front_vehicle, rear_vehicle)  # type: ignore[misc]
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        lane = ego_vehicle.lane
        if lane and lane.speed_limit is not None:
            ego_target_speed = min(max(ego_target_speed, 0), lane.speed_limit)  # np.clip
        speed = ego_vehicle.speed
        acceleration = self.COMFORT_ACC_MAX * (
            1 - np.power(max(speed, 0) / abs(not_zero(ego_target_speed)), self.DELTA)
        )
        if front_vehicle:
            f, lane_id = state.columns.get(id(front_vehicle)), state.lane_ids.get(id(lane))
            if f is None or lane_id is None:
                d = ego_vehicle.lane_distance_to(front_vehicle)
                gap = self.desired_gap(ego_vehicle, front_vehicle)
            else:  # lane_distance_to and desired_gap, from the frame
                row = state.s[lane_id]
                d = row[f] - row[e]
                gap = self._gap(state, e, f, speed, front_vehicle.speed)
            acceleration -= self.COMFORT_ACC_MAX * np.power(gap / not_zero(d), 2)
        return acceleration

    def desired_gap(self, ego_vehicle: Any, front_vehicle: Any = None, projected: bool = True) -> Any:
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
        dv = (speed * ce - front_speed * cos[f]) * ce + (speed * se - front_speed * sin[f]) * se  # np.dot
        ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
        return self.DISTANCE_WANTED + speed * self.TIME_WANTED + speed * dv / (2 * math.sqrt(ab))


class FastHumanDriver(_FastIDM, HumanDriver):
    """:class:`~mixedtraffic.behaviours.HumanDriver` whose IDM :class:`FastRoad` batches."""


class FastMissionDriver(_FastIDM, MissionDriver):
    """:class:`~mixedtraffic.scenarios.MissionDriver` whose IDM :class:`FastRoad` batches."""


_BATCHED = {FastAutonomousVehicle: False, FastHumanDriver: True, FastMissionDriver: True}
"""The vehicle classes FastRoad batches, and whether each drives with IDM/MOBIL."""


class LaneTable:
    """The lanes of a road network as arrays, in the network's iteration order.

    ``project`` gives every point's (longitudinal, lateral) coordinates [m] on every lane with
    the same float operations as each lane's ``local_coordinates``.
    """

    def __init__(self, network: RoadNetwork) -> None:
        self.indices: list[LaneIndex] = []
        self.lanes: list[Any] = []
        for _from, to_dict in network.graph.items():
            for _to, lanes in to_dict.items():
                for _id, lane in enumerate(lanes):
                    self.indices.append((_from, _to, _id))
                    self.lanes.append(lane)
        self.id_of: dict[LaneIndex, int] = {index: k for k, index in enumerate(self.indices)}
        self.id_of_lane: dict[int, int] = {id(lane): k for k, lane in enumerate(self.lanes)}
        kinds = []
        for lane in self.lanes:
            kinds.append({StraightLane: _STRAIGHT, SineLane: _SINE, CircularLane: _CIRCULAR}.get(type(lane), -1))
        self.kind = np.array(kinds, dtype=int)
        self.supported = bool(np.all(self.kind >= 0))
        n = len(self.lanes)
        self.start, self.direction, self.lateral = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        self.heading, self.amplitude, self.pulsation, self.phase = (np.zeros(n) for _ in range(4))
        self.center, self.radius = np.zeros((n, 2)), np.ones(n)
        self.start_phase, self.turn = np.zeros(n), np.ones(n, dtype=int)
        for k, lane in enumerate(self.lanes):
            if self.kind[k] in (_STRAIGHT, _SINE):
                self.start[k], self.direction[k] = lane.start, lane.direction
                self.lateral[k], self.heading[k] = lane.direction_lateral, lane.heading
            if self.kind[k] == _SINE:
                self.amplitude[k], self.pulsation[k], self.phase[k] = lane.amplitude, lane.pulsation, lane.phase
            if self.kind[k] == _CIRCULAR:
                self.center[k], self.radius[k] = lane.center, lane.radius
                self.start_phase[k], self.turn[k] = lane.start_phase, lane.direction
        self.linear = np.flatnonzero((self.kind == _STRAIGHT) | (self.kind == _SINE))
        self.sine = np.flatnonzero(self.kind == _SINE)
        self.circular = np.flatnonzero(self.kind == _CIRCULAR)
        self.length = np.array([float(lane.length) for lane in self.lanes])
        self.width = np.array([float(lane.width_at(0.0)) for lane in self.lanes]) if n else np.zeros(0)
        self.vehicle_length = np.array([float(lane.VEHICLE_LENGTH) for lane in self.lanes])
        self.forbidden = np.array([bool(getattr(lane, "forbidden", False)) for lane in self.lanes])
        self.speed_limit = np.array(
            [np.nan if lane.speed_limit is None else float(lane.speed_limit) for lane in self.lanes]
        )
        self.left = np.array([self.id_of.get((f, t, i - 1), -1) for f, t, i in self.indices], dtype=int)
        self.right = np.array([self.id_of.get((f, t, i + 1), -1) for f, t, i in self.indices], dtype=int)
        self.lane_count = sum(len(lanes) for to_dict in network.graph.values() for lanes in to_dict.values())
        # column vectors for the per-frame arrays (L, 1), and bounds that make clipping exact
        self.start_x, self.start_y = self.start[:, :1].copy(), self.start[:, 1:].copy()
        self.direction_x, self.direction_y = self.direction[:, :1].copy(), self.direction[:, 1:].copy()
        self.lateral_x, self.lateral_y = self.lateral[:, :1].copy(), self.lateral[:, 1:].copy()
        self.only_linear = self.linear.size == n
        sine = self.sine
        self.sine_heading, self.sine_pulsation = self.heading[sine, None], self.pulsation[sine, None]
        self.sine_phase = self.phase[sine, None]
        self.sine_slope = (self.amplitude * self.pulsation)[sine, None]
        self.sine_amplitude = self.amplitude[sine, None]
        # the sine rows as a slice when they are consecutive (a view, not a copy)
        self.sine_rows: slice | np.ndarray = (
            slice(int(sine[0]), int(sine[-1]) + 1) if sine.size and np.all(np.diff(sine) == 1) else sine
        )
        self.only_straight = bool(np.all(self.kind == _STRAIGHT))
        self.length_column = self.length[:, None]
        self.on_lateral = (self.width / 2 + 1)[:, None]
        self.on_low, self.on_high = -self.vehicle_length[:, None], (self.length + self.vehicle_length)[:, None]
        limited = ~np.isnan(self.speed_limit)
        self.limit_low = np.where(limited, 0.0, -np.inf)  # np.clip(v, 0, limit) on limited lanes only
        self.limit_high = np.where(limited, self.speed_limit, np.inf)
        self.end = self.length - self.vehicle_length / 2  # after_end threshold
        self.end_list: list[float] = self.end.tolist()
        self.heading_list: list[float] = self.heading.tolist()
        self.straight_list: list[bool] = (self.kind == _STRAIGHT).tolist()
        self.limit_low_list: list[float] = self.limit_low.tolist()
        self.limit_high_list: list[float] = self.limit_high.tolist()

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Longitudinal and lateral coordinates [m] of ``points`` (m, 2) on every lane: (L, m) each."""
        s, r, _ = self.project_waves(points)
        return s, r

    def project_waves(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`project`, and the sine rows' phase ``pulsation * s + phase`` (None if no sine lane)."""
        m, lanes = points.shape[0], len(self.lanes)
        x, y = points[:, 0], points[:, 1]
        if self.only_linear:
            dx, dy = x - self.start_x, y - self.start_y
            s = dx * self.direction_x + dy * self.direction_y
            r = dx * self.lateral_x + dy * self.lateral_y
        else:
            s, r = np.empty((lanes, m)), np.empty((lanes, m))
            lin = self.linear
            if lin.size:
                dx, dy = x - self.start_x[lin], y - self.start_y[lin]
                s[lin] = dx * self.direction_x[lin] + dy * self.direction_y[lin]
                r[lin] = dx * self.lateral_x[lin] + dy * self.lateral_y[lin]
        wave = None
        if self.sine.size:
            sine = self.sine_rows
            wave = self.sine_pulsation * s[sine] + self.sine_phase
            r[sine] = r[sine] - self.sine_amplitude * np.sin(wave)
        circ = self.circular
        if circ.size:
            dx = x[None, :] - self.center[circ, 0, None]
            dy = y[None, :] - self.center[circ, 1, None]
            start = self.start_phase[circ, None]
            phi = start + _wrap_to_pi(np.arctan2(dy, dx) - start)
            distance = np.sqrt(dx * dx + dy * dy)
            s[circ] = self.turn[circ, None] * (phi - start) * self.radius[circ, None]
            r[circ] = self.turn[circ, None] * (self.radius[circ, None] - distance)
        return s, r, wave

    def heading_at(self, lane_ids: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Each lane's ``heading_at(s)`` [rad], elementwise over ``lane_ids`` and ``s``."""
        kind = self.kind[lane_ids]
        out = self.heading[lane_ids].astype(float)
        if self.sine.size:
            sine = kind == _SINE
            ids = lane_ids[sine]
            slope = self.amplitude[ids] * self.pulsation[ids]
            out[sine] = out[sine] + np.arctan(slope * np.cos(self.pulsation[ids] * s[sine] + self.phase[ids]))
        if self.circular.size:
            circ = kind == _CIRCULAR
            ids = lane_ids[circ]
            phi = self.turn[ids] * s[circ] / self.radius[ids] + self.start_phase[ids]
            out[circ] = phi + np.pi / 2 * self.turn[ids]
        return out

    def closest(self, s: np.ndarray, r: np.ndarray, heading: np.ndarray, wave: np.ndarray | None = None) -> np.ndarray:
        """``RoadNetwork.get_closest_lane_index`` for every column: the lane ids (n,).

        :param s: (L, n) longitudinal coordinates [m]
        :param r: (L, n) lateral coordinates [m]
        :param heading: (n,) headings [rad]
        :param wave: the sine rows' ``pulsation * s + phase`` (n columns), from :meth:`project_waves`
        """
        lanes, n = s.shape
        if self.only_linear:
            lane_heading = self.heading[:, None]
            if self.sine.size:  # SineLane.heading_at on the sine rows
                sine = self.sine_rows
                lane_heading = np.repeat(lane_heading, n, axis=1)
                if wave is None:
                    wave = self.sine_pulsation * s[sine] + self.sine_phase
                lane_heading[sine] = self.sine_heading + np.arctan(self.sine_slope * np.cos(wave))
        else:
            ids = np.broadcast_to(np.arange(lanes)[:, None], (lanes, n)).ravel()
            lane_heading = self.heading_at(ids, s.ravel()).reshape(lanes, n)
        angle = np.abs(_wrap_to_pi(heading - lane_heading))
        distance = np.abs(r) + np.maximum(s - self.length_column, 0) + np.maximum(0 - s, 0) + angle  # weight 1.0
        return distance.argmin(axis=0)


class _Frame:
    """The projection of all vehicles and objects at one set of positions, and its lane index."""

    def __init__(self, table: LaneTable, points: np.ndarray, members: np.ndarray | None) -> None:
        self.points = points.copy()
        self.s, self.r, self.wave = table.project_waves(points)
        on = (np.abs(self.r) <= table.on_lateral) & (self.s >= table.on_low) & (self.s < table.on_high)
        if members is not None:
            on &= members
        lane, who = np.nonzero(on)
        # reversed, so that within a lane the later vehicle comes first: the stable sort keeps it
        # first among equal s (highway-env's tie order)
        lane, who = lane[::-1], who[::-1]
        s = self.s[lane, who]
        order = np.lexsort((s, lane))  # per lane by s; ties: later vehicle first
        self.member_lane, self.member_s, self.member_who = lane[order], s[order], who[order]
        self._lists: tuple[list[float], list[int], list[int], list[list[float]]] | None = None
        self._r_lists: list[list[float]] | None = None

    def _index_lists(self) -> tuple[list[float], list[int], list[int], list[list[float]]]:
        """The lane index as lists: member s, member column, per-lane bounds, and s per lane."""
        if self._lists is None:
            bounds = np.searchsorted(self.member_lane, np.arange(len(self.s) + 1)).tolist()
            self._lists = (self.member_s.tolist(), self.member_who.tolist(), bounds, self.s.tolist())
        return self._lists

    def r_lists(self) -> list[list[float]]:
        """The lateral coordinates [m] as nested lists, per lane id then column."""
        if self._r_lists is None:
            self._r_lists = self.r.tolist()
        return self._r_lists

    def s_lists(self) -> list[list[float]]:
        """The longitudinal coordinates [m] as nested lists, per lane id then column."""
        return self._index_lists()[3]

    def fronts(self, lanes: list[int], egos: list[int]) -> list[int]:
        """Front neighbour (column index, -1 if none) of each ego on each lane, as Road.neighbour_vehicles.

        The member with the smallest s >= the ego's (ties: the later vehicle), other than the ego.
        """
        keys, who, bounds, s = self._index_lists()
        bisect_left = bisect.bisect_left
        out = []
        for lane, ego in zip(lanes, egos, strict=True):
            hi = bounds[lane + 1]
            at = bisect_left(keys, s[lane][ego], bounds[lane], hi)
            if at < hi and who[at] == ego:
                at += 1
            out.append(who[at] if at < hi else -1)
        return out

    def neighbours(self, lane: int, s: float, ego: int) -> tuple[int, int]:
        """Front and rear (column indices, -1 if none) of a point at ``s`` on ``lane``."""
        keys, who, bounds, _ = self._index_lists()
        lo, hi = bounds[lane], bounds[lane + 1]
        at = bisect.bisect_left(keys, s, lo, hi)
        front = at
        if front < hi and who[front] == ego:
            front += 1
        return (who[front] if front < hi else -1), (who[at - 1] if at > lo else -1)


class FastRoad(Road):
    """highway-env's Road with the frame loop batched over arrays (see the module docstring)."""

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
        checked = key is not None and key[0] == _params_version and key[1] == self.vehicles
        if not checked and not all(type(v) in _BATCHED for v in self.vehicles):
            return False
        return self.lane_table().supported

    def _vehicle_params(self) -> dict[str, Any]:
        key = self._params_key  # the vehicles themselves (not ids, which can be reused)
        if key is not None and key[0] == _params_version and key[1] == self.vehicles:
            return self._params
        vehicles = self.vehicles
        is_idm = np.array([_BATCHED[type(v)] for v in vehicles], dtype=bool)

        def attr(name: str, default: float = 0.0) -> np.ndarray:
            return np.array([float(getattr(v, name, default)) for v in vehicles])

        self._params = {
            "is_idm": is_idm,
            "idm": np.flatnonzero(is_idm),
            "length": attr("LENGTH"),
            "kp_a": attr("KP_A"),
            "kp_lateral": attr("KP_LATERAL"),
            "kp_heading": attr("KP_HEADING"),
            "tau_pursuit": attr("TAU_PURSUIT"),
            "max_steering": attr("MAX_STEERING_ANGLE"),
            "max_speed": attr("MAX_SPEED"),
            "min_speed": attr("MIN_SPEED"),
            "acc_comfort": attr("COMFORT_ACC_MAX"),
            "dec_comfort": attr("COMFORT_ACC_MIN"),
            "acc_max": attr("ACC_MAX"),
            "distance_wanted": attr("DISTANCE_WANTED"),
            "time_wanted": attr("TIME_WANTED"),
            "delta": attr("DELTA", 4.0),
            "diagonal": attr("diagonal"),
            "columns": np.arange(len(vehicles)),
            "size": np.array([[float(v.diagonal), v.LENGTH / 2, v.WIDTH / 2] for v in vehicles]).reshape(-1, 3),
        }
        params = self._params
        params["half_length"] = params["length"] / 2
        params["is_idm_list"] = is_idm.tolist()
        params["idm_list"] = params["idm"].tolist()
        params["acc_max_list"] = params["acc_max"].tolist()
        params["minus_kp_lateral"] = -params["kp_lateral"]
        params["minus_max_steering"] = -params["max_steering"]
        for name in ("tau_pursuit", "minus_kp_lateral", "kp_heading", "half_length", "max_speed", "min_speed"):
            params[name + "_list"] = params[name].tolist()
        ab = -params["acc_comfort"] * params["dec_comfort"]
        params["idm_table"] = np.stack(
            [params["acc_comfort"], params["delta"], params["distance_wanted"], params["time_wanted"], 2 * np.sqrt(ab)]
        )
        params["idm_lists"] = params["idm_table"].tolist()
        self._params_key = (_params_version, list(vehicles))
        return params

    def _frame_at(self, table: LaneTable, points: np.ndarray, moved: bool = False) -> _Frame:
        frame = self._frame
        if moved or frame is None or frame.points.shape != points.shape or not np.array_equal(frame.points, points):
            frame = self._frame = _Frame(table, points, self._members())
        return frame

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
        steering = self._steering(table, frame, params, target_list, speed_list, heading)
        acceleration = params["kp_a"] * (np.array(target_speed) - speed)
        drivers = [k for k in params["idm_list"] if not crashed_list[k]]
        if drivers:
            acceleration[drivers] = self._idm(
                table, frame, params, drivers, current, target_list, own_lane, speed_list, target_speed
            )
        crashed = np.array(crashed_list, dtype=bool)
        high, low = params["max_speed_list"], params["min_speed_list"]
        out_of_range = any(v > h or v < lo for v, h, lo in zip(speed_list, high, low, strict=True))
        flags = (any(crashed_list), out_of_range)
        self._pending = (
            list(vehicles), steering, acceleration, frame.points[: len(vehicles)], speed, heading, crashed, flags
        )

    def _steering(
        self,
        table: LaneTable,
        frame: _Frame,
        params: dict[str, Any],
        targets: list[int],
        speed: list[float],
        heading: np.ndarray,
    ) -> np.ndarray:
        """ControlledVehicle.steering_control for all vehicles [rad] (np.clip as maximum then minimum).

        The arithmetic on Python floats, in highway-env's order; the trigonometry with numpy's own
        functions, on arrays.
        """
        s_lists, r_lists = frame.s_lists(), frame.r_lists()
        lane_heading, straight = table.heading_list, table.straight_list
        tau, minus_kp_lateral = params["tau_pursuit_list"], params["minus_kp_lateral_list"]
        heading_list = heading.tolist()
        future_heading, not_zero_speed, commands, curved = [], [], [], []
        for k, (t, v) in enumerate(zip(targets, speed, strict=True)):
            if straight[t]:
                future_heading.append(lane_heading[t])
            else:
                future_heading.append(0.0)
                curved.append(k)
            if not abs(v) > 1e-2:  # not_zero
                v = 1e-2 if v >= 0 else -1e-2
            not_zero_speed.append(v)
            command = minus_kp_lateral[k] * r_lists[t][k] / v
            if command < -1:
                command = -1
            if command > 1:
                command = 1
            commands.append(command)
        if curved:  # lane.heading_at(s + speed * TAU_PURSUIT)
            ids = np.array([targets[k] for k in curved])
            ahead = np.array([s_lists[targets[k]][k] + speed[k] * tau[k] for k in curved])
            for k, h in zip(curved, table.heading_at(ids, ahead).tolist(), strict=True):
                future_heading[k] = h
        heading_command = np.arcsin(np.array(commands, dtype=float)).tolist()
        kp_heading, half_length = params["kp_heading_list"], params["half_length_list"]
        quarter, pi, two_pi = np.pi / 4, np.pi, 2 * np.pi
        slips = []
        for k, command in enumerate(heading_command):
            if -quarter > command:
                command = -quarter
            if quarter < command:
                command = quarter
            heading_ref = future_heading[k] + command
            heading_rate_command = kp_heading[k] * (((heading_ref - heading_list[k] + pi) % two_pi) - pi)
            slip = half_length[k] / not_zero_speed[k] * heading_rate_command
            if slip < -1:
                slip = -1
            if slip > 1:
                slip = 1
            slips.append(slip)
        slip_angle = np.arcsin(np.array(slips, dtype=float))
        steering = np.maximum(np.arctan(2 * np.tan(slip_angle)), params["minus_max_steering"])
        return np.minimum(steering, params["max_steering"])

    def _idm(
        self,
        table: LaneTable,
        frame: _Frame,
        params: dict[str, Any],
        drivers: list[int],
        current: list[int],
        targets: list[int],
        own_lane: list[int],
        speed: list[float],
        target_speed: list[float],
    ) -> list[float]:
        """IDMVehicle.act's longitudinal command for ``drivers`` [m/s²], in drivers' order.

        One IDM evaluation for every (driver, current lane) and (changing driver, target lane), on
        Python floats with highway-env's operations in its order (a few dozen evaluations: numpy's
        per-call cost would dominate); only the powers go through numpy's own ``np.power``.
        """
        changing = [k for k in drivers if current[k] != targets[k]]
        egos = drivers + changing
        fronts = frame.fronts([current[k] for k in drivers] + [targets[k] for k in changing], egos)
        cos, sin = self._cos_sin_lists
        objects = self.objects
        everyone_speed = speed + [float(o.speed) for o in objects] if objects else speed
        acc_comfort, delta, distance_wanted, time_wanted, two_sqrt_ab = params["idm_lists"]
        low, high = table.limit_low_list, table.limit_high_list
        s = frame.s_lists()
        bases, exponents, ratios = [], [], []
        for e, f in zip(egos, fronts, strict=True):
            lane = own_lane[e]
            wanted, bound = target_speed[e], low[lane]  # np.clip on limited lanes, as np.maximum/minimum
            if bound > wanted:
                wanted = bound
            bound = high[lane]
            if bound < wanted:
                wanted = bound
            wanted = abs(wanted)
            if not wanted > 1e-2:  # abs(not_zero(wanted))
                wanted = 1e-2
            v = speed[e]
            bases.append((0.0 if v < 0 else v) / wanted)
            exponents.append(delta[e])
            if f >= 0:
                row = s[lane]
                gap = row[f] - row[e]
                ce, se, vf = cos[e], sin[e], everyone_speed[f]
                dv = (v * ce - vf * cos[f]) * ce + (v * se - vf * sin[f]) * se
                d_star = distance_wanted[e] + v * time_wanted[e] + v * dv / two_sqrt_ab[e]
                if not abs(gap) > 1e-2:  # not_zero
                    gap = 1e-2 if gap >= 0 else -1e-2
                ratios.append(d_star / gap)
        free = np.power(np.array(bases), np.array(exponents)).tolist()
        interaction = np.power(np.array(ratios), 2).tolist() if ratios else []
        acceleration, q = [], 0
        for e, f, power in zip(egos, fronts, free, strict=True):
            comfort = acc_comfort[e]
            a = comfort * (1 - power)
            if f >= 0:
                a = a - comfort * interaction[q]
                q += 1
            acceleration.append(a)
        n_drivers = len(drivers)
        if changing:
            at_of = {k: at for at, k in enumerate(drivers)}
            for extra, k in enumerate(changing, start=n_drivers):
                at = at_of[k]
                on_target, on_current = acceleration[extra], acceleration[at]
                acceleration[at] = on_target if on_target < on_current else on_current
        acc_max = params["acc_max_list"]
        out = []
        for k, a in zip(drivers, acceleration[:n_drivers], strict=True):
            limit = acc_max[k]
            bound = -limit  # np.maximum then np.minimum: a NaN stays
            if bound > a:
                a = bound
            if limit < a:
                a = limit
            out.append(a)
        return out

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

