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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mixedtraffic.scene import Scene

__all__ = ["Blocking", "KeepHeadway", "Yielding", "leader_gaps"]

IDLE, FASTER, SLOWER = 1, 3, 4


def leader_gaps(scene: Scene) -> np.ndarray:
    """Bumper-to-bumper gap [m] from each AV to the nearest vehicle ahead in its lane (inf if none)."""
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


def _headway_actions(scene: Scene, headway: float) -> np.ndarray:
    gaps = leader_gaps(scene)
    speed = np.maximum(scene.speed[scene.agents], 1.0)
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
