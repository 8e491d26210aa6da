"""One frame's lane projection and neighbour index, for :mod:`mixedtraffic.sim.fast_road`.

:class:`_Frame` holds the projection of all vehicles and objects onto every lane at one set of
positions, and per lane the members (within ``|r| <= width / 2 + 1`` and
``-VEHICLE_LENGTH <= s < length + VEHICLE_LENGTH``) sorted by longitudinal coordinate, so that a
front or rear neighbour is a binary search; both come from the compiled kernels of
:mod:`~mixedtraffic.sim.kernels` (the Python-side decisions read the lane index as lists,
made on first use). :class:`_ActState` is what the vehicles' own decisions read from that frame
while :class:`~mixedtraffic.sim.fast_road.FastRoad` acts.

With lane lines (:mod:`mixedtraffic.traffic.road`), a lane's index holds every vehicle that is on
any
segment of its line, each at its coordinate on that lane, as ``MixedRoad.neighbour_vehicles``
searches.
"""

from __future__ import annotations

import bisect
from typing import Any, NamedTuple

import numpy as np
from highway_env.road.road import LaneIndex

from mixedtraffic.sim.kernels import frame
from mixedtraffic.sim.lanes import LaneTable


class _ActState(NamedTuple):
    """What the vehicles' own decisions read from FastRoad while it acts (positions frozen)."""

    columns: dict[int, int]  # id(vehicle or object) -> column
    vehicles: int  # the first columns are vehicles, then objects
    cos: list[float]  # cos(heading) per column
    sin: list[float]
    lane_ids: dict[int, int]  # id(lane) -> lane id
    lane_of_index: dict[LaneIndex, int]  # lane index -> lane id
    frame_lanes: list[Any]  # lane id -> lane
    frame: _Frame
    kernel: tuple[
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
    ]
    """s, geometry, constants, lanes, motion and the lane index, as kernels.mobil reads them"""


class _Frame:
    """The projection of all vehicles and objects at one set of positions, and its lane index."""

    def __init__(
        self,
        points: np.ndarray,
        s: np.ndarray,
        r: np.ndarray,
        index: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        """
        :param points: (m, 2) the positions [m] (the frame keeps a copy)
        :param s: (L, m) longitudinal coordinates [m] on every lane
        :param r: (L, m) lateral coordinates [m]
        :param index: bounds (L + 1,), then the members' s [m] and columns, per lane sorted by s
            (ties: later first), as :func:`~mixedtraffic.sim.kernels.lane_index` gives them
        """
        self.points, self.s, self.r, self.index = points.copy(), s, r, index
        self._lists: tuple[list[float], list[int], list[int]] | None = None

    @classmethod
    def at(
        cls,
        table: LaneTable,
        points: np.ndarray,
        members: np.ndarray,
        lines: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> _Frame:
        """The frame of ``points``.

        :param members: (m,) which columns may be neighbours
        :param lines: each lane's lane line (-1: none), then the lines' lane ids and bounds, as
            :func:`~mixedtraffic.sim.kernels.lane_index` reads them; a lane's index holds
            the vehicles on any lane of its line
        """
        s, r, bounds, keys, who = frame(points, table.geometry, *lines, members)
        return cls(points, s, r, (bounds, keys, who))

    def _index_lists(self) -> tuple[list[float], list[int], list[int]]:
        """The lane index as lists: member s, member column, and per-lane bounds."""
        if self._lists is None:
            bounds, keys, who = self.index
            self._lists = (keys.tolist(), who.tolist(), bounds.tolist())
        return self._lists

    def neighbours(self, lane: int, s: float, ego: int) -> tuple[int, int]:
        """Front and rear (column indices, -1 if none) of a point at ``s`` on ``lane``, as
        Road.neighbour_vehicles.

        Front: the member with the smallest s' >= s (ties: the later vehicle), other than the
        ego; rear: the one with the largest s' < s.
        """
        keys, who, bounds = self._index_lists()
        lo, hi = bounds[lane], bounds[lane + 1]
        at = bisect.bisect_left(keys, s, lo, hi)
        front = at
        if front < hi and who[front] == ego:
            front += 1
        return (who[front] if front < hi else -1), (who[at - 1] if at > lo else -1)
