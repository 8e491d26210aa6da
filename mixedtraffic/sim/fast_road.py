"""Speed-ups of highway-env's simulation frame loop, behind the env's ``fast`` switch.

One simulation frame of highway-env 1.12.1 is ``Road.act()`` (every vehicle decides: IDM and
MOBIL for the HVs, the lane and speed controllers for the AVs) then ``Road.step(dt)`` (every
vehicle integrates its bicycle model, looks up its closest lane, then all pairs are tested for
collisions). This module's :class:`FastRoad` runs those hot paths as compiled kernels over
structure-of-arrays state (:mod:`~mixedtraffic.sim.kernels`, numba, cached on disk):

- **lane projections** (:mod:`~mixedtraffic.sim.lanes`): every vehicle and object on every
  lane, once per frame; steering, the end-of-lane test, IDM gaps, MOBIL, the neighbour index
  and the closest lane all read it (the step computes it, the next ``act`` reuses it);
- **neighbour index** (:mod:`~mixedtraffic.sim.frame`): one index per lane sorted by
  longitudinal coordinate; front and rear neighbours are a binary search, not a scan;
- **IDM, steering, MOBIL** (:mod:`~mixedtraffic.sim.controllers`) **and kinematics**: over
  all vehicles, one kernel call for the commands and one for the step (kinematics, closest
  lanes, next frame, collision pre-filter); the results are written to the vehicle objects
  once per frame (:mod:`~mixedtraffic.sim.vehicles`), since the decisions read them;
- **collisions** (:mod:`~mixedtraffic.sim.collisions`): only the pairs a sort-and-sweep
  pre-filter keeps get the polygon test, compiled; ``handle_collisions`` runs on the pairs that
  touch, in the original order.

What stays per vehicle, in Python, with highway-env's own methods: the rare decisions' control
flow (MOBIL every ``LANE_CHANGE_DELAY`` seconds, whose restricted-lane and route checks stay in
Python and whose accelerations run compiled; aborting a lane change; switching to the next lane
at a lane's end), the AVs' meta-actions, and ``handle_collisions``.

Exactness: every float operation is highway-env's, in the same order; the kernels' ``asin``,
``atan``, ``tan``, ``atan2`` and ``pow`` are the C library's, which differ from numpy's (SIMD,
e.g. on AVX-512) in the last bit for a few percent of inputs, so the fast path is not bit-identical
to highway-env's. The contract, on any CPU, checked by ``tests/test_sim.py`` on a fixed suite
of seeded episodes (both scenarios, every behaviour): the same discrete events (lane changes,
crashes, mission outcome) at the same policy steps, and positions, speeds and headings within
1e-6 (m, m/s, rad) at every policy step. highway-env's lateral controller is unstable below about
0.5 m/s (its gain grows as 1 / speed), where a last-bit difference can grow several-fold per frame:
a nearly stopped vehicle's state may leave 1e-6 within an episode outside that suite.
A frame falls back to highway-env's own ``Road.act``/``Road.step`` whenever it holds something
this module does not reproduce: a vehicle class other than the three of
:mod:`~mixedtraffic.sim.vehicles`, a lane type other than straight, sine and circular lanes,
``record_history`` or ``neighbour_vehicles_connected_lanes``.
"""

from __future__ import annotations

from operator import attrgetter
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.objects import Landmark

from mixedtraffic.sim.collisions import polygons_intersecting
from mixedtraffic.sim.controllers import vehicle_params
from mixedtraffic.sim.frame import _ActState, _Frame
from mixedtraffic.sim.kernels import advance, after_end, controls
from mixedtraffic.sim.lanes import LaneTable
from mixedtraffic.sim.vehicles import (
    _BATCHED,
    FastAutonomousVehicle,
    FastHumanDriver,
    FastMissionDriver,
)
from mixedtraffic.traffic.road import MixedRoad
from mixedtraffic.traffic.scenarios import SimulationClasses

__all__ = [
    "FAST_CLASSES",
    "FastAutonomousVehicle",
    "FastHumanDriver",
    "FastMissionDriver",
    "FastRoad",
    "LaneTable",
    "reachable_side_lanes",
]


_TARGET_LANE_INDEX, _LANE_INDEX, _LANE = (
    attrgetter("target_lane_index"),
    attrgetter("lane_index"),
    attrgetter("lane"),
)
_SPEED, _TARGET_SPEED, _CRASHED = (
    attrgetter("speed"),
    attrgetter("target_speed"),
    attrgetter("crashed"),
)
_HEADING, _LANE_CHANGE = (
    attrgetter("heading"),
    attrgetter("enable_lane_change", "timer", "LANE_CHANGE_DELAY"),
)


