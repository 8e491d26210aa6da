"""Scripted AV policies: baselines a notebook can compare with learned ones.

Each policy is a callable ``policy(scene) -> tuple[int, ...]`` returning one meta-action per AV
(0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER) from a :class:`~mixedtraffic.scene.Scene`.
All of them stay in their lane and keep a time headway ``h`` to their leader::

    gap < v h          -> SLOWER
    gap > 2 v h        -> FASTER
    otherwise          -> IDLE

with ``gap`` the bumper-to-bumper distance [m] and ``v`` the AV's speed [m/s].

- :class:`KeepHeadway`: only that (h = 1.5 s).
- :class:`Yielding`: the cooperative AV. While the mission is pending and the mission vehicle
  is beside it or up to ``window`` metres ahead, it slows down to open a gap in front of itself.
- :class:`Blocking`: the uncooperative AV. It tailgates (h = 0.6 s) while the mission is
  pending, closing the gaps the mission vehicle needs.
- :class:`GapOpening`: the reference for good cooperation from the true state: the AV nearest
  behind the mission vehicle (in the lane it must enter) drops back to open a gap, the AVs
  ahead clear the way, in exit the AVs beside it let it cross; a headway guard always wins.
- :class:`Escorting` and :class:`DrivingFast`: foils for the reward's ordering. One AV drives
  alongside the mission vehicle (the others tailgate), which blocks it; or every AV drives as
  fast as the headway guard allows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mixedtraffic.actions import FASTER, IDLE, SLOWER
from mixedtraffic.scene import HV, Scene

if TYPE_CHECKING:
    from mixedtraffic.traffic.behaviours import DriverBehaviour

__all__ = [
    "BY_NAME",
    "Blocking",
    "DrivingFast",
    "Escorting",
    "GapOpening",
    "KeepHeadway",
    "Yielding",
    "accepted_gap",
    "leader_gaps",
]



def leader_gaps(scene: Scene) -> np.ndarray:
    """Bumper-to-bumper gap [m] from each AV to the nearest vehicle ahead in its lane (inf if
    none)."""
    ego = scene.agents
    x = scene.position[:, 0]
    dx = x[None, :] - x[ego, None]  # (N, n)
    same_lane = (scene.lane[None, :] == scene.lane[ego, None]) | (
        scene.target_lane[None, :] == scene.lane[ego, None]
    )
    ahead = same_lane & (dx > 0)
    ahead[np.arange(ego.size), ego] = False
    half_lengths = (scene.length[None, :] + scene.length[ego, None]) / 2
    gaps = np.where(ahead, dx - half_lengths, np.inf)
    result: np.ndarray = gaps.min(axis=1) if gaps.size else np.full(ego.size, np.inf)
    return result


def accepted_gap(
    behaviour: DriverBehaviour,
    speed: float,
    length: float = 5.0,
    margin: float = 0.8,
    follower_speed: float | None = None,
) -> float:
    """The bumper gap [m] a driver with ``behaviour`` at ``speed`` [m/s] needs behind it to change
    lane in front of a follower at ``follower_speed`` (default: the same speed): the gap at which
    its MOBIL safety test predicts that follower to brake at ``margin`` times its limit b_safe
    (``max_braking_imposed``).

    MOBIL predicts the follower with the driver's own IDM (highway-env's
    ``self.acceleration(ego_vehicle=new_following, front_vehicle=self)``); for a follower at its
    set-point, ``a = -a_max (s* / d)²`` with ``s* = d0 + v_f T + v_f (v_f - v) / (2 sqrt(a_max
    b))`` (centre distances, d0 including a car length), so ``d = s* / sqrt(margin · b_safe /
    a_max)``. At equal speeds of 25 m/s a conservative driver (T = 3 s, b_safe = 2 m/s², a_max = 1
    m/s²) needs about 63 m, a moderate one 20 m, an aggressive one 11 m; a follower faster than
    the driver needs more.

    :param behaviour: the changing driver's IDM + MOBIL parameters
    :param speed: the changing driver's speed [m/s]
    :param length: vehicle length [m]
    :param margin: the share of b_safe the follower is to brake at, in (0, 1]
    :param follower_speed: the follower's speed [m/s]; None: ``speed``
    """
    if behaviour.max_braking_imposed <= 0:
        return float("inf")
    v = max(speed, 0.0)
    v_f = v if follower_speed is None else max(follower_speed, 0.0)
    closing = v_f * (v_f - v) / (2 * np.sqrt(behaviour.acc_max * behaviour.comfort_decel))
    s_star = max(behaviour.min_gap + length + v_f * behaviour.time_gap + closing, 0.0)
    centre = s_star / np.sqrt(margin * behaviour.max_braking_imposed / behaviour.acc_max)
    return float(max(centre - length, 0.0))


def _gaps_and_speeds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Each AV's bumper gap to its leader [m] (:func:`leader_gaps`) and its speed [m/s], floored
    at 1 m/s so that time headways stay finite."""
    return leader_gaps(scene), np.maximum(scene.speed[scene.agents], 1.0)


