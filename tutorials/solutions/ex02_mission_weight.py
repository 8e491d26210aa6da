"""Notebook 02, exercise 2: below which mission bonus weight w does gap opening stop earning more?

Score the notebook's episodes with
``SVOReward.from_degrees(45, social=social_sum(mission_weight=w))`` and compare the gap-opening and
blocking returns (mean over the AVs of the episode sum of R_i). Scripted policies do not read their
reward, so the episodes are the same at every w and each return is linear in w (the bonus is w times
a count when ``mission_exponent = 0``). Two weights give the line; the break-even weight is where
the two lines meet, checked by rerunning just below and just above it.

Aggressive merge, seed 0, behind the env's safety mask: gap opening earns more from w = 33.1 on
(below it blocking's speed wins). With ``mission_credit="nearby"`` the break-even falls to 11.0:
the bonus is paid to every AV near the merging car when it merges, here three of the four, not
only to the follower. On seeds 0–4 the gap-opening AVs get the car in every time; the break-even
is 32.8–46.0 with the follower credit and 10.9–15.3 with the nearby one.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import Blocking, GapOpening
from mixedtraffic.rewards import DEFAULT_MISSION_WEIGHT, SVOReward, social_sum
from mixedtraffic.viz import run_rollout

PHI_DEGREES = 45.0


def mean_returns(
    weight: float,
    credit: str = "follower",
    seeds: Iterable[int] = (0,),
    config: dict[str, Any] | None = None,
    phi_degrees: float = PHI_DEGREES,
) -> dict[str, float]:
    """Mean over seeds and AVs of the episode return of each scripted policy at mission weight w."""
    reward = SVOReward.from_degrees(
        phi_degrees, social=social_sum(mission_weight=weight, mission_credit=credit)
    )
    env = gym.make(
        "mixedtraffic/merge-v0",
        config={"behaviour": "aggressive", **(config or {}), "reward": reward},
    )
    seeds = list(seeds)
    result = {}
    try:
        for name, policy in (("gap-opening", GapOpening()), ("blocking", Blocking())):
            returns = [
                run_rollout(env, policy, seed, mask=True, substeps=False).metrics()["av_return"]
                for seed in seeds
            ]
            result[name] = float(np.mean(returns))
    finally:
        env.close()
    return result


def break_even_weight(
    credit: str = "follower", seeds: Iterable[int] = (0,), config: dict[str, Any] | None = None
) -> float | None:
    """The w at which gap opening and blocking earn the same; None if gap opening never earns more.

    0.0 when gap opening earns more already without a bonus.
    """
    seeds = list(seeds)
    low = mean_returns(0.0, credit, seeds, config)
    high = mean_returns(DEFAULT_MISSION_WEIGHT, credit, seeds, config)
    lead_low = low["gap-opening"] - low["blocking"]
    lead_high = high["gap-opening"] - high["blocking"]
    slope = (lead_high - lead_low) / DEFAULT_MISSION_WEIGHT  # lead gained per unit of w
    if lead_low > 0:
        return 0.0
    if slope <= 1e-12:
        return None
    return -lead_low / slope


def main() -> None:
    for credit in ("follower", "nearby"):
        w = break_even_weight(credit, seeds=[0])
        if w is None:
            print(f"{credit:8} credit, seed 0: gap opening never earns more")
            continue
        below, above = mean_returns(w - 1, credit), mean_returns(w + 1, credit)
        print(
            f"{credit:8} credit, seed 0: break-even w = {w:.1f}; at w = {w - 1:.1f} gap opening "
            f"{below['gap-opening']:.2f} vs blocking {below['blocking']:.2f}, at w = {w + 1:.1f} "
            f"{above['gap-opening']:.2f} vs {above['blocking']:.2f}"
        )
    for credit in ("follower", "nearby"):
        per_seed = [break_even_weight(credit, seeds=[seed]) for seed in range(5)]
        shown = ", ".join("never" if w is None else f"{w:.1f}" for w in per_seed)
        print(f"{credit:8} credit, seeds 0-4: break-even w = {shown}")
    print("reading: below the break-even w the bonus no longer pays for the speed the gap costs")


if __name__ == "__main__":
    main()
