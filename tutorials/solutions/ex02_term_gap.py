"""Notebook 02, exercise 1: which terms make the gap between the curves of gap_opening and blocking?

The notebook scores each episode at every φ: R(φ) = cos φ · Σ ego + sin φ · Σ social (the mean
over the AVs of the episode sums). Compare the two decompositions term by term: the difference
of each term's episode sum, gap-opening minus blocking.

Aggressive merge, seed 0 (the notebook's episodes, behind the env's safety mask): the gap-opening
AVs lose 7.1 on ``ego/speed`` (they slow down to open the gap) and win 50.0 on
``social/mission_bonus`` (w = 200 paid once to the AV follower, divided by the 4 AVs of the mean);
the utility terms (``social/cooperation`` −0.8, ``social/sympathy`` −0.4) hardly differ, and no
one crashes. So blocking earns more at φ = 0, and the curves cross where cos φ · Δego + sin φ ·
Δsocial = 0, at φ = 8.2°: from there on the mission bonus makes the gap (29.5 at φ = 45°).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.policies import Blocking, GapOpening
from mixedtraffic.viz import run_rollout


def term_totals(rollout: Rollout) -> dict[str, float]:
    """Episode sum of every reward term, mean over the AVs."""
    series = [rollout.term_series(agent) for agent in range(len(rollout.agents))]
    return {name: float(np.mean([np.nansum(s[name]) for s in series])) for name in series[0]}


def term_gaps(
    seed: int = 0, config: dict[str, Any] | None = None, first: Any = None, second: Any = None
) -> dict[str, float]:
    """Term totals of ``first`` (GapOpening) minus those of ``second`` (Blocking) on one seed,
    largest differences first."""
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", **(config or {})})
    try:
        a = term_totals(run_rollout(env, first or GapOpening(), seed, mask=True, substeps=False))
        b = term_totals(run_rollout(env, second or Blocking(), seed, mask=True, substeps=False))
    finally:
        env.close()
    gaps = {name: a[name] - b[name] for name in a}
    return dict(sorted(gaps.items(), key=lambda item: -abs(item[1])))


def gap_at(gaps: dict[str, float], phi_degrees: float) -> float:
    """R_first(φ) − R_second(φ) = cos φ · Δego + sin φ · Δsocial."""
    phi = math.radians(phi_degrees)
    return math.cos(phi) * gaps["ego"] + math.sin(phi) * gaps["social"]


def crossing_angle(gaps: dict[str, float]) -> float | None:
    """The φ [°] in [0, 90] at which the two curves cross, or None if they do not."""
    ego, social = gaps["ego"], gaps["social"]
    if ego == 0:
        return 0.0
    if ego * social >= 0:  # the same sign at φ = 0 and at φ = 90°
        return None
    return math.degrees(math.atan(-ego / social))


def main() -> None:
    gaps = term_gaps(seed=0)
    print("gap-opening minus blocking, episode sums (mean over the AVs), aggressive merge, seed 0:")
    for name, gap in gaps.items():
        if "/" in name:
            print(f"  {name:22} {gap:+8.2f}")
    print(
        f"  {'ego (all terms)':22} {gaps['ego']:+8.2f}\n  {'social (all terms)':22} "
        f"{gaps['social']:+8.2f}"
    )
    angle = crossing_angle(gaps)
    where = "never" if angle is None else f"at φ = {angle:.1f}°"
    print(f"the curves cross {where}; at φ = 45° gap-opening leads by {gap_at(gaps, 45):.1f}")
    largest = max((n for n in gaps if n.startswith("social/")), key=lambda n: abs(gaps[n]))
    print(f"reading: blocking wins on ego/speed, gap-opening on {largest}, which makes the gap")


if __name__ == "__main__":
    main()