def _headway_actions(scene: Scene, headway: float) -> np.ndarray:
    gaps, speed = _gaps_and_speeds(scene)
    actions = np.full(scene.agents.size, IDLE)
    actions[gaps > 2 * speed * headway] = FASTER
    actions[gaps < speed * headway] = SLOWER
    return actions


def _mission_pending(scene: Scene) -> int | None:
    slot = scene.mission_slot
    if slot is None or scene.mission_status != "pending":
        return None
    return slot


@dataclass(frozen=True)
class KeepHeadway:
    """Lane keeping with a time headway.

    :param headway: desired time headway h [s]
    """

    headway: float = 1.5  # [s]

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        return tuple(int(a) for a in _headway_actions(scene, self.headway))


@dataclass(frozen=True)
class Yielding:
    """Opens a gap for the mission vehicle while its mission is pending.

    :param headway: desired time headway h [s] otherwise
    :param window: how far ahead of the AV the mission vehicle makes it yield [m]
    """

    headway: float = 1.5  # [s]
    window: float = 60.0  # [m]

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        actions = _headway_actions(scene, self.headway)
        slot = _mission_pending(scene)
        if slot is not None:
            ahead = scene.position[slot, 0] - scene.position[scene.agents, 0]
            actions[(ahead > -scene.length[slot]) & (ahead < self.window)] = SLOWER
        return tuple(int(a) for a in actions)


@dataclass(frozen=True)
class Blocking:
    """Tailgates while the mission is pending, leaving the mission vehicle no gap.

    :param headway: time headway h [s] kept while blocking
    """

    headway: float = 0.6  # [s]

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        pending = _mission_pending(scene) is not None
        return tuple(int(a) for a in _headway_actions(scene, self.headway if pending else 1.5))


def _lanes_to_cross(scene: Scene, slot: int) -> tuple[int, ...]:
    """Lane slots the mission vehicle must still enter, in order (see :class:`GapOpening`)."""
    lanes_count = scene.road.lanes_count if scene.road is not None else int(scene.lane.max()) + 1
    lane = int(scene.lane[slot])
    if lane >= lanes_count:  # on the on-ramp / merge lane: enter the rightmost highway lane
        return (lanes_count - 1,)
    return tuple(range(lane + 1, lanes_count + 1))  # exit: each lane to its right, the exit lane


def _guard(actions: np.ndarray, gaps: np.ndarray, speed: np.ndarray, headway: float) -> np.ndarray:
    """The headway guard: SLOWER below ``v h``, and no FASTER below ``2 v h``."""
    guarded = actions.copy()
    guarded[(guarded == FASTER) & (gaps < 2 * speed * headway)] = IDLE
    guarded[gaps < speed * headway] = SLOWER
    return guarded


