"""Notebook 02, exercise 3: a ``Comfort`` reward term that penalises |acceleration| linearly.

The term follows the library's pattern (a frozen dataclass with a ``name`` and
``__call__(ctx, agent)``), so it composes with ``+`` and ``*`` and shows up in the reward
decomposition under its name::

    reward = default_reward() - 0.1 * Comfort()
    env = gym.make("mixedtraffic/merge-v0", config={"reward": reward})
    ...
    info["reward_terms"][0]["comfort"]       # -0.1 · |a| of AV 0 over the step

The acceleration over a step is the change of speed over the step's 1 s, so the term's values
can be checked against the AV's recorded speeds: with yielding AVs in the aggressive merge
(seed 0) av_0's comfort values are −0.1 times its speed changes, step after step (``main``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import Yielding
from mixedtraffic.rewards import RewardContext, RewardTerm, default_reward
from mixedtraffic.viz import run_rollout


@dataclass(frozen=True, repr=False)
class Comfort(RewardTerm):
    """|a| of the AV over the step [m/s²]; subtract it (``- w * Comfort()``) to penalise."""

    name: str = "comfort"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(abs(ctx.acceleration[ctx.agent_slot(agent)]))


def comfortable_reward(weight: float = 0.1) -> RewardTerm:
    """The default reward minus ``weight`` · |acceleration| [per m/s²]."""
    return default_reward() - weight * Comfort()


def comfort_check(
    weight: float = 0.1, seed: int = 0, agent: int = 0, config: dict[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One yielding episode with the comfortable reward: (the ``comfort`` term of ``agent`` per
    step, −weight · |Δspeed| / Δt from its recorded speeds), for every step but the last."""
    env = gym.make(
        "mixedtraffic/merge-v0",
        config={"behaviour": "aggressive", **(config or {}), "reward": comfortable_reward(weight)},
    )
    try:
        rollout = run_rollout(env, Yielding(), seed, substeps=False)
    finally:
        env.close()
    comfort = rollout.term_series(agent)["comfort"][:-1]
    speeds = np.array([record.speeds[agent] for record in rollout.steps])
    expected = -weight * np.abs(np.diff(speeds)) / rollout.policy_period
    return comfort, expected


def main() -> None:
    print(comfortable_reward())
    comfort, expected = comfort_check()
    print("av_0 comfort term per step:      ", np.round(comfort, 3))
    print("−0.1 · |Δv| / Δt from its speeds:", np.round(expected, 3))
    print("they agree:", bool(np.allclose(comfort, expected, atol=1e-6)))


if __name__ == "__main__":
    main()
