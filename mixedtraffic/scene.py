"""A snapshot of the traffic as numpy arrays: what observations, rewards and the safety mask read.

The env builds one :class:`Scene` per policy step (``env.scene()``). Every array is indexed by
vehicle slot ``0..n-1``; ``agents`` gives the slots of the AVs in agent order. Keeping these
consumers on arrays (not on highway-env objects) lets them work for all agents at once in numpy,
and lets tests build small scenes by hand with :func:`make_scene`.

Road frame: both scenarios are straight highways along +x, lanes numbered from the left
(``lane 0`` at y = 0, lane k at y = k * lane_width). The on-ramp's merge lane or the off-ramp's
exit lane is lane ``lanes_count`` (to the right of the rightmost highway lane).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mixedtraffic.traffic.behaviours import DriverBehaviour

__all__ = ["AV", "HV", "MISSION", "KIND_NAMES", "RoadLayout", "Scene", "make_scene"]

AV, HV, MISSION = 0, 1, 2
KIND_NAMES = ("av", "hv", "mission")


@dataclass(frozen=True)
class RoadLayout:
    """Lane geometry, sampled as centre polylines.

    :param centrelines: one (k, 2) array of world points [m] per lane
    :param widths: lane width per lane [m]
    :param lane_slots: lateral slot of each lane (see module docstring)
    :param lanes_count: number of highway lanes
    :param lane_width: highway lane width [m]
    """

    centrelines: tuple[np.ndarray, ...]
    widths: tuple[float, ...]
    lane_slots: tuple[int, ...]
    lanes_count: int
    lane_width: float = 4.0


@dataclass(frozen=True, eq=False)
class Scene:
    """All vehicles at one instant.

    :param position: (n, 2) world positions [m]
    :param velocity: (n, 2) world velocities [m/s]
    :param heading: (n,) headings [rad]
    :param speed: (n,) speeds [m/s]
    :param length: (n,) vehicle lengths [m]
    :param width: (n,) vehicle widths [m]
    :param kind: (n,) AV, HV or MISSION
    :param crashed: (n,) whether the vehicle has crashed (this episode)
    :param lane: (n,) lateral lane slot of the vehicle's current lane
    :param target_lane: (n,) lateral slot of the lane the vehicle is steering to
    :param target_speed: (n,) speed set-point [m/s] (IDM desired speed for HVs)
    :param agents: (N,) vehicle slots of the AVs, in agent order
    :param ids: (n,) vehicle ids ("av_0", "hv_3", "mission", ...)
    :param can_change_left: (n,) whether a lane to the left exists and is reachable
    :param can_change_right: (n,) whether a lane to the right exists and is reachable
    :param time: simulation time [s]
    :param road: the lane geometry
    :param mission_status: "pending", "accomplished" or "failed"
    :param mission_behaviour: the mission driver's IDM + MOBIL parameters, on which the gaps it
        accepts depend (None where unknown, e.g. in a scene built by hand)
    """

    position: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    kind: np.ndarray
    crashed: np.ndarray
    lane: np.ndarray
    target_lane: np.ndarray
    target_speed: np.ndarray
    agents: np.ndarray
    ids: tuple[str, ...]
    can_change_left: np.ndarray
    can_change_right: np.ndarray
    time: float = 0.0
    road: RoadLayout | None = field(default=None)
    mission_status: str = "pending"
    mission_behaviour: DriverBehaviour | None = None

    @property
    def count(self) -> int:
        """Number of vehicles n."""
        return int(self.position.shape[0])

    @property
    def mission_slot(self) -> int | None:
        """Slot of the mission vehicle, if there is one."""
        slots = np.flatnonzero(self.kind == MISSION)
        return int(slots[0]) if slots.size else None


def make_scene(
    position: np.ndarray | list[list[float]],
    speed: np.ndarray | list[float],
    kind: np.ndarray | list[int],
    *,
    lane: np.ndarray | list[int] | None = None,
    lanes_count: int = 3,
    lane_width: float = 4.0,
    heading: np.ndarray | list[float] | None = None,
    crashed: np.ndarray | list[bool] | None = None,
    target_lane: np.ndarray | list[int] | None = None,
    target_speed: np.ndarray | list[float] | None = None,
    road_length: float = 1000.0,
    mission_behaviour: DriverBehaviour | None = None,
) -> Scene:
    """Build a small scene by hand (for tests and notebooks).

    Vehicles drive along +x; ``lane`` defaults to the lane nearest to each y. The road has
    ``lanes_count`` straight lanes of ``road_length`` metres and no ramp.
    """
    pos = np.asarray(position, dtype=float).reshape(-1, 2)
    n = pos.shape[0]
    spd = np.asarray(speed, dtype=float).reshape(n)
    hdg = np.zeros(n) if heading is None else np.asarray(heading, dtype=float).reshape(n)
    kinds = np.asarray(kind, dtype=np.int8).reshape(n)
    lanes = (
        np.clip(np.rint(pos[:, 1] / lane_width), 0, lanes_count - 1).astype(int)
        if lane is None
        else np.asarray(lane, dtype=int).reshape(n)
    )
    centrelines = tuple(
        np.array([[0.0, k * lane_width], [road_length, k * lane_width]]) for k in range(lanes_count)
    )
    road = RoadLayout(
        centrelines=centrelines,
        widths=(lane_width,) * lanes_count,
        lane_slots=tuple(range(lanes_count)),
        lanes_count=lanes_count,
        lane_width=lane_width,
    )
    agents = np.flatnonzero(kinds == AV)
    counters = {AV: 0, HV: 0}
    ids = []
    for k in kinds:
        if k == MISSION:
            ids.append("mission")
        else:
            ids.append(f"{KIND_NAMES[k]}_{counters[int(k)]}")
            counters[int(k)] += 1
    return Scene(
        position=pos,
        velocity=np.stack([spd * np.cos(hdg), spd * np.sin(hdg)], axis=1),
        heading=hdg,
        speed=spd,
        length=np.full(n, 5.0),
        width=np.full(n, 2.0),
        kind=kinds,
        crashed=np.zeros(n, bool) if crashed is None else np.asarray(crashed, bool).reshape(n),
        lane=lanes,
        target_lane=lanes.copy() if target_lane is None else np.asarray(target_lane, int),
        target_speed=spd.copy() if target_speed is None else np.asarray(target_speed, float),
        agents=agents,
        ids=tuple(ids),
        can_change_left=lanes > 0,
        can_change_right=lanes < lanes_count - 1,
        road=road,
        mission_behaviour=mission_behaviour,
    )
