"""The lanes of a road network as arrays, for :mod:`mixedtraffic.fastsim`: :class:`LaneTable`.

Every vehicle and object is projected onto every lane in one array operation, with each lane's own
``local_coordinates`` float operations (straight: ``s = (p - start) . direction``,
``r = (p - start) . direction_lateral``; sine: ``r -= amplitude * sin(pulsation * s + phase)``;
circular: ``s = turn * (phi - start_phase) * radius``, ``r = turn * (radius - |p - center|)``).
The same table gives each lane's ``heading_at`` and ``RoadNetwork.get_closest_lane_index`` for all
vehicles at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["LaneTable"]

_STRAIGHT, _SINE, _CIRCULAR = 0, 1, 2


def _wrap_to_pi(x: np.ndarray) -> np.ndarray:
    """highway_env.utils.wrap_to_pi, elementwise [rad]."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi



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

