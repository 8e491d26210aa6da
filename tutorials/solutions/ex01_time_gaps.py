"""Notebook 01, exercise 1: is the median time gap monotonic in the longitudinal aggressiveness?

Measure the HVs' time gaps for ``behaviours.graded(lateral=0, longitudinal=x)`` with x in 0, 0.5
and 1, passed to the env as the dict ``{"lateral": 0, "longitudinal": x}``. Graded drivers are
neither preset, so the rollout labels them "other"; the mission HV and the AVs are left out.

In the default merge traffic (18 HVs, 20 s, AVs keeping headway, seeds 0 to 2) the median gap
falls from 3.15 s (x = 0) to 2.23 s (x = 0.5) and 0.88 s (x = 1): monotonic. It follows IDM's
desired time gap T, interpolated from the conservative 3 s to the aggressive 0.5 s (1.75 s at
x = 0.5), plus the minimum gap d0 / v.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import KeepHeadway
from mixedtraffic.viz import run_rollout
from mixedtraffic.viz.human_driving import time_gaps

LEVELS = (0.0, 0.5, 1.0)


def graded_time_gaps(
    longitudinal: float, seeds: Iterable[int], config: dict[str, Any] | None = None
) -> np.ndarray:
    """Time gaps [s] of the HVs (mission HV excluded) at one longitudinal level, pooled over
    seeds."""
    behaviour = {"lateral": 0.0, "longitudinal": float(longitudinal)}
    env = gym.make("mixedtraffic/merge-v0", config={**(config or {}), "behaviour": behaviour})
    gaps = []
    try:
        for seed in seeds:
            rollout = run_rollout(env, KeepHeadway(), seed)
            for vehicle_class in set(rollout.classes) - {"av", "mission"}:
                gaps.append(time_gaps(rollout, vehicle_class))
    finally:
        env.close()
    return np.concatenate(gaps) if gaps else np.array([])


def median_gaps(
    levels: Sequence[float] = LEVELS,
    seeds: Iterable[int] = (0,),
    config: dict[str, Any] | None = None,
) -> dict[float, float]:
    """Median HV time gap [s] per longitudinal level."""
    seeds = list(seeds)
    return {float(x): float(np.median(graded_time_gaps(x, seeds, config))) for x in levels}


def is_monotonic(medians: dict[float, float]) -> bool:
    """Whether the median gap strictly falls as the level rises."""
    values = [medians[x] for x in sorted(medians)]
    return all(a > b for a, b in zip(values, values[1:], strict=False))


def main() -> None:
    medians = median_gaps(LEVELS, seeds=range(3))
    for level, median in medians.items():
        print(f"graded(lateral=0, longitudinal={level:g}): median time gap {median:.2f} s")
    print("monotonic (falls as x rises):", is_monotonic(medians))


if __name__ == "__main__":
    main()