class FastRoad(MixedRoad):
    """:class:`~mixedtraffic.traffic.road.MixedRoad` with the frame loop batched over arrays (see
    the module docstring)."""

    batches_frames = True
    """Tells the fast vehicle classes (:mod:`~mixedtraffic.sim.vehicles`) that this road batches
    their frame."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._table: LaneTable | None = None
        self._frame: _Frame | None = None
        self._acting = False
        self._pending: tuple[Any, ...] | None = None
        self._params_key: list[Any] | None = None  # the vehicles the constants were read for
        self._params: dict[str, Any] = {}
        self._index: dict[int, int] = {}
        self._collision_results: dict[tuple[int, int], Any] | None = None
        self._act_state: _ActState | None = None
        self._everyone: list[Any] = []
        self._size_key: tuple[Any, list[Any]] | None = None
        self._size: np.ndarray = np.zeros((3, 0))
        self._headings: tuple[list[Any], list[Any], np.ndarray] | None = None
        self._everyone_key: tuple[list[Any], list[Any]] | None = None
        self._members_key: tuple[int, list[Any]] | None = None
        self._moved: tuple[np.ndarray, list[np.ndarray]] | None = None
        self._members_mask: np.ndarray = np.ones(0, dtype=bool)
        self._lines_ids: tuple[Any, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        self._past_end: tuple[_Frame, list[int], list[int]] | None = None

    # ------------------------------------------------------------------ set-up

    def lane_table(self) -> LaneTable:
        """The network's :class:`LaneTable` (rebuilt if lanes were added)."""
        total = sum(
            len(lanes) for to_dict in self.network.graph.values() for lanes in to_dict.values()
        )
        if self._table is None or self._table.lane_count != total:
            self._table = LaneTable(self.network)
            self._frame = None
        return self._table

    def invalidate_params(self) -> None:
        """Forget the vehicles' IDM/MOBIL constants: a vehicle's behaviour changed (its
        ``set_behaviour``)."""
        self._params_key = None

    def _setup(
        self,
    ) -> tuple[LaneTable, dict[str, Any], tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
        """The lane table, the vehicles' constants and the lane lines; None if the frame falls
        back."""
        if self.record_history or self.neighbour_vehicles_connected_lanes:
            return None
        key = self._params_key  # the vehicles themselves (not ids, which can be reused)
        if key is None or key != self.vehicles:
            vehicles = self.vehicles
            if not all(type(v) in _BATCHED for v in vehicles):
                return None
            is_idm = np.array([_BATCHED[type(v)] for v in vehicles], dtype=bool)
            self._params = vehicle_params(vehicles, is_idm)
            self._params_key = list(vehicles)
        table = self.lane_table()
        if not table.supported:
            return None
        return table, self._params, self._line_ids(table)

    def _frame_at(self, table: LaneTable, points: np.ndarray) -> _Frame:
        frame = self._frame
        if (
            frame is None
            or frame.points.shape != points.shape
            or frame.points.tobytes() != points.tobytes()
        ):
            frame = self._frame = _Frame.at(table, points, self._members(), self._line_ids(table))
        return frame

    def _line_ids(self, table: LaneTable) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The lane lines of :meth:`MixedRoad.lines` as :func:`~mixedtraffic.sim.kernels.lane_index`
        reads them.

        Each lane's line (-1: none, highway-env's search), the lines' lane ids concatenated, and
        their bounds in it.
        """
        # new table: lanes added
        key = (table, self.neighbour_search, self.neighbour_vehicles_connected_lanes)
        if self._lines_ids is None or self._lines_ids[0] != key:
            lines = self.lines()
            groups = sorted(
                {tuple(table.id_of[index] for index in members) for members in lines.values()}
            )
            line_of = np.full(len(table.lanes), -1, dtype=np.int64)
            for g, group in enumerate(groups):
                line_of[list(group)] = g
            lanes = np.array([lane for group in groups for lane in group], dtype=np.int64)
            bounds = np.cumsum([0] + [len(group) for group in groups]).astype(np.int64)
            self._lines_ids = (key, (line_of, lanes, bounds))
        return self._lines_ids[1]

    def _members(self) -> np.ndarray:
        """Which columns the lane index holds: the vehicles, and the objects but landmarks."""
        n, objects = len(self.vehicles), self.objects
        key = self._members_key
        if key is None or key[0] != n or key[1] != objects:
            self._members_mask = np.array(
                [True] * n + [not isinstance(o, Landmark) for o in objects], dtype=bool
            )
            self._members_key = (n, list(objects))
        return self._members_mask

    def _same_headings(self, headings: list[Any], object_headings: list[Any]) -> bool:
        """Whether the vehicles still hold ``headings`` (the very objects) and the objects
        theirs."""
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
        # the vehicles still hold the rows of the last step's array: it is theirs
        if moved is not None:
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
        setup = self._setup()
        if setup is None:
            super().act()
            return
        table, params, lines = setup
        vehicles = self.vehicles
        lane_lists = self._lane_lists(table)
        if lane_lists is None:  # a target lane outside the table: highway-env's own act
            super().act()
            return
        target_list, current, own = lane_lists
        lane_ids = np.array([target_list, current, own], dtype=np.int64).reshape(3, -1)
        target, lanes = lane_ids[0], lane_ids[1:]  # lanes: as kernels.controls reads them
        frame = self._frame_at(table, self._points())
        ahead = self._past_end  # the step's after_end on the targets it was given, if still those
        if ahead is not None and ahead[0] is frame and ahead[1] == target_list:
            past_end = ahead[2]
        else:
            past_end = after_end(frame.s, table.geometry, target).tolist()
        self._index_everyone()
        crashed_list = list(map(_CRASHED, vehicles))
        n = len(vehicles)
        motion = self._motion()
        kernel = (frame.s, table.geometry, params["constants"], lanes, motion, *frame.index)
        self._act_state = _ActState(
            self._index,
            n,
            motion[2].tolist(),
            motion[3].tolist(),
            table.id_of_lane,
            table.id_of,
            table.lanes,
            frame,
            kernel,
        )
        decided = self._decide(params, current, target_list, crashed_list, past_end)
        try:
            for k in decided:  # only a vehicle's own decisions change its target lane
                target[k] = table.id_of[vehicles[k].target_lane_index]
        except KeyError as error:  # next_lane always resolves a lane id, so this is a bug
            raise RuntimeError(f"lane {error} is not in the road network") from None
        crashed = np.array(crashed_list, dtype=bool)
        steering, acceleration = controls(
            frame.s,
            frame.r,
            table.geometry,
            params["constants"],
            params["is_idm"],
            crashed,
            target,
            lanes,
            motion,
            *frame.index,
        )
        position = frame.points[:n]
        pending = (steering, acceleration, position, motion[0, :n], motion[4, :n], crashed, target)
        self._pending = (list(vehicles), *pending, setup)

    def _lane_lists(self, table: LaneTable) -> tuple[list[int], list[int], list[int]] | None:
        """Every vehicle's target lane, current lane index and own lane as table ids; None when a
        target lane is not in the table (the caller falls back to highway-env's act)."""
        id_of = table.id_of
        try:
            target_list = list(map(id_of.__getitem__, map(_TARGET_LANE_INDEX, self.vehicles)))
        except KeyError:
            return None
        try:
            current = list(map(id_of.__getitem__, map(_LANE_INDEX, self.vehicles)))
            own = [table.id_of_lane[id(lane)] for lane in map(_LANE, self.vehicles)]
        except KeyError as error:  # the step gave every vehicle a lane of the network
            raise RuntimeError(f"lane {error} is not in the road network") from None
        return target_list, current, own

    def _index_everyone(self) -> None:
        """The vehicles then the objects, and each one's index, rebuilt when either list changed."""
        vehicles, objects = self.vehicles, self.objects
        key = self._everyone_key
        if key is None or key[0] != vehicles or key[1] != objects:
            self._everyone = [*vehicles, *objects]
            self._index = {id(v): k for k, v in enumerate(self._everyone)}
            self._everyone_key = (list(vehicles), list(objects))

    def _motion(self) -> np.ndarray:
        """(5, m) speed, target speed, cos and sin of the heading, heading of the vehicles then
        the objects, as kernels.controls reads it; the headings come from the last step when
        they are still the vehicles'."""
        vehicles, objects = self.vehicles, self.objects
        n, m = len(vehicles), len(vehicles) + len(objects)
        handoff = self._headings
        if handoff is not None and self._same_headings(handoff[0], handoff[1]):
            motion = handoff[2].copy()
        else:
            motion = np.zeros((5, m))
            motion[4] = [*map(_HEADING, vehicles), *map(_HEADING, objects)]
            motion[2], motion[3] = np.cos(motion[4]), np.sin(motion[4])
        motion[0] = [*map(_SPEED, vehicles), *map(_SPEED, objects)]
        motion[1, :n] = list(map(_TARGET_SPEED, vehicles))  # ControlledVehicles all
        return motion

    def _decide(
        self,
        params: dict[str, Any],
        current: list[int],
        target_list: list[int],
        crashed_list: list[bool],
        past_end: list[int],
    ) -> list[int]:
        """The rare decisions, in vehicle order, with highway-env's own methods: the vehicles at a
        lane's end follow the road, the IDM drivers changing lane or due for MOBIL run their lane
        change policy. Returns the vehicles that decided (in order, with repeats)."""
        vehicles = self.vehicles
        # only a vehicle's own decisions change these of its attributes
        lane_change = zip(
            params["idm_list"], map(_LANE_CHANGE, params["idm_vehicles"]), strict=True
        )
        due = {
            k
            for k, (enabled, timer, delay) in lane_change
            if enabled and (current[k] != target_list[k] or timer > delay) and not crashed_list[k]
        }
        decided = []
        self._acting = True
        try:
            is_idm_list = params["is_idm_list"]
            for k in sorted(due.union(past_end)):
                vehicle = vehicles[k]
                if is_idm_list[k]:
                    if crashed_list[k]:
                        continue
                    if k in past_end:
                        vehicle.follow_road()
                        decided.append(k)
                    if vehicle.enable_lane_change and (
                        vehicle.lane_index != vehicle.target_lane_index
                        or vehicle.timer > vehicle.LANE_CHANGE_DELAY
                    ):
                        vehicle.change_lane_policy()
                        decided.append(k)
                else:
                    vehicle.follow_road()
                    decided.append(k)
        finally:
            self._acting = False
            self._act_state = None
        return decided

    def frame_lane_distance(self, vehicle: Any, other: Any, lane: Any) -> float | None:
        """``vehicle.lane_distance_to(other, lane)`` [m] from the frame's projection (during
        ``act``)."""
        frame, table = self._frame, self._table
        if not self._acting or frame is None or table is None:
            return None
        lane_id = table.id_of_lane.get(id(lane))
        ego, target = self._index.get(id(vehicle)), self._index.get(id(other))
        if lane_id is None or ego is None or target is None:
            return None
        s = frame.s
        return float(s[lane_id, target]) - float(s[lane_id, ego])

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
        front, rear = frame.neighbours(lane, float(frame.s[lane, ego]), ego)
        everyone = self._everyone
        return (everyone[front] if front >= 0 else None), (everyone[rear] if rear >= 0 else None)

    # ------------------------------------------------------------------ step

    def step(self, dt: float) -> None:
        """Every vehicle moves, as ``Road.step``: kinematics, closest lane, collisions."""
        pending, self._pending = self._pending, None
        vehicles = self.vehicles
        n = len(vehicles)
        if pending is not None and pending[0] == vehicles:  # right after our act: its arrays hold
            (
                _,
                steering,
                acceleration,
                position,
                speed,
                heading,
                crashed,
                target,
                (table, params, lines),
            ) = pending
        else:
            setup = self._setup()
            if setup is None:
                super().step(dt)
                return
            table, params, lines = setup
            steering = np.array([float(v.action["steering"]) for v in vehicles])
            acceleration = np.array([float(v.action["acceleration"]) for v in vehicles])
            speed = np.array([float(v.speed) for v in vehicles])
            heading = np.array([v.heading for v in vehicles], dtype=float)
            position = np.array([v.position for v in vehicles], dtype=float).reshape(n, 2)
            crashed = np.array([v.crashed for v in vehicles], dtype=bool)
            try:
                target = np.array(
                    [table.id_of[v.target_lane_index] for v in vehicles], dtype=np.int64
                )
            except KeyError:
                target = np.zeros(n, dtype=np.int64)  # the next act will not read its after_end
        objects = self.objects
        impact = np.zeros((n, 2))  # Vehicle.step: the impacts of the last collisions, then crashed
        for k in [k for k, v in enumerate(vehicles) if v.impact is not None]:
            impact[k] = vehicles[k].impact
            vehicles[k].crashed, vehicles[k].impact = True, None
        object_states = np.array(
            [[*o.position, o.heading, o.speed] for o in objects], dtype=float
        ).reshape(-1, 4)
        line_of, line_lanes, line_bounds = lines
        # Vehicle.step (clip_actions, steering and acceleration clipped in place; the bicycle
        # model; on_state_update's closest lane) from the frame the next act reuses, and the
        # pairs of Road.step's collision checks that need the polygon test
        points, motion, s, r, bounds, keys, who, lanes_array, first, second, past_end = advance(
            position,
            heading,
            speed,
            steering,
            acceleration,
            crashed,
            params["constants"],
            dt,
            impact,
            object_states,
            self._sizes(params),
            table.geometry,
            line_of,
            line_lanes,
            line_bounds,
            self._members(),
            target,
        )
        frame = self._frame = _Frame(points, s, r, (bounds, keys, who))
        self._past_end = (frame, target.tolist(), past_end.tolist())
        indices, lane_objects = table.indices, table.lanes
        headings = list(motion[4, :n])  # np.float64, as Vehicle.step leaves them
        positions = list(points[:n])
        self._moved = points, positions
        rows = zip(
            vehicles,
            params["is_idm_list"],
            positions,
            headings,
            motion[0, :n].tolist(),
            steering.tolist(),
            acceleration.tolist(),
            lanes_array.tolist(),
            strict=True,
        )
        for (
            vehicle,
            is_idm,
            vehicle_position,
            vehicle_heading,
            vehicle_speed,
            steer,
            accelerate,
            lane,
        ) in rows:
            if is_idm:
                vehicle.timer += dt
            # a row of this step's own array (the frame holds a copy)
            vehicle.position = vehicle_position
            vehicle.heading = vehicle_heading
            vehicle.speed = vehicle_speed
            vehicle.action = {"steering": steer, "acceleration": accelerate}
            vehicle.lane_index = indices[lane]
            vehicle.lane = lane_objects[lane]
        # the next act reads these headings (and their cos and sin) while the vehicles and objects
        # hold them
        self._headings = (headings, [o.heading for o in objects], motion)
        if first.size:
            self._collisions(frame.points, motion, first, second, dt)

    def _sizes(self, params: dict[str, Any]) -> np.ndarray:
        """The diagonals, half lengths and half widths [m] of the vehicles then the objects, (3,
        m)."""
        key = (params["size"], list(self.objects))
        if self._size_key is None or self._size_key[0] is not key[0] or self._size_key[1] != key[1]:
            size = key[0]
            if self.objects:
                size = np.concatenate(
                    [size, [[o.diagonal, o.LENGTH / 2, o.WIDTH / 2] for o in self.objects]]
                )
            self._size_key, self._size = key, size.T.copy()
        return self._size

    def _collisions(
        self,
        points: np.ndarray,
        motion: np.ndarray,
        first: np.ndarray,
        second: np.ndarray,
        dt: float,
    ) -> None:
        """Road.step's pairwise collision checks on the pairs (first, second) the pre-filter leaves.

        :param points: (m, 2) positions [m] of the vehicles then the objects
        :param motion: (5, m) as :func:`~mixedtraffic.sim.kernels.controls` reads it
        """
        vehicles, objects = self.vehicles, self.objects
        everyone = [*vehicles, *objects]
        results = polygons_intersecting(
            everyone, first, second, dt, (points, motion[2], motion[3], motion[0], self._size)
        )
        # others: nothing happens
        touching = [k for k, (now, soon, _) in enumerate(results) if now or soon]
        if not touching:
            return
        first_list, second_list = first.tolist(), second.tolist()
        self._collision_results = {
            (id(everyone[first_list[k]]), id(everyone[second_list[k]])): results[k]
            for k in touching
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


def reachable_side_lanes(
    road: Road, restricted: set[LaneIndex]
) -> tuple[np.ndarray, np.ndarray] | None:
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
        ok = (
            (np.abs(r) <= 2 * table.width[lane])
            & (s >= 0)
            & (s < table.length[lane] + table.vehicle_length[lane])
        )
        return (side >= 0) & ~table.forbidden[lane] & ok

    left, right = reachable(table.left[current]), reachable(table.right[current])
    if restricted:
        blocked = np.array([i in restricted for i in table.indices] + [False])
        right &= ~blocked[table.right[current]]
    return left, right

