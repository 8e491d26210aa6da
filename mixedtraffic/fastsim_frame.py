"""One frame's lane projection and neighbour index, for :mod:`mixedtraffic.fastsim`.

:class:`_Frame` holds the projection of all vehicles and objects onto every lane at one set of
positions, and per lane the members (within ``|r| <= width / 2 + 1`` and
``-VEHICLE_LENGTH <= s < length + VEHICLE_LENGTH``) sorted by longitudinal coordinate, so that a
front or rear neighbour is a binary search. :class:`_ActState` is what the vehicles' own decisions
read from that frame while :class:`~mixedtraffic.fastsim.FastRoad` acts.

With lane lines (:mod:`mixedtraffic.road`), a lane's index holds every vehicle that is on any
segment of its line, each at its coordinate on that lane, as ``MixedRoad.neighbour_vehicles``
searches.
"""

from __future__ import annotations

import bisect
from typing import Any, NamedTuple

import numpy as np
from highway_env.road.road import LaneIndex

from mixedtraffic.fastsim_lanes import LaneTable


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


class _Frame:
    """The projection of all vehicles and objects at one set of positions, and its lane index."""

    def __init__(
        self,
        table: LaneTable,
        points: np.ndarray,
        members: np.ndarray | None,
        lines: list[np.ndarray] | None = None,
    ) -> None:
        """
        :param members: which columns may be neighbours (None: all)
        :param lines: lane ids of each lane line; a lane's index then holds the vehicles on any
            lane of its line (None: each lane holds its own)
        """
        self.points = points.copy()
        self.s, self.r, self.wave = table.project_waves(points)
        on = (np.abs(self.r) <= table.on_lateral) & (self.s >= table.on_low) & (self.s < table.on_high)
        if lines:
            grouped = on.copy()
            for line in lines:
                grouped[line] = on[line].any(axis=0)
            on = grouped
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

