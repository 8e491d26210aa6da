"""The learner view of the multi-agent env, paper §6: one AV as a single-agent gymnasium env.

:class:`LearnerView` exposes one AV, the *learner*, as an ordinary single-agent gymnasium env
(what stable-baselines3 trains). The other AVs, the *partners*, act through
``partner_policy(observations, agents) -> actions``, called once per step for all of them
together (so that a neural partner can batch its forward pass). By default they keep IDLE.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from mixedtraffic.actions import ACTIONS, IDLE
from mixedtraffic.env.core import MixedTrafficEnv, multi_agent_env

__all__ = ["IDLE", "LearnerView", "PartnerPolicy", "idle_partners", "meta_action"]



PartnerPolicy = Callable[[Sequence[np.ndarray], Sequence[int]], Sequence[int]]
"""``partner_policy(observations, agents) -> actions``: one action per listed partner agent."""


def idle_partners(observations: Sequence[np.ndarray], agents: Sequence[int]) -> list[int]:
    """Partners that keep their lane and speed."""
    return [IDLE] * len(agents)


def meta_action(value: Any, name: str) -> int:
    """``value`` as a meta-action id, or a ValueError naming ``name``.

    Integers (Python or numpy, or a one-element integer array, as SB3 passes them) in
    0..4 are accepted; floats, strings and booleans are refused rather than truncated.
    """
    array = np.asarray(value)
    if array.size == 1 and array.dtype.kind in "iu" and not isinstance(value, bool):
        action = int(array.reshape(()))
        if 0 <= action < len(ACTIONS):
            return action
    raise ValueError(f"{name}={value!r} must be an integer in 0..{len(ACTIONS) - 1} {ACTIONS}")


class LearnerView(gym.Env[np.ndarray, int]):
    """One AV of a :class:`MixedTrafficEnv` as a single-agent env.

    :param env: the multi-agent env (gymnasium-made or not)
    :param learner: index of the learner AV
    :param partner_policy: how the other AVs act (default: IDLE)

    ``step`` returns the learner's own reward and termination, and the full multi-agent info.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        env: gym.Env[Any, Any],
        learner: int = 0,
        partner_policy: PartnerPolicy | None = None,
    ) -> None:
        self.env = env
        self.multi_agent: MixedTrafficEnv = multi_agent_env(env)
        self.agents_count = len(env.action_space)  # type: ignore[arg-type]
        self.learner = learner
        self.partner_policy: PartnerPolicy = partner_policy or idle_partners
        self.observation_space = env.observation_space[0]  # type: ignore[index]
        self.action_space = env.action_space[0]  # type: ignore[index]
        self.render_mode = env.render_mode
        self._observations: tuple[np.ndarray, ...] = ()

    @property
    def learner(self) -> int:
        """Index of the AV the policy controls."""
        return self._learner

    @learner.setter
    def learner(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"learner={value!r} must be an integer in [0, {self.agents_count})")
        if not 0 <= value < self.agents_count:
            raise ValueError(f"learner={value!r} must be in [0, {self.agents_count})")
        self._learner = int(value)

    @property
    def partners(self) -> list[int]:
        """Indices of the AVs driven by the partner policy."""
        return [i for i in range(self.agents_count) if i != self.learner]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        observations, info = self.env.reset(seed=seed, options=options)
        self._observations = tuple(observations)
        return self._observations[self.learner], info

    def step(self, action: int) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        partners = self.partners
        joint = [IDLE] * self.agents_count
        joint[self.learner] = meta_action(action, "action")
        if partners:
            chosen = self.partner_policy([self._observations[i] for i in partners], partners)
            for i, partner_action in zip(partners, chosen, strict=True):
                joint[i] = meta_action(partner_action, f"partner action of AV {i}")
        observations, _, terminated, truncated, info = self.env.step(tuple(joint))
        self._observations = tuple(observations)
        reward = float(info["agents_rewards"][self.learner])
        learner_done = bool(info["agents_terminated"][self.learner]) or terminated
        return self._observations[self.learner], reward, learner_done, truncated, info

    def action_masks(self) -> np.ndarray:
        """(5,) True = safe, for the learner (sb3-contrib's convention)."""
        return np.asarray(self.multi_agent.action_masks()[self.learner])

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
