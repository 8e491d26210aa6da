"""The road: highway-env's Road with neighbour search along whole lane lines (paper §2–3).

IDM and MOBIL find a vehicle's leader and follower with ``Road.neighbour_vehicles``. In
highway-env that search covers only the queried lane *segment* (plus one car length past its
ends), so a leader just past a segment boundary (a→b, b→c, c→d in merge; 0→1, 1→2, 2→3 in
exit) is invisible: its follower accelerates into it, and a driver changing lane sees neither
its new leader nor its new follower. On our roads almost every HV–HV crash starts there.

:class:`MixedRoad` searches the queried lane's **lane line**: the straight segments that lie on
the same line (same direction, no lateral offset, same width), whichever segment each vehicle is
on. A vehicle counts when it is on one of those segments (``on_lane`` with highway-env's margin
of 1 m), and its longitudinal coordinate is measured on the queried segment, extended along the
line. Lanes that are not straight (the on-ramp, the off-ramp) and straight lanes with no partner
keep highway-env's search, unchanged.

``neighbour_search="segment"`` restores highway-env's own search (the blind spots included), for
a course that wants to show them. highway-env's ``neighbour_vehicles_connected_lanes`` switch is
not used: on these roads it pairs the merge lane with the wrong highway lane, and it scans every
connected lane for every vehicle.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork
from highway_env.vehicle.objects import Landmark

__all__ = ["NEIGHBOUR_SEARCHES", "MixedRoad", "NeighbourSearch", "lane_lines"]

NeighbourSearch = Literal["lane_line", "segment"]
NEIGHBOUR_SEARCHES: tuple[str, ...] = ("lane_line", "segment")

_TOLERANCE = 1e-6  # [m], [-] collinearity tolerance


def lane_lines(network: RoadNetwork) -> dict[LaneIndex, tuple[LaneIndex, ...]]:
    """The straight lanes of ``network`` grouped by the line they lie on.

    :return: for every straight lane that shares its line with at least one other straight lane,
        the indices of all lanes on that line (itself included), in the network's order
    """
    straight: list[tuple[LaneIndex, StraightLane]] = []
    for _from, to_dict in network.graph.items():
        for _to, lanes in to_dict.items():
            for _id, lane in enumerate(lanes):
                if type(lane) is StraightLane:
                    straight.append(((_from, _to, _id), lane))
    groups: list[list[tuple[LaneIndex, StraightLane]]] = []
    for index, lane in straight:
        for group in groups:
            other = group[0][1]
            offset = np.dot(
                np.asarray(lane.start) - np.asarray(other.start), other.direction_lateral
            )
            if (
                np.allclose(lane.direction, other.direction, rtol=0, atol=_TOLERANCE)
                and abs(offset) <= _TOLERANCE
                and abs(lane.width - other.width) <= _TOLERANCE
            ):
                group.append((index, lane))
                break
        else:
            groups.append([(index, lane)])
    lines: dict[LaneIndex, tuple[LaneIndex, ...]] = {}
    for group in groups:
        if len(group) > 1:
            members = tuple(index for index, _ in group)
            for index in members:
                lines[index] = members
    return lines


class MixedRoad(Road):
    """highway-env's Road whose neighbour search follows lane lines (see the module docstring).

    :param neighbour_search: "lane_line" (default) or "segment" (highway-env's own search)
    """

    def __init__(
        self, *args: Any, neighbour_search: NeighbourSearch = "lane_line", **kwargs: Any
    ) -> None:
        super().__init__(*args, **kwargs)
        if neighbour_search not in NEIGHBOUR_SEARCHES:
            raise ValueError(
                f"neighbour_search={neighbour_search!r} is unknown; choose one of "
                f"{list(NEIGHBOUR_SEARCHES)}"
            )
        self.neighbour_search: NeighbourSearch = neighbour_search
        self._lines_key: int | None = None
        self._lines: dict[LaneIndex, tuple[LaneIndex, ...]] = {}
        self._line_lanes: dict[LaneIndex, tuple[AbstractLane, ...]] = {}

    def lines(self) -> dict[LaneIndex, tuple[LaneIndex, ...]]:
        """Lane index -> the lanes on its lane line (:func:`lane_lines`); empty with
        ``neighbour_search="segment"``."""
        if self.neighbour_search != "lane_line" or self.neighbour_vehicles_connected_lanes:
            return {}
        total = sum(
            len(lanes) for to_dict in self.network.graph.values() for lanes in to_dict.values()
        )
        if self._lines_key != total:  # lanes were added: group again
            self._lines = lane_lines(self.network)
            get = self.network.get_lane
            self._line_lanes = {
                index: tuple(get(member) for member in members)
                for index, members in self._lines.items()
            }
            self._lines_key = total
        return self._lines

    def neighbour_vehicles(
        self, vehicle: Any, lane_index: LaneIndex | None = None
    ) -> tuple[Any | None, Any | None]:
        """The preceding and following vehicles of ``vehicle`` on the lane line of ``lane_index``.

        Same contract and tie order as ``Road.neighbour_vehicles``; only the set of vehicles
        searched differs (every segment of the lane line).
        """
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        line = self._line_lanes.get(lane_index) if self.lines() else None
        if line is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane = self.network.get_lane(lane_index)
        s = lane.local_coordinates(vehicle.position)[0]
        s_front = s_rear = None
        v_front = v_rear = None
        for v in self.vehicles + self.objects:
            if v is vehicle or isinstance(v, Landmark):
                continue
            if not any(segment.on_lane(v.position, margin=1) for segment in line):
                continue
            s_v = lane.local_coordinates(v.position)[0]
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front = s_v
                v_front = v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear = s_v
                v_rear = v
        return v_front, v_rear
