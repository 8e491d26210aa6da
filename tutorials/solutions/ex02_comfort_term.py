"""Notebook 02, exercise 3: a ``Comfort`` reward term that penalises |acceleration| linearly.

The term follows the library's pattern (a frozen dataclass with a ``name`` and
``__call__(ctx, agent)``), so it composes with ``+`` and ``*`` and shows up in the reward
decomposition under its name::

    reward = default_reward() - 0.1 * Comfort()
    env = gym.make("mixedtraffic/merge-v0", config={"reward": reward})
    ...
    info["reward_terms"][0]["comfort"]       # -0.1 · |a| of AV 0 over the step
"""

from __future__ import annotations

from dataclasses import dataclass

from mixedtraffic.rewards import RewardContext, RewardTerm, default_reward


@dataclass(frozen=True, repr=False)
class Comfort(RewardTerm):
    """|a| of the AV over the step [m/s²]; subtract it (``- w * Comfort()``) to penalise."""

    name: str = "comfort"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(abs(ctx.acceleration[ctx.agent_slot(agent)]))


def comfortable_reward(weight: float = 0.1) -> RewardTerm:
    """The default reward minus ``weight`` · |acceleration| [per m/s²]."""
    return default_reward() - weight * Comfort()


if __name__ == "__main__":
    print(comfortable_reward())