@dataclass(frozen=True)
class GapOpening:
    """The gap-opening reference ("what good cooperation looks like"), from the true state.

    While the mission is pending, for every lane the mission vehicle must still enter (merge:
    from the ramp, the rightmost highway lane; exit: each highway lane to the right of its own,
    then the exit lane, which AVs cannot enter), the AVs of that lane act on their position
    ``s = x_AV - x_mission`` [m]:

    - the AV nearest behind it (largest ``s < 0``) opens the gap and holds it: with
      ``gap = -s - length`` its bumper gap to the mission vehicle and ``wanted = v_m ·
      open_headway + open_margin`` (v_m the mission vehicle's speed), or, where the scene
      knows the mission driver's behaviour and it needs more, the gap its MOBIL safety test
      accepts with this AV at its speed as the follower (:func:`accepted_gap` with
      ``accept_margin``), it steers its speed to
      ``v_want = clip(v_m + (gap - wanted) / time_constant, 0, max_speed)``, at most v_m while
      ``gap < catch_up · wanted``: SLOWER when more than ``speed_band`` above it, FASTER when
      more than ``speed_band`` below, else IDLE. It
      drops back while the gap is short, keeps pace once it is open (an HV that pulls into a gap
      left too wide is the commonest way the gap is lost), and behind a mission car that waits
      at the end of its lane it stops ``open_margin`` behind it, as far as its lowest set-point
      allows. Where an HV of that lane is beside the mission vehicle (from two car lengths
      behind it to one ahead), ahead of the AV, the car must fall in behind that HV (with
      ``behind_hv_beside``): the AV then measures its gap to that HV and wants a car length and
      ``open_margin`` more. Behind a mission car slower than ``pass_below`` (braking for the
      end of its lane) while the gap is still short, it passes instead (FASTER): an AV cannot
      drop back behind a car slower than its lowest set-point, and the car it passes can merge
      behind it;
    - the AVs ahead of it (``0 <= s < window``) clear the way: FASTER, except those that let it
      in behind them instead (SLOWER):

      - exit (the mission vehicle crosses highway lanes): an AV ahead by less than ``beside``
        that cannot clear the way (the headway guard forbids FASTER: bumper gap to its leader
        below ``2 v · guard_headway``), or ahead by less than ``slower_beside`` and slower than
        the mission vehicle (it falls behind it anyway; speeding up would keep it alongside);
      - merge: an AV ahead by less than ``merge_beside`` that cannot clear the way, once the
        mission vehicle is beside its lane (lateral offset below ``adjacent``: the merge lane,
        not the ramp further out);
      - with ``pull_through``, neither where an HV of that lane is between it and the mission
        vehicle (from a car length behind the mission vehicle): dropping back would hold that
        HV alongside the mission vehicle, clearing the way lets it pull ahead;
    - every other AV, and every AV while no mission is pending, keeps the time headway
      ``headway`` (as :class:`KeepHeadway`).

    The headway guard always wins: an AV whose bumper gap to its leader is below
    ``v · guard_headway`` takes SLOWER, and below ``2 v · guard_headway`` it never takes FASTER.

    Measured with the default mask and the default (moderate) mission driver: see the closing
    table of ``benchmarks/cooperation.py`` (``--policies gap-opening``).

    :param headway: time headway h kept otherwise [s]
    :param open_headway: time headway of the gap to open in front of the follower-to-be, at the
        mission vehicle's speed [s]
    :param open_margin: extra bumper gap to open [m]
    :param window: how far ahead of the mission vehicle AVs clear the way [m]
    :param time_constant: τ, the time in which the gap-opening AV closes its gap error [s]
    :param catch_up: below ``catch_up · wanted`` it never steers above v_m [-]
    :param max_speed: the highest speed it steers to [m/s]
    :param speed_band: speed error tolerated by the gap-opening AV [m/s]
    :param beside: exit: how far ahead an AV that cannot clear the way drops back [m]
    :param slower_beside: exit: how far ahead an AV slower than the mission vehicle drops back
        [m]
    :param merge_beside: merge: how far ahead an AV that cannot clear the way drops back [m]
    :param adjacent: merge: lateral offset [m] of the mission vehicle to the AV below which it
        is beside the AV's lane
    :param guard_headway: the headway guard's time headway [s]
    :param pass_below: the mission vehicle's speed [m/s] below which the AV nearest behind it
        passes while the gap is short; None: it never does
    :param pull_through: AVs ahead with an HV between them and the mission vehicle clear the
        way rather than drop back
    :param behind_hv_beside: open the gap behind an HV beside the mission vehicle
    :param accept_margin: the share of the mission driver's b_safe at which the gap is wide
        enough for it (:func:`accepted_gap`); None: ignore the mission driver's behaviour
    """

    headway: float = 1.5  # [s]
    open_headway: float = 1.0  # [s]
    open_margin: float = 5.0  # [m]
    window: float = 60.0  # [m]
    time_constant: float = 2.0  # [s]
    catch_up: float = 2.0  # [-]
    max_speed: float = 30.0  # [m/s]
    speed_band: float = 2.0  # [m/s]
    beside: float = 30.0  # [m]
    slower_beside: float = 20.0  # [m]
    merge_beside: float = 15.0  # [m]
    adjacent: float = 6.0  # [m]
    guard_headway: float = 0.8  # [s]
    accept_margin: float | None = 0.8  # [-]
    pass_below: float | None = 14.0  # [m/s]
    pull_through: bool = True
    behind_hv_beside: bool = True

    def _wanted_gap(self, scene: Scene, slot: int, follower: int) -> float:
        """The bumper gap [m] to open in front of ``follower`` (a vehicle slot), the follower-to-be
        of the mission vehicle."""
        v_m = max(float(scene.speed[slot]), 0.0)
        wanted = v_m * self.open_headway + self.open_margin
        behaviour = scene.mission_behaviour
        if behaviour is not None and self.accept_margin is not None:
            length = float(scene.length[slot])
            v_f = float(scene.speed[follower])
            wanted = max(wanted, accepted_gap(behaviour, v_m, length, self.accept_margin, v_f))
        return wanted

    @staticmethod
    def _hv_between(scene: Scene, slot: int, lane: int, s: np.ndarray) -> np.ndarray:
        """(N,) whether an HV in ``lane`` lies between the mission vehicle (from a car length
        behind it) and each AV (``s`` the AVs' positions relative to the mission vehicle)."""
        hvs = np.flatnonzero((scene.kind == HV) & (scene.lane == lane))
        if not hvs.size:
            return np.zeros(s.size, dtype=bool)
        s_hv = scene.position[hvs, 0] - scene.position[slot, 0]
        s_hv = s_hv[s_hv >= -scene.length[slot]]
        return (s_hv[None, :] < s[:, None]).any(axis=1)

    @staticmethod
    def _hv_beside(scene: Scene, slot: int, lane: int, av: int) -> int | None:
        """The rearmost HV of ``lane`` beside the mission vehicle (from two car lengths behind
        it to one ahead) and ahead of the AV in slot ``av``; None if there is none."""
        s_hv = scene.position[:, 0] - scene.position[slot, 0]
        length = scene.length[slot]
        beside = np.flatnonzero(
            (scene.kind == HV)
            & (scene.lane == lane)
            & (s_hv >= -2 * length)
            & (s_hv <= length)
            & (scene.position[:, 0] > scene.position[av, 0])
        )
        return int(beside[np.argmin(s_hv[beside])]) if beside.size else None

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        actions = _headway_actions(scene, self.headway)
        gaps, speed = _gaps_and_speeds(scene)
        slot = _mission_pending(scene)
        if slot is not None:
            x_m, v_m = scene.position[slot, 0], scene.speed[slot]
            s = scene.position[scene.agents, 0] - x_m
            v_av = scene.speed[scene.agents]
            lanes = scene.lane[scene.agents]
            crossing = scene.road is None or scene.lane[slot] < scene.road.lanes_count
            blocked = gaps < 2 * speed * self.guard_headway  # the guard forbids FASTER
            if crossing:  # exit: cannot clear the way, or falls behind it anyway: let it cross
                drop = (blocked & (s < self.beside)) | ((v_av < v_m) & (s < self.slower_beside))
            else:  # merge: cannot clear the way while the mission vehicle is beside the lane
                lateral = np.abs(scene.position[scene.agents, 1] - scene.position[slot, 1])
                drop = blocked & (s < self.merge_beside) & (lateral < self.adjacent)
            for lane in _lanes_to_cross(scene, slot):
                in_lane = lanes == lane
                ahead = in_lane & (s >= 0) & (s < self.window)
                actions[ahead] = FASTER
                keep_dropping = drop
                if self.pull_through:  # an HV beside it, behind this AV: pull it forward
                    keep_dropping = drop & ~self._hv_between(scene, slot, lane, s)
                actions[ahead & keep_dropping] = SLOWER
                behind = np.flatnonzero(in_lane & (s < 0))
                if behind.size:
                    i = behind[np.argmax(s[behind])]
                    gap = -s[i] - (scene.length[slot] + scene.length[scene.agents[i]]) / 2
                    wanted = self._wanted_gap(scene, slot, int(scene.agents[i]))
                    if self.behind_hv_beside:  # the car must fall behind an HV beside it
                        hv = self._hv_beside(scene, slot, lane, scene.agents[i])
                        if hv is not None:
                            gap = float(scene.position[hv, 0] - scene.position[scene.agents[i], 0])
                            gap -= (scene.length[hv] + scene.length[scene.agents[i]]) / 2
                            wanted += float(scene.length[slot]) + self.open_margin
                    v_want = v_m + (gap - wanted) / self.time_constant
                    if gap < self.catch_up * wanted:  # never close in on it while the gap is short
                        v_want = min(v_want, v_m)
                    v_want = min(max(v_want, 0.0), self.max_speed)
                    error = v_av[i] - v_want
                    actions[i] = (
                        SLOWER
                        if error > self.speed_band
                        else FASTER
                        if error < -self.speed_band
                        else IDLE
                    )
                    if self.pass_below is not None and v_m < self.pass_below and gap < wanted:
                        actions[i] = FASTER  # it cannot drop back behind a car this slow: pass
        return tuple(int(a) for a in _guard(actions, gaps, speed, self.guard_headway))


