"""How the human drivers drove, measured on a recorded rollout (paper §3): time gaps and lane
changes per behaviour class, and a random AV policy to stress the safety mask.

Both measures read the highway lanes only (straight, lane k centred at y = k · lane_width):

- the **time gap** of a vehicle is ``gap / v``, with ``gap`` the bumper-to-bumper distance [m]
  to the nearest vehicle ahead whose centre lies within half a lane width of its own, and v its
  speed [m/s] (at least 1 m/s); vehicles with no leader within ``reach`` metres are skipped.
  IDM drives it toward the preset's time gap T plus the minimum gap d0 / v;
- a **lane change** is a change of ``round(y / lane_width)`` between two recorded frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.scene import Scene

__all__ = ["RandomPolicy", "lane_changes", "time_gaps"]


def _class_slots(rollout: Rollout, vehicle_class: str) -> np.ndarray:
    return np.array([k for k, c in enumerate(rollout.classes) if c == vehicle_class], dtype=int)


def _lane_width(rollout: Rollout) -> float:
    return rollout.road.lane_width if rollout.road is not None else 4.0


def time_gaps(
    rollout: Rollout, vehicle_class: str, every: int = 5, reach: float = 100.0
) -> np.ndarray:
    """Time gaps [s] of the vehicles of one class, pooled over the frames.

    :param vehicle_class: "aggressive", "moderate", "conservative", "av", "mission", ...
    :param every: use one recorded frame in ``every``
    :param reach: ignore leaders farther than this [m]
    """
    slots = _class_slots(rollout, vehicle_class)
    width = _lane_width(rollout)
    lanes = rollout.road.lanes_count if rollout.road is not None else 1
    gaps: list[float] = []
    for frame in rollout.frames[:: max(1, every)]:
        x, y = frame.position[:, 0], frame.position[:, 1]
        speed = np.maximum(np.hypot(*frame.velocity.T), 1.0)
        for k in slots:
            if frame.crashed[k] or not -0.5 * width < y[k] < (lanes - 0.5) * width:
                continue
            ahead = (x > x[k]) & (np.abs(y - y[k]) < 0.5 * width) & ~frame.crashed
            if not ahead.any():
                continue
            j = np.flatnonzero(ahead)[np.argmin(x[ahead])]
            gap = x[j] - x[k] - 0.5 * (rollout.length[j] + rollout.length[k])
            if gap < reach:
                gaps.append(max(gap, 0.0) / speed[k])
    return np.array(gaps)


def lane_changes(rollout: Rollout, vehicle_class: str) -> int:
    """Number of lane changes made by the vehicles of one class over the rollout."""
    slots = _class_slots(rollout, vehicle_class)
    if slots.size == 0:
        return 0
    lanes = np.array([np.rint(f.position[slots, 1] / _lane_width(rollout)) for f in rollout.frames])
    return int(np.count_nonzero(np.diff(lanes, axis=0)))


@dataclass
class RandomPolicy:
    """Each AV draws a uniformly random meta-action at each step (a stress test for the mask).

    :param seed: seed of its own generator (the env's stays untouched)
    """

    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        return tuple(int(a) for a in self._rng.integers(0, 5, size=scene.agents.size))
