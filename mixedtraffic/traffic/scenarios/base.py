"""What both scenarios share (paper §2): the AV vehicle class, the mission driver, and the
interleaved, jittered spawning of traffic around the mission vehicle.

Spawning (both scenarios). Traffic is placed in one platoon per highway lane, centred on the
mission vehicle's starting abscissa ``x_m`` so that the platoons reach the conflict zone
together with it. In the rightmost highway lane the AVs are interleaved with HVs
(HV, AV, HV, AV, ..., HV), with more HVs ahead of and behind that block so that every lane holds
about as many vehicles; the remaining HVs are spread evenly over the other lanes.
Each vehicle starts ``clip(g, spacing, 2.5 spacing) * U(0.9, 1.1)`` metres (centre to centre)
behind its leader, where g is the follower's IDM equilibrium gap ``d0 + v T + length`` (the
``spawn_spacing`` for an AV), so that no driver brakes hard at t = 0; if a lane's platoon would not
fit on the road, its gaps are squeezed proportionally (never below ``0.9 spawn_spacing``). Each
platoon is shifted by ``U(-10, 10)`` m, and initial speeds are ``initial_speed + U(-1, 1)`` m/s.
All draws come from the env's seeded generator.

``spawn="avs_ahead"`` (the paper authors' public set-up, :func:`plan_avs_ahead`) places instead
the AVs in the rightmost highway lane, ``av_spacing`` metres apart (centre to centre), and every
HV (the mission HV excepted) behind the last AV, in platoons spread evenly over the highway lanes
with the gaps of the interleaved plan; every vehicle starts at exactly ``initial_speed`` (the merge
mission HV keeps its own ramp speed). Where the AV block starts is the scenario's choice
(:meth:`HighwayScenario.avs_ahead_front`), so that the conflict still happens.

``human_lane_changes=False`` turns MOBIL off for every HV but the mission HV
(``enable_lane_change = False``: IDM only); ``av_actions="longitudinal"`` makes an AV's
LANE_LEFT and LANE_RIGHT act as IDLE (:class:`AutonomousVehicle`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Literal, Protocol

import numpy as np
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.controller import MDPVehicle
from highway_env.vehicle.kinematics import Vehicle

from mixedtraffic.traffic.behaviours import DriverBehaviour, HumanDriver
from mixedtraffic.traffic.road import MixedRoad

__all__ = [
    "MISSION_LANE_ENDS",
    "AutonomousVehicle",
    "HighwayScenario",
    "MissionDriver",
    "MissionLaneEnd",
    "MissionStatus",
    "Scenario",
    "ScenarioHost",
    "SimulationClasses",
    "SpawnPlan",
    "plan_avs_ahead",
    "plan_platoons",
]

MissionStatus = Literal["pending", "accomplished", "failed"]

AV_COLOUR = (50, 200, 0)
MISSION_COLOUR = (200, 0, 150)
BEHAVIOUR_COLOURS = {
    "aggressive": (220, 60, 60),
    "paper_aggressive": (220, 60, 60),
    "moderate": (230, 170, 40),
    "conservative": (60, 120, 220),
}


class AutonomousVehicle(MDPVehicle):
    """An AV: highway-env's MDPVehicle, kept off the ramp and exit lanes.

    A LANE_RIGHT into a lane listed in ``road.restricted_lanes`` does nothing, exactly as a
    lane change beyond the edge of the road does nothing in highway-env. With
    ``lateral_actions = False`` (the env's ``av_actions="longitudinal"``) LANE_LEFT and
    LANE_RIGHT act as IDLE.
    """

    lateral_actions: bool = True  # False: LANE_LEFT / LANE_RIGHT act as IDLE

    def act(self, action: dict | str | None = None) -> None:
        if not self.lateral_actions and action in ("LANE_LEFT", "LANE_RIGHT"):
            action = "IDLE"
        if action == "LANE_RIGHT":
            _from, _to, _id = self.target_lane_index
            lanes = self.road.network.graph[_from][_to]
            candidate = (_from, _to, min(_id + 1, len(lanes) - 1))
            if candidate in getattr(self.road, "restricted_lanes", ()):
                action = None
        super().act(action)


MissionLaneEnd = Literal["wait", "force"]
MISSION_LANE_ENDS: tuple[MissionLaneEnd, ...] = ("wait", "force")  # the env's ``mission_lane_end``


class MissionDriver(HumanDriver):
    """The HV with a mission (merge onto, or exit, the highway).

    It drives with its :class:`DriverBehaviour` like every HV, but its route names the lane it
    must reach, which turns MOBIL's incentive test off: toward that lane it changes lane as soon
    as the safety test passes (new follower's braking and its own below b_safe).

    ``lane_end`` (the env's ``mission_lane_end``) says what it does when the gap it needs does
    not come (with either, a merge mission has failed once the car halts on the merge lane: the
    AVs did not let it in):

    - ``"wait"`` (the default): a driver who waits. MOBIL's safety test is taken on gaps too
      (``GAP_CHECK``, :meth:`gap_accepted`: no car alongside in the target lane), and it is not only
      passed
      once, when the lane change starts, but holds until the driver is over the line: while its
      centre
      is still in its own lane, it aborts the change (steers back) as soon as the new follower
      would have to brake harder than b_safe behind it, or it would have to brake harder than
      b_safe behind the new leader (a car that accelerated into the gap, or one that moved into
      it from the far lane). At the end of the merge lane its IDM stops it before the lane's
      end (the obstacle there is its leader), and standing there it keeps looking for a gap
      that passes the safety test (highway-env's MOBIL never changes lane below 1 m/s; a waiting
      driver does; nor does it roll backwards: its ``MIN_SPEED`` is 0). It stops ``STOP_ROOM``
      (8 m) further back from the lane's end than from a car, room to steer out from standstill,
      and once it has started to change lane it no longer brakes for that lane's end.
    - ``"force"``: highway-env's MOBIL as it is. The safety test is passed once, when the lane
      change starts, and the change is never aborted for the follower that then closes in; the
      driver never changes lane below 1 m/s, so once halted on the merge lane it is stuck. Near the
      end of the merge lane it forces its way into slow, tailgating traffic
      (environment.md, "The mission driver at the end of its lane").
    """

    STOP_ROOM = 8.0
    """[m] a waiting driver stands this much further back from a lane's end than from a car."""

    def __init__(self, *args: Any, lane_end: MissionLaneEnd = "wait", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.missed_route: list[LaneIndex] | None = None
        self.failed_lanes: set[LaneIndex] = set()
        self.lane_end = lane_end

    @property
    def lane_end(self) -> MissionLaneEnd:
        """"wait" or "force" (see the class docstring)."""
        return self._lane_end

    @lane_end.setter
    def lane_end(self, value: MissionLaneEnd) -> None:
        if value not in MISSION_LANE_ENDS:
            raise ValueError(
                f"lane_end={value!r} is unknown; choose one of {list(MISSION_LANE_ENDS)}"
            )
        self._lane_end: MissionLaneEnd = value
        waits = value == "wait"
        # a waiting driver stands still; highway-env's IDM would back it away from the lane's end
        self.MIN_SPEED = 0.0 if waits else Vehicle.MIN_SPEED
        # ... room enough before the lane's end to steer out of it from standstill, then it turns
        # out
        self.OBJECT_GAP = self.STOP_ROOM if waits else 0.0
        self.TURN_IN = 1.0 if waits else 0.0
        # ... and MOBIL's gap test (HumanDriver.gaps_clear); the forcing driver is highway-env's
        self.GAP_CHECK = 1.0 if waits else 0.0
        invalidate = getattr(getattr(self, "road", None), "invalidate_params", None)
        if callable(invalidate):  # a FastRoad re-reads the speed bounds at its next frame
            invalidate()

    @property
    def waits(self) -> bool:
        """Whether this driver waits for a gap (``lane_end == "wait"``)."""
        return self.lane_end == "wait"

    def change_lane_policy(self) -> None:
        """highway-env's lane-change policy, after :meth:`waiting_policy` (``lane_end="wait"``)."""
        if not self.waiting_policy():
            super().change_lane_policy()

    def waiting_policy(self) -> bool:
        """The waiting driver's part of the lane-change decision; True when it has decided.

        - during a lane change within one road segment, abort it when :meth:`gap_accepted`
          fails for the target lane;
        - standing (below 1 m/s, where highway-env never changes lane), every
          ``LANE_CHANGE_DELAY`` seconds, start a lane change that MOBIL accepts.
        """
        if not self.waits:
            return False
        me: Any = self  # highway-env's attributes are untyped
        lane, target = me.lane_index, me.target_lane_index
        if lane != target:
            if lane[:2] == target[:2] and not self.gap_accepted(target):
                me.target_lane_index = lane  # steer back: the gap has closed
                return True
            return False
        if abs(self.speed) >= 1:
            return False
        if not me.timer > self.LANE_CHANGE_DELAY:  # utils.do_every
            return True
        me.timer = 0
        network = self.road.network
        for side in network.side_lanes(lane):
            if network.get_lane(side).is_reachable_from(self.position) and self.mobil(side):
                me.target_lane_index = side
        return True

    def desired_gap(
        self, ego_vehicle: Any, front_vehicle: Any = None, projected: bool = True
    ) -> Any:
        """IDM's desired gap; ``OBJECT_GAP`` more for itself behind a road object (a lane's end)."""
        gap = super().desired_gap(ego_vehicle, front_vehicle, projected)
        if (
            ego_vehicle is self
            and front_vehicle is not None
            and not isinstance(front_vehicle, Vehicle)
        ):
            gap += self.OBJECT_GAP
        return gap

    def acceleration(
        self, ego_vehicle: Any = None, front_vehicle: Any = None, rear_vehicle: Any = None
    ) -> Any:
        """IDM's acceleration; with ``TURN_IN``, while it changes lane, the object ending its
        current lane is not followed (it steers out past it; only the target lane's leader
        counts)."""
        if (
            self.TURN_IN
            and ego_vehicle is self
            and front_vehicle is not None
            and not isinstance(front_vehicle, Vehicle)
            and self.lane_index != self.target_lane_index
            and getattr(front_vehicle, "lane_index", None) == self.lane_index
        ):
            front_vehicle = None
        return super().acceleration(ego_vehicle, front_vehicle, rear_vehicle)

    def gap_accepted(self, lane_index: LaneIndex) -> bool:
        """MOBIL's safety test for ``lane_index`` now, on gaps: :meth:`HumanDriver.gaps_clear`
        with the new follower's braking.

        The gap is accepted when the gaps to the new leader and to the new follower (along
        ``lane_index``) both exceed the driver's minimum gap d0, and neither the new follower
        behind this vehicle nor this vehicle behind the new leader brakes harder than b_safe
        [m/s²] (highway-env's IDM, as MOBIL computes it). highway-env's MOBIL has no gap test of
        its own: its IDM's desired gap turns negative behind a leader that pulls away, so it
        accepts a lane change into a car alongside that is faster.
        """
        return self.gaps_clear(lane_index, new_follower=True)

    def follow_road(self) -> None:
        """At the end of a lane from which the mission can no longer succeed, drive on."""
        lane = self.road.network.get_lane(self.target_lane_index)
        if (
            self.missed_route is not None
            and self.target_lane_index in self.failed_lanes
            and lane.after_end(self.position)
        ):
            self.route = list(self.missed_route)
            self.missed_route = None
        super().follow_road()


@dataclass(frozen=True)
class SimulationClasses:
    """The highway-env classes a scenario builds its road and traffic from.

    The defaults are the plain classes; :data:`mixedtraffic.sim.fast_road.FAST_CLASSES` holds their
    fast subclasses (the env's ``fast`` switch picks one or the other).

    :param road: the Road class (:class:`~mixedtraffic.traffic.road.MixedRoad` or a subclass)
    :param av: the AV class
    :param human: the HV class
    :param mission: the mission HV class
    """

    road: type[MixedRoad] = MixedRoad
    av: type[AutonomousVehicle] = AutonomousVehicle
    human: type[HumanDriver] = HumanDriver
    mission: type[MissionDriver] = MissionDriver


PLAIN_CLASSES = SimulationClasses()


@dataclass(frozen=True)
class SpawnPlan:
    """Where traffic starts: one entry per vehicle.

    :param lane: highway lane id (0 = leftmost)
    :param x: longitudinal position [m]
    :param speed: initial speed [m/s]
    :param is_av: whether the vehicle is an AV
    :param behaviour: the HV's behaviour (None for an AV)
    """

    lane: np.ndarray
    x: np.ndarray
    speed: np.ndarray
    is_av: np.ndarray
    behaviour: tuple[DriverBehaviour | None, ...]

    def without(self, index: int) -> SpawnPlan:
        """The same plan minus entry ``index``."""
        keep = np.arange(self.x.size) != index
        return SpawnPlan(
            self.lane[keep],
            self.x[keep],
            self.speed[keep],
            self.is_av[keep],
            tuple(b for i, b in enumerate(self.behaviour) if i != index),
        )


SQUEEZE = 0.9  # a spawn gap is never below SQUEEZE · spawn_spacing
MISSION_JITTER = 10.0  # [m] the mission HV starts within ± this of its mean abscissa


def platoon_gaps(
    rng: np.random.Generator,
    behaviours: Sequence[DriverBehaviour | None],
    speeds: np.ndarray,
    spacing: float,
    available: float,
    leader: bool = False,
) -> np.ndarray | None:
    """Centre-to-centre spawn gaps [m] of a platoon, each behind the vehicle before it.

    Each follower starts near its own IDM equilibrium gap ``d0 + v T + length`` (``spacing`` for
    an AV, behaviour None), so that nobody brakes hard at t = 0: ``clip(g, spacing, 2.5 spacing)
    · U(0.9, 1.1)``. If the gaps add up to more than ``available``, they are squeezed
    proportionally, never below ``0.9 spacing``.

    :param speeds: each vehicle's initial speed [m/s]
    :param available: the room the gaps may take [m]
    :param leader: the first vehicle leads the platoon (its gap is 0) rather than following one
    :return: the gaps, or None if they cannot be squeezed into ``available``
    """
    wanted = np.array(
        [
            spacing if b is None else b.min_gap + v * b.time_gap + Vehicle.LENGTH
            for b, v in zip(behaviours, speeds, strict=True)
        ]
    )
    gaps = np.clip(wanted, spacing, 2.5 * spacing) * rng.uniform(0.9, 1.1, size=len(behaviours))
    if leader:
        gaps[0] = 0.0
    if gaps.sum() > available:  # dense traffic: squeeze the gaps, never below 0.9 spacing
        squeezable = gaps - SQUEEZE * spacing
        if leader:
            squeezable[0] = 0.0
        excess = gaps.sum() - available
        if squeezable.sum() < excess:
            return None
        gaps -= squeezable * (excess / squeezable.sum())
    result: np.ndarray = gaps
    return result


def _lane_shares(avs: int, humans: int, lanes: int) -> tuple[int, list[int]]:
    """:func:`plan_platoons`' split of the HVs: how many join the AVs in the rightmost lane, and
    how many go to each other lane (left to right)."""
    total = avs + humans
    right_humans = min(humans, max(avs + 1, -(-total // lanes) - avs))
    others = humans - right_humans
    side_lanes = lanes - 1  # with one lane, every HV is in it (others == 0)
    return right_humans, [
        others // side_lanes + (k < others % side_lanes) for k in range(side_lanes)
    ]


def _platoon_room(centre: float, x_min: float) -> float:
    """The room a platoon centred on ``centre`` may take [m]: both halves, minus the jitter."""
    return 2 * (centre - x_min) - 20.0


def _too_many(lane: int, count: int, available: float, spacing: float) -> ValueError:
    capacity = int(available // (SQUEEZE * spacing)) + 1
    return ValueError(
        f"too many vehicles for the road: lane {lane} would hold {count} vehicles but "
        f"at most {capacity} fit at spawn_spacing={spacing} m; lower humans_count or "
        "controlled_vehicles, raise lanes_count, or lower spawn_spacing"
    )


def check_platoon_capacity(
    avs: int, humans: int, lanes: int, centre: float, spacing: float, x_min: float
) -> None:
    """Raise :func:`plan_platoons`' error if its platoons cannot fit around ``centre`` whatever the
    draws.

    Squeezed, a platoon of c vehicles needs (c − 1) · ``SQUEEZE`` · ``spacing`` of room; the draws
    only decide how much more it takes when there is room to spare.
    """
    right_humans, side_counts = _lane_shares(avs, humans, lanes)
    available = _platoon_room(centre, x_min)
    for lane, count in enumerate([*side_counts, avs + right_humans]):
        if count > 0 and (count - 1) * SQUEEZE * spacing > available:
            raise _too_many(lane, count, available, spacing)


def plan_platoons(
    rng: np.random.Generator,
    *,
    avs: int,
    humans: list[DriverBehaviour],
    lanes: int,
    centre: float,
    spacing: float,
    speed: float,
    x_min: float,
) -> SpawnPlan:
    """Interleaved, jittered platoons centred on ``centre`` (see module docstring).

    :param avs: number of AVs (all in the rightmost lane)
    :param humans: the behaviour of each HV to place, the mission vehicle excluded
    :param lanes: number of highway lanes
    :param centre: abscissa the platoons are centred on [m]
    :param spacing: mean centre-to-centre distance [m]
    :param speed: mean initial speed [m/s]
    :param x_min: no vehicle may start behind this abscissa [m]
    :raises ValueError: if the platoons do not fit on the road
    """
    right_humans, side_counts = _lane_shares(avs, len(humans), lanes)
    kinds: list[list[bool]] = [[False] * count for count in side_counts]
    # right lane, front to back: the AV block HV, AV, HV, ..., AV, HV in the middle, and the
    # remaining HVs shared between its front and its back
    block_humans = min(right_humans, avs + 1)
    right_kinds: list[bool] = []
    for i in range(avs):
        if i < block_humans:
            right_kinds.append(False)
        right_kinds.append(True)
    if block_humans > avs:
        right_kinds.append(False)
    extra = right_humans - block_humans
    right_kinds = [False] * (extra // 2) + right_kinds + [False] * (extra - extra // 2)
    kinds.append(right_kinds)
    behaviours = iter(humans)
    lane_ids, xs, speeds, is_av, assigned = [], [], [], [], []
    for lane, lane_kinds in enumerate(kinds):
        count = len(lane_kinds)
        if count == 0:
            continue
        lane_behaviours = [None if av else next(behaviours) for av in lane_kinds]
        lane_speeds = speed + rng.uniform(-1.0, 1.0, size=count)
        available = _platoon_room(centre, x_min)
        gaps = platoon_gaps(rng, lane_behaviours, lane_speeds, spacing, available, leader=True)
        if gaps is None:
            raise _too_many(lane, count, available, spacing)
        offsets = np.cumsum(gaps)
        front = centre + offsets[-1] / 2 + rng.uniform(-10.0, 10.0)
        positions = front - offsets
        lane_ids += [lane] * count
        xs += list(positions)
        speeds += list(lane_speeds)
        is_av += lane_kinds
        assigned += lane_behaviours
    return SpawnPlan(
        lane=np.array(lane_ids, dtype=int),
        x=np.array(xs),
        speed=np.array(speeds),
        is_av=np.array(is_av, dtype=bool),
        behaviour=tuple(assigned),
    )


AVS_AHEAD_MARGIN = 5.0  # [m] kept free behind the last HV of an ``avs_ahead`` platoon


def check_avs_ahead_capacity(
    avs: int, humans: int, lanes: int, front: float, av_spacing: float, spacing: float, x_min: float
) -> list[int]:
    """HVs per lane of :func:`plan_avs_ahead` (rightmost lane last); raise if they cannot fit.

    Squeezed, a lane's c HVs behind the last AV need c · ``SQUEEZE`` · ``spacing`` of room, whatever
    the draws; the draws only decide how much more they take when there is room to spare.

    :raises ValueError: naming the keys to change
    """
    rear = front - (avs - 1) * av_spacing  # the last AV
    if rear < x_min:
        raise ValueError(
            f"the AVs do not fit on the road: the last of {avs} AVs {av_spacing} m apart would "
            f"start at x={rear:.0f} m; lower controlled_vehicles or av_spacing"
        )
    counts = [humans // lanes + (k < humans % lanes) for k in range(lanes)]
    counts = counts[::-1]  # the rightmost lane gets the extra HVs
    available = rear - x_min - AVS_AHEAD_MARGIN
    for lane, count in enumerate(counts):
        if count > 0 and count * SQUEEZE * spacing > available:
            capacity = max(0, int(available // (SQUEEZE * spacing)))
            raise ValueError(
                f"too many vehicles for the road: lane {lane} would hold {count} HVs behind the "
                f"AVs but at most {capacity} fit at spawn_spacing={spacing} m; lower "
                "humans_count, raise lanes_count, or lower spawn_spacing or av_spacing"
            )
    return counts


def plan_avs_ahead(
    rng: np.random.Generator,
    *,
    avs: int,
    humans: list[DriverBehaviour],
    lanes: int,
    front: float,
    av_spacing: float,
    spacing: float,
    speed: float,
    x_min: float,
) -> SpawnPlan:
    """The AVs ahead in the rightmost lane, every HV behind them (see module docstring).

    The AVs start at ``front, front - av_spacing, ...``; each lane's HV platoon starts one gap
    behind the last AV, its gaps drawn as in :func:`plan_platoons` (each HV's IDM equilibrium gap,
    clipped to ``[spacing, 2.5 spacing]``, times ``U(0.9, 1.1)``) and squeezed, never below
    ``0.9 spacing``, if the platoon would reach behind ``x_min``. The rightmost lane gets the
    larger share of the HVs. Every vehicle starts at ``speed``.

    :param avs: number of AVs
    :param humans: the behaviour of each HV to place, the mission vehicle excluded
    :param lanes: number of highway lanes
    :param front: abscissa of the leading AV [m]
    :param av_spacing: centre-to-centre distance between consecutive AVs [m]
    :param spacing: mean centre-to-centre distance between HVs [m]
    :param speed: initial speed of every vehicle [m/s]
    :param x_min: no vehicle may start behind this abscissa [m]
    :raises ValueError: if the HVs do not fit behind the AVs
    """
    right = lanes - 1
    rear = front - (avs - 1) * av_spacing  # the last AV
    counts = check_avs_ahead_capacity(avs, len(humans), lanes, front, av_spacing, spacing, x_min)
    behaviours = iter(humans)
    lane_ids: list[int] = [right] * avs
    xs: list[float] = [front - i * av_spacing for i in range(avs)]
    is_av: list[bool] = [True] * avs
    assigned: list[DriverBehaviour | None] = [None] * avs
    for lane, count in enumerate(counts):
        if count == 0:
            continue
        lane_behaviours = [next(behaviours) for _ in range(count)]
        available = rear - x_min - AVS_AHEAD_MARGIN  # [m] room behind the last AV
        gaps = platoon_gaps(rng, lane_behaviours, np.full(count, float(speed)), spacing, available)
        if gaps is None:  # only at the edge of the capacity check, by rounding
            raise ValueError(
                f"too many vehicles for the road: lane {lane} cannot hold its {count} HVs behind "
                "the AVs "
                f"at spawn_spacing={spacing} m; lower humans_count, raise lanes_count, or lower "
                "spawn_spacing or av_spacing"
            )
        lane_ids += [lane] * count
        xs += list(rear - np.cumsum(gaps))
        is_av += [False] * count
        assigned += lane_behaviours
    return SpawnPlan(
        lane=np.array(lane_ids, dtype=int),
        x=np.array(xs, dtype=float),
        speed=np.full(len(xs), float(speed)),
        is_av=np.array(is_av, dtype=bool),
        behaviour=tuple(assigned),
    )


class ScenarioHost(Protocol):
    """What a scenario reads from the env that hosts it (:class:`~mixedtraffic.env.MixedTrafficEnv`
    is one): its config, its seeded random generator (every draw of the spawning) and, once
    :meth:`Scenario.make_road` has built it, its road."""

    @property
    def config(self) -> dict[str, Any]:
        """The env config (``controlled_vehicles``, ``spawn``, ``initial_speed``, ...)."""
        ...

    @property
    def np_random(self) -> np.random.Generator:
        """The env's seeded generator."""
        ...

    @property
    def road(self) -> Road:
        """The road the vehicles are placed on."""
        ...


class Scenario(Protocol):
    """What :class:`~mixedtraffic.env.MixedTrafficEnv` needs from a scenario."""

    name: str

    def check_capacity(self, config: dict[str, Any]) -> None:
        """Raise a ValueError naming the keys to change if some seed's traffic would not fit."""
        ...

    def make_road(self, env: ScenarioHost) -> Road:
        """Build the road network, with ``road.restricted_lanes`` set."""
        ...

    def make_vehicles(
        self, env: ScenarioHost, behaviours: list[DriverBehaviour]
    ) -> tuple[list[AutonomousVehicle], list[HumanDriver], MissionDriver]:
        """Place the AVs, the HVs (one behaviour each, the last for the mission HV)."""
        ...

    def lane_slot(self, lane_index: LaneIndex) -> int:
        """Lateral slot of a lane: 0 = leftmost highway lane, lanes_count = ramp or exit lane."""
        ...

    def mission_status(self, mission: MissionDriver) -> MissionStatus:
        """Judge the mission vehicle now (``pending`` until it succeeds or can no longer)."""
        ...


class HighwayScenario:
    """What merge and exit share: their settings and the platoon plan around the mission HV.

    :param lanes_count: number of highway lanes
    :param speed_limit: speed limit of the highway lanes [m/s]
    :param classes: the road and vehicle classes to build with
    :param mission_behaviour: the mission HV's behaviour; None: it draws one like every other HV
    """

    name = "highway"
    MISSION_START = 300.0  # [m] mean starting abscissa of the mission HV (default geometry)

    def __init__(
        self,
        lanes_count: int,
        speed_limit: float,
        classes: SimulationClasses = PLAIN_CLASSES,
        mission_behaviour: DriverBehaviour | None = None,
    ) -> None:
        self.lanes_count = lanes_count
        self.speed_limit = speed_limit
        self.classes = classes
        self.mission_behaviour = mission_behaviour
        self.mission_start = self.MISSION_START  # [m] mean starting abscissa of the mission HV

    def make_road_of(self, env: ScenarioHost, network: Any) -> MixedRoad:
        """The road on ``network``, with the env's ``neighbour_search`` and trajectory recording."""
        return self.classes.road(
            network=network,
            np_random=env.np_random,
            record_history=env.config["show_trajectories"],
            neighbour_search=env.config["neighbour_search"],
        )

    def mission_start_x(self, env: ScenarioHost) -> float:
        """The mission HV's jittered starting abscissa [m]: ``mission_start + U(-10, 10)``."""
        return float(self.mission_start + env.np_random.uniform(-MISSION_JITTER, MISSION_JITTER))

    def platoon_humans(self, humans_count: int) -> int:
        """How many of the ``humans_count`` HVs the platoons place (here: all of them; the
        mission HV then takes one of their slots)."""
        return humans_count

    def check_capacity(self, config: dict[str, Any]) -> None:
        """Raise the spawn error at once if some seed's draws would not fit the road.

        With ``spawn="interleaved"`` the platoons are centred on the mission HV's jittered start;
        with ``spawn="avs_ahead"`` the AV block is led from it (and, in merge, from the mission
        HV's jittered speed). The check takes the worst start and speed, so a config that passes
        fits for every seed.
        """
        if config["spawn"] == "avs_ahead":
            view = SimpleNamespace(config=config)  # avs_ahead_front reads only the host's config
            fronts = [
                self.avs_ahead_front(view, x, v)
                for x in (self.mission_start - MISSION_JITTER, self.mission_start + MISSION_JITTER)
                for v in self.mission_speed_range(config)
            ]
            check_avs_ahead_capacity(
                config["controlled_vehicles"],
                self.platoon_humans(config["humans_count"]),
                self.lanes_count,
                min(fronts),
                config["av_spacing"],
                config["spawn_spacing"],
                0.0,
            )
            return
        if config["spawn"] != "interleaved":
            return
        check_platoon_capacity(
            config["controlled_vehicles"],
            self.platoon_humans(config["humans_count"]),
            self.lanes_count,
            self.mission_start - MISSION_JITTER,
            config["spawn_spacing"],
            0.0,
        )

    def mission_speed_range(self, config: dict[str, Any]) -> tuple[float, ...]:
        """The mission HV's lowest and highest initial speed [m/s] (here: ``initial_speed``)."""
        return (float(config["initial_speed"]),)

    def avs_ahead_front(self, env: ScenarioHost, x_mission: float, mission_speed: float) -> float:
        """Abscissa of the leading AV with ``spawn="avs_ahead"`` [m].

        By default the AV block is centred on the mission HV (exit: it drives alongside the AVs
        it must cross); :class:`~mixedtraffic.traffic.scenarios.merge.MergeScenario` overrides it.
        """
        return x_mission + (env.config["controlled_vehicles"] - 1) * env.config["av_spacing"] / 2

    def plan(
        self,
        env: ScenarioHost,
        humans: list[DriverBehaviour],
        x_mission: float | None = None,
        mission_speed: float | None = None,
    ) -> tuple[float, SpawnPlan]:
        """The mission HV's jittered starting abscissa [m] and the traffic around it.

        ``spawn="interleaved"``: :func:`plan_platoons` centred on the mission HV;
        ``spawn="avs_ahead"``: :func:`plan_avs_ahead`, the AVs led from :meth:`avs_ahead_front`.

        :param x_mission: the mission HV's abscissa if already drawn (else drawn here)
        :param mission_speed: the mission HV's initial speed [m/s] (``avs_ahead`` only; default
            ``initial_speed``)
        """
        rng, config = env.np_random, env.config
        if x_mission is None:
            x_mission = self.mission_start_x(env)
        if config["spawn"] == "avs_ahead":
            speed = config["initial_speed"] if mission_speed is None else mission_speed
            plan = plan_avs_ahead(
                rng,
                avs=config["controlled_vehicles"],
                humans=humans,
                lanes=self.lanes_count,
                front=self.avs_ahead_front(env, x_mission, speed),
                av_spacing=config["av_spacing"],
                spacing=config["spawn_spacing"],
                speed=config["initial_speed"],
                x_min=0.0,
            )
            return x_mission, plan
        plan = plan_platoons(
            rng,
            avs=config["controlled_vehicles"],
            humans=humans,
            lanes=self.lanes_count,
            centre=x_mission,
            spacing=config["spawn_spacing"],
            speed=config["initial_speed"],
            x_min=0.0,
        )
        return x_mission, plan


def colour_for(behaviour: DriverBehaviour) -> tuple[int, int, int]:
    """Display colour of an HV by behaviour (graded and custom ones in grey)."""
    return BEHAVIOUR_COLOURS.get(behaviour.name, (150, 150, 150))


def place_traffic(
    env: ScenarioHost,
    road: Road,
    plan: SpawnPlan,
    lane_of: Any,
    classes: SimulationClasses = PLAIN_CLASSES,
) -> tuple[list[AutonomousVehicle], list[HumanDriver]]:
    """Create the AVs and HVs of ``plan`` on ``road`` (the mission HV is not in ``plan``).

    Applies the env's ``av_actions`` to the AVs and ``human_lane_changes`` to the HVs.

    :param lane_of: ``lane_of(lane_id, x) -> LaneIndex`` of the highway lane at abscissa x
    :param classes: the AV and HV classes to create
    """
    avs: list[AutonomousVehicle] = []
    humans: list[HumanDriver] = []
    target_speeds = np.asarray(env.config["av_target_speeds"], dtype=float)
    for lane_id, x, speed, behaviour in zip(
        plan.lane, plan.x, plan.speed, plan.behaviour, strict=True
    ):
        lane_index = lane_of(int(lane_id), float(x))
        lane = road.network.get_lane(lane_index)
        position = lane.position(float(x) - lane.start[0], 0.0)
        heading = lane.heading_at(float(x) - lane.start[0])
        vehicle: AutonomousVehicle | HumanDriver
        if behaviour is None:
            vehicle = classes.av(
                road, position, heading, float(speed), target_speeds=target_speeds
            )
            vehicle.lateral_actions = env.config["av_actions"] == "all"
            vehicle.color = AV_COLOUR
            avs.append(vehicle)
        else:
            vehicle = classes.human(road, position, heading, float(speed), behaviour=behaviour)
            vehicle.enable_lane_change = bool(env.config["human_lane_changes"])
            vehicle.color = colour_for(behaviour)
            humans.append(vehicle)
        road.vehicles.append(vehicle)
    return avs, humans
