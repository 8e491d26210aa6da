"""Exact speed-ups of highway-env's frame loop, behind the env's ``fast`` switch.

- :mod:`~mixedtraffic.sim.fast_road`: :class:`FastRoad`, the frame loop over structure-of-arrays
  state;
- :mod:`~mixedtraffic.sim.kernels`: the compiled kernels (numba, cached on disk);
- :mod:`~mixedtraffic.sim.lanes`, :mod:`~mixedtraffic.sim.frame`: lane projections and the
  neighbour index;
- :mod:`~mixedtraffic.sim.controllers`, :mod:`~mixedtraffic.sim.vehicles`: IDM, steering and
  MOBIL constants, and the vehicle classes that write the results back;
- :mod:`~mixedtraffic.sim.collisions`: the collision stage.

``fast=True`` and ``fast=False`` give the same rollouts (the tests compare them).
"""

from __future__ import annotations

from mixedtraffic.sim.fast_road import (
    FAST_CLASSES,
    FastAutonomousVehicle,
    FastHumanDriver,
    FastMissionDriver,
    FastRoad,
    LaneTable,
    reachable_side_lanes,
)

__all__ = [
    "FAST_CLASSES",
    "FastAutonomousVehicle",
    "FastHumanDriver",
    "FastMissionDriver",
    "FastRoad",
    "LaneTable",
    "reachable_side_lanes",
]