@dataclass(frozen=True)
class Escorting:
    """A reward-ordering foil: the AV nearest the mission vehicle in the lane it must enter next
    drives alongside it, matching its position (which blocks it), while the mission is pending.

    That AV steers its speed to ``v_m - s / time_constant`` (v_m the mission vehicle's speed,
    ``s = x_AV - x_mission`` [m]): SLOWER when more than ``speed_band`` above it, FASTER when
    more than ``speed_band`` below, else IDLE. The other AVs tailgate with the time headway
    ``headway`` (as :class:`Blocking`) while the mission is pending, so that the mission vehicle
    cannot merge behind the escort either; the headway guard of :class:`GapOpening` always wins.

    :param headway: time headway h of the other AVs while the mission is pending [s]
    :param time_constant: τ, the time in which the escort closes its offset [s]
    :param speed_band: speed error tolerated [m/s]
    :param guard_headway: the headway guard's time headway [s]
    """

    headway: float = 0.6  # [s]
    time_constant: float = 3.0  # [s]
    speed_band: float = 2.5  # [m/s]
    guard_headway: float = 0.8  # [s]

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        slot = _mission_pending(scene)
        actions = _headway_actions(scene, self.headway if slot is not None else 1.5)
        if slot is not None:
            lanes = scene.lane[scene.agents]
            candidates = np.flatnonzero(lanes == _lanes_to_cross(scene, slot)[0])
            if candidates.size:
                s = scene.position[scene.agents, 0] - scene.position[slot, 0]
                i = candidates[np.argmin(np.abs(s[candidates]))]
                # close the offset s in about `time_constant`: target speed v_m - s / τ
                wanted = scene.speed[slot] - s[i] / self.time_constant
                dv = scene.speed[scene.agents[i]] - wanted
                actions[i] = (
                    SLOWER if dv > self.speed_band else FASTER if dv < -self.speed_band else IDLE
                )
        gaps, speed = _gaps_and_speeds(scene)
        return tuple(int(a) for a in _guard(actions, gaps, speed, self.guard_headway))


@dataclass(frozen=True)
class DrivingFast:
    """A reward-ordering foil: always FASTER, subject to the headway guard (SLOWER below a bumper
    gap of ``v · guard_headway`` to the leader, IDLE below ``2 v · guard_headway``).

    :param guard_headway: the headway guard's time headway [s]
    """

    guard_headway: float = 0.8  # [s]

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        actions = np.full(scene.agents.size, FASTER)
        gaps, speed = _gaps_and_speeds(scene)
        return tuple(int(a) for a in _guard(actions, gaps, speed, self.guard_headway))


BY_NAME: dict[str, type] = {
    "gap-opening": GapOpening,
    "yielding": Yielding,
    "keep-headway": KeepHeadway,
    "blocking": Blocking,
}
"""The scripted AVs the CLI, the demo and the widget panels offer, by the name they show."""
