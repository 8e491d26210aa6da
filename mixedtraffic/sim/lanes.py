"""The lanes of a road network as arrays, for :mod:`mixedtraffic.sim.fast_road`: :class:`LaneTable`.

Each lane is a row of :attr:`LaneTable.geometry` (the columns of
:data:`~mixedtraffic.sim.kernels.LANE_COLUMNS`), from which the compiled kernels of
:mod:`~mixedtraffic.sim.kernels` project every vehicle and object onto every lane with each
lane's own ``local_coordinates`` float operations (straight: ``s = (p - start) . direction``,
``r = (p - start) . direction_lateral``; sine: ``r -= amplitude * sin(pulsation * s + phase)``;
circular: ``s = turn * (phi - start_phase) * radius``, ``r = turn * (radius - |p - center|)``),
and find each lane's ``heading_at`` and ``RoadNetwork.get_closest_lane_index``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

from mixedtraffic.sim.kernels import LANE_COLUMNS

__all__ = ["LaneTable"]

_STRAIGHT, _SINE, _CIRCULAR = 0, 1, 2


class LaneTable:
    """The lanes of a road network as arrays, in the network's iteration order (lane ids).

    :attr:`geometry` holds one row per lane for the kernels; ``indices``, ``lanes``, ``id_of``
    (lane index -> id) and ``id_of_lane`` (``id(lane)`` -> id) map between ids and highway-env's
    lanes; ``left``/``right`` are the side lanes' ids (-1: none).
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
            kinds.append(
                {StraightLane: _STRAIGHT, SineLane: _SINE, CircularLane: _CIRCULAR}.get(
                    type(lane), -1
                )
            )
        self.kind = np.array(kinds, dtype=int)
        self.supported = bool(np.all(self.kind >= 0))
        n = len(self.lanes)
        self.start, self.direction, self.lateral = (
            np.zeros((n, 2)),
            np.zeros((n, 2)),
            np.zeros((n, 2)),
        )
        self.heading, self.amplitude, self.pulsation, self.phase = (np.zeros(n) for _ in range(4))
        self.center, self.radius = np.zeros((n, 2)), np.ones(n)
        self.start_phase, self.turn = np.zeros(n), np.ones(n, dtype=int)
        for k, lane in enumerate(self.lanes):
            if self.kind[k] in (_STRAIGHT, _SINE):
                self.start[k], self.direction[k] = lane.start, lane.direction
                self.lateral[k], self.heading[k] = lane.direction_lateral, lane.heading
            if self.kind[k] == _SINE:
                self.amplitude[k], self.pulsation[k], self.phase[k] = (
                    lane.amplitude,
                    lane.pulsation,
                    lane.phase,
                )
            if self.kind[k] == _CIRCULAR:
                self.center[k], self.radius[k] = lane.center, lane.radius
                self.start_phase[k], self.turn[k] = lane.start_phase, lane.direction
        self.length = np.array([float(lane.length) for lane in self.lanes])
        self.width = (
            np.array([float(lane.width_at(0.0)) for lane in self.lanes]) if n else np.zeros(0)
        )
        self.vehicle_length = np.array([float(lane.VEHICLE_LENGTH) for lane in self.lanes])
        self.forbidden = np.array([bool(getattr(lane, "forbidden", False)) for lane in self.lanes])
        self.speed_limit = np.array(
            [np.nan if lane.speed_limit is None else float(lane.speed_limit) for lane in self.lanes]
        )
        self.left = np.array(
            [self.id_of.get((f, t, i - 1), -1) for f, t, i in self.indices], dtype=int
        )
        self.right = np.array(
            [self.id_of.get((f, t, i + 1), -1) for f, t, i in self.indices], dtype=int
        )
        self.lane_count = sum(
            len(lanes) for to_dict in network.graph.values() for lanes in to_dict.values()
        )
        limited = ~np.isnan(self.speed_limit)
        self.end = self.length - self.vehicle_length / 2  # after_end threshold
        columns = {
            "kind": self.kind,
            "start_x": self.start[:, 0],
            "start_y": self.start[:, 1],
            "direction_x": self.direction[:, 0],
            "direction_y": self.direction[:, 1],
            "lateral_x": self.lateral[:, 0],
            "lateral_y": self.lateral[:, 1],
            "heading": self.heading,
            "amplitude": self.amplitude,
            "pulsation": self.pulsation,
            "phase": self.phase,
            "slope": self.amplitude * self.pulsation,
            "center_x": self.center[:, 0],
            "center_y": self.center[:, 1],
            "radius": self.radius,
            "start_phase": self.start_phase,
            "turn": self.turn,
            "length": self.length,
            "on_lateral": self.width / 2 + 1,
            "on_low": -self.vehicle_length,
            "on_high": self.length + self.vehicle_length,
            # np.clip(v, 0, limit) on limited lanes only
            "limit_low": np.where(limited, 0.0, -np.inf),
            "limit_high": np.where(limited, self.speed_limit, np.inf),
            "end": self.end,
        }
        self.geometry = np.zeros((n, len(LANE_COLUMNS)))
        """(L, len(LANE_COLUMNS)) the lane rows the kernels read."""
        for k, name in enumerate(LANE_COLUMNS):
            self.geometry[:, k] = columns[name]
