"""Per-agent rewards, paper §5 (placeholder ego utility until the SVO terms land).

The env builds one :class:`RewardContext` per policy step and calls ``reward(ctx, agent)`` for
each AV ``agent`` (an index in agent order). Any callable with that signature may be passed as
the env's ``reward`` config. The default here is the ego utility::

    r_i = speed_weight * clip((v_i - v_low) / (v_high - v_low), 0, 1) + crash_weight * crashed_i
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mixedtraffic.scene import Scene

__all__ = ["EgoUtility", "RewardContext", "default_reward"]


@dataclass(frozen=True, eq=False)
class RewardContext:
    """What a reward term may look at for the current step.

    :param scene: the traffic after the step
    :param actions: (N,) meta-action index each AV executed this step
    :param mission_accomplished_at: simulation time [s] at which the mission vehicle's mission
        was accomplished, or None while it is pending or failed
    :param new_crashes: (n,) vehicles whose crash happened during this step
    :param dt: duration of a policy step [s]
    """

    scene: Scene
    actions: np.ndarray
    mission_accomplished_at: float | None = None
    new_crashes: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    dt: float = 1.0


@dataclass(frozen=True)
class EgoUtility:
    """Normalised speed plus a crash penalty for the ego AV.

    :param speed_range: speeds mapped to 0 and 1 [m/s]
    :param speed_weight: weight of the normalised speed
    :param crash_weight: reward added when the ego has crashed
    """

    speed_range: tuple[float, float] = (20.0, 30.0)  # [m/s]
    speed_weight: float = 1.0
    crash_weight: float = -5.0
    name: str = "ego_utility"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        slot = ctx.scene.agents[agent]
        low, high = self.speed_range
        speed = float(np.clip((ctx.scene.speed[slot] - low) / (high - low), 0.0, 1.0))
        return self.speed_weight * speed + self.crash_weight * float(ctx.scene.crashed[slot])

    def decompose(self, ctx: RewardContext, agent: int) -> dict[str, float]:
        return {self.name: self(ctx, agent)}


def default_reward() -> EgoUtility:
    """The env's default reward."""
    return EgoUtility()
