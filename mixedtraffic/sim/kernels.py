"""The compiled frame kernels of :mod:`mixedtraffic.sim.fast_road` (numba, structure of arrays).

Each kernel loops over plain float arrays with highway-env's float operations in highway-env's
order, so that a frame of 22 vehicles costs microseconds, not a millisecond of numpy calls on
22-element arrays:

- :func:`project`: every point's (longitudinal, lateral) coordinates [m] on every lane, as each
  lane's ``local_coordinates``;
- :func:`lane_index`: per lane, the points on it sorted by longitudinal coordinate (the
  neighbour index of :class:`~mixedtraffic.sim.frame._Frame`);
- :func:`after_end`: ``lane.after_end`` of every vehicle on its target lane;
- :func:`closest`: ``RoadNetwork.get_closest_lane_index`` for every vehicle;
- :func:`controls`: ``ControlledVehicle.steering_control`` and the longitudinal command
  (IDM for the drivers, ``speed_control`` for the others), and :func:`mobil`: MOBIL's lane
  change decision;
- :func:`kinematics`: ``Vehicle.clip_actions`` and ``Vehicle.step``'s bicycle model;
- :func:`frame` (:func:`project` and :func:`lane_index`) and :func:`advance` (kinematics, impacts,
  frame, closest lanes and collision pairs: one ``Road.step`` up to the polygon tests), one call
  each;
- :func:`collision_pairs`: the pairs that need highway-env's polygon test, and
  :func:`polygon_tests`: that test (see :mod:`~mixedtraffic.sim.collisions`).

The lanes are rows of ``geometry`` (:data:`LANE_COLUMNS`, built by
:class:`~mixedtraffic.sim.lanes.LaneTable`), the vehicles' constants rows of ``constants``
(:data:`VEHICLE_COLUMNS`, built by :func:`~mixedtraffic.sim.controllers.vehicle_params`).

Rounding: the arithmetic, ``sqrt``, ``sin`` and ``cos`` are those of numpy; ``asin``, ``atan``,
``tan``, ``atan2`` and ``pow`` are the C library's, which may differ from numpy's (SIMD) ones in
the last bit, so the fast path is not bit-identical to highway-env's (see the "Exactness"
paragraph of :mod:`mixedtraffic.sim.fast_road`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

__all__ = [
    "LANE_COLUMNS",
    "MARGIN",
    "VEHICLE_COLUMNS",
    "advance",
    "after_end",
    "closest",
    "collision_pairs",
    "controls",
    "frame",
    "kinematics",
    "lane_index",
    "mobil",
    "polygon_tests",
    "project",
    "separating_axes",
]

LANE_COLUMNS = (
    "kind",  # 0 straight, 1 sine, 2 circular
    "start_x",  # [m] straight and sine lanes
    "start_y",
    "direction_x",
    "direction_y",
    "lateral_x",
    "lateral_y",
    "heading",  # [rad]
    "amplitude",  # [m] sine lanes
    "pulsation",  # [1/m]
    "phase",  # [rad]
    "slope",  # amplitude * pulsation
    "center_x",  # [m] circular lanes
    "center_y",
    "radius",  # [m]
    "start_phase",  # [rad]
    "turn",  # +1 / -1
    "length",  # [m]
    "on_lateral",  # [m] on the lane (neighbour index): |r| <= width / 2 + 1
    "on_low",  # [m] and on_low <= s < on_high
    "on_high",
    "limit_low",  # [m/s] IDM's target speed clip (-inf, inf on unlimited lanes)
    "limit_high",
    "end",  # [m] after_end threshold: length - VEHICLE_LENGTH / 2
)
"""The columns of a lane geometry row, in order."""

VEHICLE_COLUMNS = (
    "kp_a",  # [1/s]
    "minus_kp_lateral",  # [1/s]
    "kp_heading",  # [1/s]
    "tau_pursuit",  # [s]
    "half_length",  # [m]
    "max_steering",  # [rad]
    "max_speed",  # [m/s]
    "min_speed",
    "acc_comfort",  # [m/s²] IDM COMFORT_ACC_MAX
    "delta",  # IDM exponent
    "distance_wanted",  # [m]
    "time_wanted",  # [s]
    "two_sqrt_ab",  # [m/s²] 2 sqrt(COMFORT_ACC_MAX * -COMFORT_ACC_MIN)
    "acc_max",  # [m/s²]
    "politeness",  # MOBIL
    "min_acc_gain",  # [m/s²] MOBIL LANE_CHANGE_MIN_ACC_GAIN
    "max_braking_imposed",  # [m/s²] MOBIL LANE_CHANGE_MAX_BRAKING_IMPOSED
    "object_gap",  # [m] OBJECT_GAP: extra standstill gap behind a road object (a lane's end)
    # TURN_IN: 1 = while changing lane, an object ahead in the current lane is not followed
    "turn_in",
    # GAP_CHECK: 1 = MOBIL needs centre distances above distance_wanted to both new neighbours
    "gap_check",
)
"""The columns of a vehicle constants row, in order."""

(
    _KIND, _START_X, _START_Y, _DIRECTION_X, _DIRECTION_Y, _LATERAL_X, _LATERAL_Y, _HEADING,
    _AMPLITUDE, _PULSATION, _PHASE, _SLOPE, _CENTER_X, _CENTER_Y, _RADIUS, _START_PHASE, _TURN,
    _LENGTH, _ON_LATERAL, _ON_LOW, _ON_HIGH, _LIMIT_LOW, _LIMIT_HIGH, _END,
) = range(len(LANE_COLUMNS))  # fmt: skip
(
    _KP_A, _MINUS_KP_LATERAL, _KP_HEADING, _TAU_PURSUIT, _HALF_LENGTH, _MAX_STEERING, _MAX_SPEED,
    _MIN_SPEED, _ACC_COMFORT, _DELTA, _DISTANCE_WANTED, _TIME_WANTED, _TWO_SQRT_AB, _ACC_MAX,
    _POLITENESS, _MIN_ACC_GAIN, _MAX_BRAKING_IMPOSED, _OBJECT_GAP, _TURN_IN,
    _GAP_CHECK,
) = range(len(VEHICLE_COLUMNS))  # fmt: skip
_CURRENT, _OWN = 0, 1  # rows of ``lanes``
_SPEED, _TARGET_SPEED, _COS, _SIN, _HEADING_ROW = 0, 1, 2, 3, 4  # rows of ``motion``
_SINE, _CIRCULAR = 1.0, 2.0

MARGIN = 1e-6
"""[m] Separation beyond which a pair is skipped without the polygon test."""

_F = TypeVar("_F", bound=Callable[..., Any])


def _jit(function: _F) -> _F:
    """``numba.njit(cache=True, nogil=True)``, typed as the function it compiles."""
    return cast(_F, numba.njit(cache=True, nogil=True)(function))


@_jit
def _wrap_to_pi(x: float) -> float:
    """highway_env.utils.wrap_to_pi [rad]."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi


@_jit
def _not_zero(x: float) -> float:
    """highway_env.utils.not_zero (eps 1e-2)."""
    if abs(x) > 1e-2:
        return x
    return 1e-2 if x >= 0 else -1e-2


@_jit
def _heading_at(geometry: np.ndarray, lane: int, s: float) -> float:
    """The lane's ``heading_at(s)`` [rad]."""
    row = geometry[lane]
    kind = row[_KIND]
    if kind == _SINE:
        return row[_HEADING] + math.atan(row[_SLOPE] * math.cos(row[_PULSATION] * s + row[_PHASE]))
    if kind == _CIRCULAR:
        phi = row[_TURN] * s / row[_RADIUS] + row[_START_PHASE]
        return phi + np.pi / 2 * row[_TURN]
    return row[_HEADING]


@_jit
def project(points: np.ndarray, geometry: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every point's (s, r) [m] on every lane, as ``lane.local_coordinates``: (L, m) each.

    :param points: (m, 2) positions [m]
    :param geometry: (L, len(LANE_COLUMNS)) lane rows
    """
    lanes, m = geometry.shape[0], points.shape[0]
    s, r = np.empty((lanes, m)), np.empty((lanes, m))
    for lane in range(lanes):
        row = geometry[lane]
        kind = row[_KIND]
        for k in range(m):
            x, y = points[k, 0], points[k, 1]
            if kind == _CIRCULAR:
                dx, dy = x - row[_CENTER_X], y - row[_CENTER_Y]
                start = row[_START_PHASE]
                phi = start + _wrap_to_pi(math.atan2(dy, dx) - start)
                s[lane, k] = row[_TURN] * (phi - start) * row[_RADIUS]
                r[lane, k] = row[_TURN] * (row[_RADIUS] - math.sqrt(dx * dx + dy * dy))
            else:
                dx, dy = x - row[_START_X], y - row[_START_Y]
                longitudinal = dx * row[_DIRECTION_X] + dy * row[_DIRECTION_Y]
                lateral = dx * row[_LATERAL_X] + dy * row[_LATERAL_Y]
                if kind == _SINE:
                    lateral = lateral - row[_AMPLITUDE] * math.sin(
                        row[_PULSATION] * longitudinal + row[_PHASE]
                    )
                s[lane, k] = longitudinal
                r[lane, k] = lateral
    return s, r


@_jit
def lane_index(
    s: np.ndarray,
    r: np.ndarray,
    geometry: np.ndarray,
    line_of: np.ndarray,
    line_lanes: np.ndarray,
    line_bounds: np.ndarray,
    members: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per lane, the columns on it sorted by s (ties: the later column first), as highway-env
    searches.

    A column is on a lane if ``|r| <= on_lateral`` and ``on_low <= s < on_high``; on a lane of a
    lane line, if it is on any lane of that line.

    :param line_of: (L,) each lane's line (-1: none)
    :param line_lanes: the lane ids of each line, concatenated; line g is
        ``line_lanes[line_bounds[g]:line_bounds[g + 1]]``
    :param members: (m,) which columns may be neighbours (landmarks may not)
    :return: ``bounds`` (L + 1,), then the members' s [m] and columns, lane by lane:
        lane l's are at ``bounds[l]:bounds[l + 1]``
    """
    lanes, m = s.shape
    on = np.zeros((lanes, m), dtype=np.bool_)
    for lane in range(lanes):
        row = geometry[lane]
        for k in range(m):
            on[lane, k] = members[k] and (
                abs(r[lane, k]) <= row[_ON_LATERAL]
                and s[lane, k] >= row[_ON_LOW]
                and s[lane, k] < row[_ON_HIGH]
            )
    lines = line_bounds.shape[0] - 1
    on_line = np.zeros((max(lines, 0), m), dtype=np.bool_)
    for g in range(lines):
        for q in range(line_bounds[g], line_bounds[g + 1]):
            for k in range(m):
                on_line[g, k] |= on[line_lanes[q], k]
    bounds = np.zeros(lanes + 1, dtype=np.int64)
    for lane in range(lanes):
        g = line_of[lane]
        count = 0
        for k in range(m):
            if on_line[g, k] if g >= 0 else on[lane, k]:
                count += 1
        bounds[lane + 1] = bounds[lane] + count
    keys, who = np.empty(bounds[lanes]), np.empty(bounds[lanes], dtype=np.int64)
    for lane in range(lanes):
        g, lo = line_of[lane], bounds[lane]
        end = lo
        for k in range(m - 1, -1, -1):  # later columns first: the stable insertion keeps them first
            if not (on_line[g, k] if g >= 0 else on[lane, k]):
                continue
            key = s[lane, k]
            at = end
            while at > lo and keys[at - 1] > key:
                keys[at], who[at] = keys[at - 1], who[at - 1]
                at -= 1
            keys[at], who[at] = key, k
            end += 1
    return bounds, keys, who


@_jit
def _front(
    bounds: np.ndarray, keys: np.ndarray, who: np.ndarray, lane: int, s: float, ego: int
) -> int:
    """The front neighbour (column, -1 if none) of ``ego`` at ``s`` on ``lane``, as
    Road.neighbour_vehicles."""
    lo, hi = bounds[lane], bounds[lane + 1]
    while lo < hi:  # bisect_left
        mid = (lo + hi) // 2
        if keys[mid] < s:
            lo = mid + 1
        else:
            hi = mid
    hi = bounds[lane + 1]
    if lo < hi and who[lo] == ego:
        lo += 1
    return who[lo] if lo < hi else -1


@_jit
def after_end(s: np.ndarray, geometry: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """The columns k past the end of ``lane[k]`` (``lane.after_end``: s > length - VEHICLE_LENGTH /
    2)."""
    past = np.empty(lane.shape[0], dtype=np.int64)
    count = 0
    for k in range(lane.shape[0]):
        if s[lane[k], k] > geometry[lane[k], _END]:
            past[count] = k
            count += 1
    return past[:count]


@_jit
def closest(s: np.ndarray, r: np.ndarray, heading: np.ndarray, geometry: np.ndarray) -> np.ndarray:
    """``RoadNetwork.get_closest_lane_index`` of the first ``len(heading)`` columns: lane ids.

    The lane with the least ``|r| + max(s - length, 0) + max(-s, 0) + |wrap(heading -
    heading_at(s))|``, the first one on ties.
    """
    lanes, n = s.shape[0], heading.shape[0]
    out = np.zeros(n, dtype=np.int64)
    for k in range(n):
        best = np.inf
        for lane in range(lanes):
            if lane > 0 and abs(r[lane, k]) >= best:  # the other terms are >= 0: not closer
                continue
            at = s[lane, k]
            angle = abs(_wrap_to_pi(heading[k] - _heading_at(geometry, lane, at)))
            distance = (
                abs(r[lane, k]) + max(at - geometry[lane, _LENGTH], 0.0) + max(0 - at, 0.0) + angle
            )
            if lane == 0 or distance < best:
                best, out[k] = distance, lane
    return out


@_jit
def _idm(
    s: np.ndarray,
    geometry: np.ndarray,
    row: np.ndarray,
    lanes: np.ndarray,
    motion: np.ndarray,
    e: int,
    f: int,
    extra: float = 0.0,
) -> float:
    """IDMVehicle.acceleration of column e behind column f (-1: none) [m/s²], on e's own lane.

    :param row: the constants of the vehicle that evaluates it (MOBIL evaluates its neighbours)
    :param extra: added to the desired gap d* [m]
    """
    lane = lanes[_OWN, e]
    wanted = motion[_TARGET_SPEED, e]
    low, high = geometry[lane, _LIMIT_LOW], geometry[lane, _LIMIT_HIGH]
    if low > wanted:  # np.clip(target_speed, 0, speed_limit) on limited lanes
        wanted = low
    if high < wanted:
        wanted = high
    wanted = abs(wanted)
    if not wanted > 1e-2:  # abs(not_zero(wanted))
        wanted = 1e-2
    v = motion[_SPEED, e]
    comfort = row[_ACC_COMFORT]
    acceleration = comfort * (1 - ((0.0 if v < 0 else v) / wanted) ** row[_DELTA])
    if f >= 0:
        gap = _not_zero(s[lane, f] - s[lane, e])
        ce, se, vf = motion[_COS, e], motion[_SIN, e], motion[_SPEED, f]
        # np.dot(v_e - v_f, d_e)
        dv = (v * ce - vf * motion[_COS, f]) * ce + (v * se - vf * motion[_SIN, f]) * se
        d_star = row[_DISTANCE_WANTED] + extra + v * row[_TIME_WANTED] + v * dv / row[_TWO_SQRT_AB]
        ratio = d_star / gap
        acceleration = acceleration - comfort * (ratio * ratio)
    return acceleration


@_jit
def controls(
    s: np.ndarray,
    r: np.ndarray,
    geometry: np.ndarray,
    constants: np.ndarray,
    is_idm: np.ndarray,
    crashed: np.ndarray,
    target: np.ndarray,
    lanes: np.ndarray,
    motion: np.ndarray,
    bounds: np.ndarray,
    keys: np.ndarray,
    who: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every vehicle's steering [rad] and acceleration [m/s²] command, as its ``act``.

    Steering: ``ControlledVehicle.steering_control`` towards the target lane, clipped to
    ``MAX_STEERING_ANGLE``. Acceleration: for ``is_idm`` vehicles not ``crashed``,
    ``IDMVehicle.act``'s (IDM behind the front vehicle of the current lane, the smaller with the
    target lane's while changing lane, clipped to ``ACC_MAX``); for the others
    ``KP_A (target_speed - speed)``. Behind a road object (a column past the vehicles: a lane's end)
    the desired gap grows by the vehicle's ``object_gap``, and with ``turn_in`` set a vehicle
    changing lane follows only the target lane's front vehicle when its current lane's is an object
    (the waiting mission driver, :class:`~mixedtraffic.traffic.scenarios.MissionDriver`; 0 for every
    other vehicle).

    :param target: (n,) lane ids of ``target_lane_index``
    :param lanes: (2, n) rows: lane ids of ``lane_index``, and of the ``lane`` objects (IDM's gaps
        and speed limits)
    :param motion: (5, m) rows, of the vehicles then the objects: speeds [m/s], target speeds
        [m/s] (objects: unused), cos and sin of the headings, headings [rad]
    :param bounds: the lane index of :func:`lane_index`, with ``keys`` and ``who``
    """
    n = target.shape[0]
    steering, acceleration = np.empty(n), np.empty(n)
    quarter = np.pi / 4
    for k in range(n):
        row, t, v = constants[k], target[k], motion[_SPEED, k]
        future = _heading_at(geometry, t, s[t, k] + v * row[_TAU_PURSUIT])
        nonzero = _not_zero(v)
        command = row[_MINUS_KP_LATERAL] * r[t, k] / nonzero
        command = min(max(command, -1.0), 1.0)
        heading_command = min(max(math.asin(command), -quarter), quarter)
        rate = row[_KP_HEADING] * _wrap_to_pi(future + heading_command - motion[_HEADING_ROW, k])
        slip = min(max(row[_HALF_LENGTH] / nonzero * rate, -1.0), 1.0)
        angle = math.atan(2 * math.tan(math.asin(slip)))
        limit = row[_MAX_STEERING]
        if -limit > angle:  # np.clip: a NaN stays
            angle = -limit
        if limit < angle:
            angle = limit
        steering[k] = angle
        if not is_idm[k] or crashed[k]:
            acceleration[k] = row[_KP_A] * (motion[_TARGET_SPEED, k] - v)
            continue
        lane = lanes[_CURRENT, k]
        front = _front(bounds, keys, who, lane, s[lane, k], k)
        a = _idm(s, geometry, row, lanes, motion, k, front, row[_OBJECT_GAP] if front >= n else 0.0)
        if lane != t:
            target_front = _front(bounds, keys, who, t, s[t, k], k)
            on_target = _idm(
                s,
                geometry,
                row,
                lanes,
                motion,
                k,
                target_front,
                row[_OBJECT_GAP] if target_front >= n else 0.0,
            )
            # turning out: the object is left behind
            if on_target < a or (front >= n and row[_TURN_IN] > 0):
                a = on_target
        limit = row[_ACC_MAX]
        if -limit > a:
            a = -limit
        if limit < a:
            a = limit
        acceleration[k] = a
    return steering, acceleration


@_jit
def _rear(bounds: np.ndarray, keys: np.ndarray, who: np.ndarray, lane: int, s: float) -> int:
    """The rear neighbour (column, -1 if none) of a point at ``s`` on ``lane``: the largest s' <
    s."""
    lo, hi = bounds[lane], bounds[lane + 1]
    first = lo
    while lo < hi:  # bisect_left
        mid = (lo + hi) // 2
        if keys[mid] < s:
            lo = mid + 1
        else:
            hi = mid
    return who[lo - 1] if lo > first else -1


@_jit
def mobil(
    s: np.ndarray,
    geometry: np.ndarray,
    constants: np.ndarray,
    lanes: np.ndarray,
    motion: np.ndarray,
    bounds: np.ndarray,
    keys: np.ndarray,
    who: np.ndarray,
    e: int,
    side: int,
    on_route: bool,
) -> bool:
    """IDMVehicle.mobil of vehicle e towards lane ``side``, its route's direction already checked.

    With ``gap_check`` set, the centre distances to the new leader and follower along ``side``
    must exceed ``distance_wanted``, and e's own braking behind the new leader must stay within
    ``LANE_CHANGE_MAX_BRAKING_IMPOSED`` (HumanDriver.gaps_clear). The new follower must not brake
    harder than ``LANE_CHANGE_MAX_BRAKING_IMPOSED``; then, on a
    route, neither must e itself; else the acceleration gain of e plus ``POLITENESS`` times its
    old and new followers' must reach ``LANE_CHANGE_MIN_ACC_GAIN``. Every acceleration is IDM with
    e's constants; a follower that is not a vehicle (none, or an object) accelerates by 0.

    :param lanes: (2, n) and ``motion`` (5, m): as :func:`controls`
    """
    n, row = lanes.shape[1], constants[e]
    at, current = s[side, e], lanes[_CURRENT, e]
    new_preceding, new_following = (
        _front(bounds, keys, who, side, at, e),
        _rear(bounds, keys, who, side, at),
    )
    if row[_GAP_CHECK] > 0:  # HumanDriver.gaps_clear
        if new_preceding >= 0 and not s[side, new_preceding] - at > row[_DISTANCE_WANTED]:
            return False
        if new_following >= 0 and not at - s[side, new_following] > row[_DISTANCE_WANTED]:
            return False
    new_following_a = new_following_pred_a = 0.0
    if 0 <= new_following < n:
        new_following_a = _idm(s, geometry, row, lanes, motion, new_following, new_preceding)
        new_following_pred_a = _idm(s, geometry, row, lanes, motion, new_following, e)
    if new_following_pred_a < -row[_MAX_BRAKING_IMPOSED]:
        return False
    at = s[current, e]
    old_preceding, old_following = (
        _front(bounds, keys, who, current, at, e),
        _rear(bounds, keys, who, current, at),
    )
    self_pred_a = _idm(s, geometry, row, lanes, motion, e, new_preceding)
    if row[_GAP_CHECK] > 0 and self_pred_a < -row[_MAX_BRAKING_IMPOSED]:  # HumanDriver.gaps_clear
        return False
    if on_route:
        return not self_pred_a < -row[_MAX_BRAKING_IMPOSED]
    self_a = _idm(s, geometry, row, lanes, motion, e, old_preceding)
    old_following_a = old_following_pred_a = 0.0
    if 0 <= old_following < n:
        old_following_a = _idm(s, geometry, row, lanes, motion, old_following, e)
        old_following_pred_a = _idm(s, geometry, row, lanes, motion, old_following, old_preceding)
    jerk = (
        self_pred_a
        - self_a
        + row[_POLITENESS]
        * (new_following_pred_a - new_following_a + old_following_pred_a - old_following_a)
    )
    return not jerk < row[_MIN_ACC_GAIN]


@_jit
def kinematics(
    position: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    steering: np.ndarray,
    acceleration: np.ndarray,
    crashed: np.ndarray,
    constants: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``Vehicle.clip_actions`` then ``Vehicle.step``'s bicycle model, in place on the commands.

    :param position: (n, 2) [m]; ``steering`` [rad] and ``acceleration`` [m/s²] are clipped in place
    :return: the new positions (n, 2) [m], headings [rad] and speeds [m/s]
    """
    n = heading.shape[0]
    new_position, new_heading, new_speed = np.empty((n, 2)), np.empty(n), np.empty(n)
    for k in range(n):
        row, v = constants[k], speed[k]
        if crashed[k]:
            steering[k], acceleration[k] = 0.0, -1.0 * v
        if v > row[_MAX_SPEED]:
            cap = 1.0 * (row[_MAX_SPEED] - v)
            if cap < acceleration[k]:
                acceleration[k] = cap
        elif v < row[_MIN_SPEED]:
            floor = 1.0 * (row[_MIN_SPEED] - v)
            if floor > acceleration[k]:
                acceleration[k] = floor
        beta = math.atan(1 / 2 * math.tan(steering[k]))
        angle = heading[k] + beta
        new_position[k, 0] = position[k, 0] + v * math.cos(angle) * dt
        new_position[k, 1] = position[k, 1] + v * math.sin(angle) * dt
        new_heading[k] = heading[k] + v * math.sin(beta) / row[_HALF_LENGTH] * dt
        new_speed[k] = v + acceleration[k] * dt
    return new_position, new_heading, new_speed


@_jit
def collision_pairs(
    points: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    size: np.ndarray,
    n: int,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (first, second), first < second, first a vehicle, that need the polygon test.

    In Road.step's order (by first, then second). A sort and sweep on x finds the pairs within a
    radius above any pair's pre-check radius; of those, the ones highway-env's spherical
    pre-check keeps (same operations: a pair it keeps may get an impact) and that the exact
    early-out on the first rectangle's two axes does not remove (see
    :mod:`~mixedtraffic.sim.collisions`).

    :param points: (m, 2) positions [m] of the vehicles then the objects
    :param heading: (m,) headings [rad]
    :param speed: (m,) speeds [m/s]
    :param size: (3, m) rows: diagonal, half length, half width [m]
    :param n: number of vehicles (the first n entries)
    """
    m = points.shape[0]
    if m < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    top_speed = 0.0
    for k in range(m):
        top_speed = max(top_speed, speed[k])
    reach = (size[0].max() + top_speed * dt) * (1 + 1e-9) + 1e-9
    order = np.argsort(points[:, 0], kind="mergesort")
    keys, count = np.empty(m * (m - 1) // 2, dtype=np.int64), 0
    for p in range(m):
        a = order[p]
        for q in range(p + 1, m):
            b = order[q]
            if points[b, 0] - points[a, 0] > reach:
                break
            i, j = min(a, b), max(a, b)
            if i < n:  # objects never test each other
                keys[count] = i * m + j
                count += 1
    pairs = np.sort(keys[:count])
    first, second = np.empty(len(pairs), dtype=np.int64), np.empty(len(pairs), dtype=np.int64)
    kept = 0
    for key in pairs:
        a, b = key // m, key % m
        ex, ey = points[b, 0] - points[a, 0], points[b, 1] - points[a, 1]
        if math.sqrt(ex * ex + ey * ey) > (size[0, a] + size[0, b]) / 2 + speed[a] * dt:
            continue
        ca, sa, cb, sb = (
            math.cos(heading[a]),
            math.sin(heading[a]),
            math.cos(heading[b]),
            math.sin(heading[b]),
        )
        sin_d, cos_d = abs(sb * ca - cb * sa), abs(cb * ca + sb * sa)  # relative heading
        lb, wb = size[1, b], size[2, b]
        rx, ry = (speed[a] * ca - speed[b] * cb) * dt, (speed[a] * sa - speed[b] * sb) * dt
        if (
            abs(ex * ca + ey * sa) - abs(rx * ca + ry * sa) - size[1, a] - (lb * cos_d + wb * sin_d)
            > MARGIN
        ):
            continue
        if (
            abs(ey * ca - ex * sa) - abs(ry * ca - rx * sa) - size[2, a] - (lb * sin_d + wb * cos_d)
            > MARGIN
        ):
            continue
        first[kept], second[kept] = a, b
        kept += 1
    return first[:kept], second[:kept]


@_jit
def _corners(
    points: np.ndarray, cos: np.ndarray, sin: np.ndarray, size: np.ndarray, k: int
) -> np.ndarray:
    """The 4 corners (2, 4) [m] of ``RoadObject.polygon()`` of column k: rotated outline plus
    position."""
    half_length, half_width = size[1, k], size[2, k]
    c, s = cos[k], sin[k]
    corners = np.empty((2, 4))
    for q, (ox, oy) in enumerate(
        (
            (-half_length, -half_width),
            (-half_length, half_width),
            (half_length, half_width),
            (half_length, -half_width),
        )
    ):
        corners[0, q] = c * ox + -s * oy + points[k, 0]
        corners[1, q] = s * ox + c * oy + points[k, 1]
    return corners


@_jit
def polygon_tests(
    points: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    speed: np.ndarray,
    size: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_is_colliding``'s polygon test (``are_polygons_intersecting``) of each pair (first,
    second).

    On the rectangles of ``RoadObject.polygon`` displaced by ``velocity * dt``: the separating-axis
    test on the 8 edge normals, in highway-env's order.

    :param points: (m, 2) positions [m]; ``cos``, ``sin``: of the headings; ``speed`` [m/s]
    :param size: (3, m) rows: diagonal, half length, half width [m]
    :return: whether each pair intersects, whether it will within ``dt``, and the translation
        (k, 2) [m] that separates it (meaningful where it will)
    """
    pairs = first.shape[0]
    intersecting, will_intersect = np.ones(pairs, dtype=np.bool_), np.ones(pairs, dtype=np.bool_)
    translation = np.zeros((pairs, 2))
    for p in range(pairs):
        i, j = first[p], second[p]
        a, b = _corners(points, cos, sin, size, i), _corners(points, cos, sin, size, j)
        rvx = speed[i] * cos[i] * dt - speed[j] * cos[j] * dt  # velocity * dt, as a difference
        rvy = speed[i] * sin[i] * dt - speed[j] * sin[j] * dt
        intersecting[p], will_intersect[p], translation[p, 0], translation[p, 1] = separating_axes(
            a, b, rvx, rvy
        )
    return intersecting, will_intersect, translation


@_jit
def separating_axes(
    a: np.ndarray, b: np.ndarray, rvx: float, rvy: float
) -> tuple[bool, bool, float, float]:
    """``highway_env.utils.are_polygons_intersecting`` on two rectangles, in highway-env's order.

    :param a: the first rectangle's 4 corners (2, 4) [m], ``b`` the second's
    :param rvx: x of the first's displacement minus the second's over the frame [m]; ``rvy``: y
    :return: whether they intersect, whether they will, and the translation (x, y) [m] that
        separates them (0, 0 unless they will)
    """
    intersecting = will_intersect = True
    min_distance, axis_x, axis_y = np.inf, 0.0, 0.0
    for polygon in (a, b):
        for q in range(4):
            following = (q + 1) % 4
            nx, ny = -polygon[1, following] + polygon[1, q], polygon[0, following] - polygon[0, q]
            norm = math.sqrt(nx * nx + ny * ny)
            nx, ny = nx / norm, ny / norm
            min_a = max_a = a[0, 0] * nx + a[1, 0] * ny
            min_b = max_b = b[0, 0] * nx + b[1, 0] * ny
            for corner in range(1, 4):
                projected = a[0, corner] * nx + a[1, corner] * ny
                min_a, max_a = min(min_a, projected), max(max_a, projected)
                projected = b[0, corner] * nx + b[1, corner] * ny
                min_b, max_b = min(min_b, projected), max(max_b, projected)
            if (min_b - max_a if min_a < min_b else min_a - max_b) > 0:
                intersecting = False
            velocity_projection = nx * rvx + ny * rvy
            if velocity_projection < 0:
                min_a += velocity_projection
            else:
                max_a += velocity_projection
            distance = min_b - max_a if min_a < min_b else min_a - max_b
            if distance > 0:
                will_intersect = False
            if not intersecting and not will_intersect:
                return False, False, 0.0, 0.0
            if abs(distance) < min_distance:
                min_distance = abs(distance)
                dx = (((a[0, 0] + a[0, 1]) + a[0, 2]) + a[0, 3]) / 4 - (
                    ((b[0, 0] + b[0, 1]) + b[0, 2]) + b[0, 3]
                ) / 4
                dy = (((a[1, 0] + a[1, 1]) + a[1, 2]) + a[1, 3]) / 4 - (
                    ((b[1, 0] + b[1, 1]) + b[1, 2]) + b[1, 3]
                ) / 4
                axis_x, axis_y = (nx, ny) if dx * nx + dy * ny > 0 else (-nx, -ny)
    if not will_intersect:
        return intersecting, False, 0.0, 0.0
    return intersecting, True, min_distance * axis_x, min_distance * axis_y


@_jit
def frame(
    points: np.ndarray,
    geometry: np.ndarray,
    line_of: np.ndarray,
    line_lanes: np.ndarray,
    line_bounds: np.ndarray,
    members: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`project` then :func:`lane_index` of ``points``: s, r (L, m) [m], then the lane
    index."""
    s, r = project(points, geometry)
    bounds, keys, who = lane_index(s, r, geometry, line_of, line_lanes, line_bounds, members)
    return s, r, bounds, keys, who


@_jit
def advance(
    position: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    steering: np.ndarray,
    acceleration: np.ndarray,
    crashed: np.ndarray,
    constants: np.ndarray,
    dt: float,
    impact: np.ndarray,
    objects: np.ndarray,
    size: np.ndarray,
    geometry: np.ndarray,
    line_of: np.ndarray,
    line_lanes: np.ndarray,
    line_bounds: np.ndarray,
    members: np.ndarray,
    target: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """One ``Road.step`` of the vehicles up to the polygon tests: :func:`kinematics`, the impacts,
    the new :func:`frame`, the :func:`closest` lanes and the :func:`collision_pairs`; and, for the
    next ``act``, :func:`after_end` on the lanes ``target`` (n,).

    :param impact: (n, 2) the impacts [m] the vehicles take this step (zeros for none)
    :param objects: (o, 4) the objects' positions [m], headings [rad] and speeds [m/s], after the
        vehicles' in the frame
    :param size: (3, m) diagonals, half lengths, half widths [m] of the vehicles then the objects
    :return: of the vehicles then the objects: positions (m, 2) [m], and ``motion`` (5, m) as
        :func:`controls` reads it (speeds [m/s], zeros, cos and sin of the headings, headings
        [rad]); the frame's s, r and lane index; the vehicles' closest lanes; the collision pairs;
        the columns past the end of their ``target`` lane
    """
    n, o = heading.shape[0], objects.shape[0]
    moved, new_heading, new_speed = kinematics(
        position, heading, speed, steering, acceleration, crashed, constants, dt
    )
    points, motion = np.empty((n + o, 2)), np.zeros((5, n + o))
    for k in range(n):
        points[k, 0], points[k, 1] = moved[k, 0] + impact[k, 0], moved[k, 1] + impact[k, 1]
        motion[_SPEED, k], motion[_HEADING_ROW, k] = new_speed[k], new_heading[k]
    for k in range(o):
        points[n + k, 0], points[n + k, 1] = objects[k, 0], objects[k, 1]
        motion[_SPEED, n + k], motion[_HEADING_ROW, n + k] = objects[k, 3], objects[k, 2]
    for k in range(n + o):
        motion[_COS, k], motion[_SIN, k] = (
            math.cos(motion[_HEADING_ROW, k]),
            math.sin(motion[_HEADING_ROW, k]),
        )
    s, r, bounds, keys, who = frame(points, geometry, line_of, line_lanes, line_bounds, members)
    lanes = closest(s, r, new_heading, geometry)
    first, second = collision_pairs(points, motion[_HEADING_ROW], motion[_SPEED], size, n, dt)
    return (
        points,
        motion,
        s,
        r,
        bounds,
        keys,
        who,
        lanes,
        first,
        second,
        after_end(s, geometry, target),
    )
