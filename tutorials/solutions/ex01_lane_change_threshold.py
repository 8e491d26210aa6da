"""Notebook 01, exercise 2: which MOBIL parameter keeps conservative drivers in their lane?

MOBIL (paper §3) changes lane when the move is safe and worth it:

    safety:     ã_n ≥ −b_safe                        (the new follower brakes at most b_safe)
    incentive:  ã_c − a_c + p · (ã_n − a_n + ã_o − a_o) > Δa_th

Conservative drivers have p = 1, Δa_th = 0.4 m/s² and b_safe = 2 m/s². Build three drivers that
differ from conservative in one of them only (set to the aggressive value: p = 0, Δa_th = 0,
b_safe = 12 m/s²), drive the AVs with ``KeepHeadway`` and count the HVs' lane changes.

In the default merge traffic (18 HVs, 20 s; seeds 0 to 7) conservative drivers never change
lane, and neither do the variants with p = 0 or Δa_th = 0. Only raising b_safe to 12 m/s² unlocks
a few (0.5 per episode: seeds 4, 5 and 7). The brake is MOBIL's *safety* test: a conservative
driver refuses any gap whose new follower would brake harder than 2 m/s², and in dense traffic
there always is one.

With highway-env's own neighbour search (``{"neighbour_search": "segment"}``), Δa_th = 0 seems to
unlock the most lane changes (8.4 per episode): those are drivers near a lane-segment boundary
who see no leader in their own lane, so that any lane looks better. They are an artefact of the
search, not of the driver (see environment.md, Neighbour search).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import KeepHeadway
from mixedtraffic.traffic.behaviours import AGGRESSIVE, CONSERVATIVE, DriverBehaviour
from mixedtraffic.viz import run_rollout
from mixedtraffic.viz.human_driving import lane_changes

MOBIL_PARAMETERS = ("politeness", "min_acc_gain", "max_braking_imposed")  # p, Δa_th, b_safe


def one_parameter_variants(
    base: DriverBehaviour = CONSERVATIVE, source: DriverBehaviour = AGGRESSIVE
) -> dict[str, DriverBehaviour]:
    """``base`` itself, then ``base`` with one MOBIL parameter taken from ``source``, by field
    name."""
    variants = {"none": base}
    for field in MOBIL_PARAMETERS:
        value = getattr(source, field)
        variants[field] = replace(base, **{field: value}, name=f"{base.name}, {field}={value:g}")
    return variants


def lane_changes_per_episode(
    behaviour: DriverBehaviour, seeds: Iterable[int], config: dict[str, Any] | None = None
) -> float:
    """Mean number of HV lane changes per merge episode (mission HV excluded), AVs keeping
    headway."""
    env = gym.make("mixedtraffic/merge-v0", config={**(config or {}), "behaviour": behaviour})
    counts = []
    try:
        for seed in seeds:
            rollout = run_rollout(env, KeepHeadway(), seed)
            classes = set(rollout.classes) - {"av", "mission"}  # custom drivers are "other"
            counts.append(sum(lane_changes(rollout, c) for c in classes))
    finally:
        env.close()
    return sum(counts) / len(counts)


def lane_changes_by_parameter(
    seeds: Iterable[int], config: dict[str, Any] | None = None
) -> dict[str, float]:
    """Lane changes per episode for conservative ("none") and each one-parameter variant."""
    seeds = list(seeds)
    return {
        field: lane_changes_per_episode(behaviour, seeds, config)
        for field, behaviour in one_parameter_variants().items()
    }


def lane_change_brake(changes: dict[str, float]) -> str:
    """The MOBIL parameter whose relaxation unlocks the most lane changes."""
    return max(MOBIL_PARAMETERS, key=lambda field: changes[field])


def main() -> None:
    changes = lane_changes_by_parameter(range(5))
    for field, behaviour in one_parameter_variants().items():
        print(f"{behaviour.name:42} {changes[field]:5.1f} lane changes per episode")
    print("the brake on lane changes:", lane_change_brake(changes))


if __name__ == "__main__":
    main()
