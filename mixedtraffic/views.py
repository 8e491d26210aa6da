"""Views of the multi-agent env: a single-agent learner view (paper §6) and a PettingZoo one.

- :class:`LearnerView` exposes one AV, the *learner*, as an ordinary single-agent gymnasium env
  (what stable-baselines3 trains). The other AVs, the *partners*, act through
  ``partner_policy(observations, agents) -> actions``, called once per step for all of them
  together (so that a neural partner can batch its forward pass). By default they keep IDLE.
- :class:`MixedTrafficParallelEnv` is a PettingZoo ``ParallelEnv`` with agents
  ``"av_0" .. "av_{N-1}"``. An agent that crashes is terminated and leaves ``agents``; its
  vehicle stays on the road (crashed vehicles brake to a stop) and is sent IDLE.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mixedtraffic.actions import ACTIONS, IDLE
from mixedtraffic.env import MixedTrafficEnv

__all__ = ["IDLE", "LearnerView", "MixedTrafficParallelEnv", "PartnerPolicy"]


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
        self.multi_agent: MixedTrafficEnv = env.unwrapped  # type: ignore[assignment]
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


class MixedTrafficParallelEnv(ParallelEnv[str, np.ndarray, int]):
    """PettingZoo ``ParallelEnv`` view of a mixed-traffic scenario.

    :param scenario: "merge" or "exit"
    :param config: env config overrides
    :param render_mode: None or "rgb_array"
    """

    metadata = {"name": "mixedtraffic_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(
        self,
        scenario: str = "merge",
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.env = MixedTrafficEnv(scenario=scenario, config=config, render_mode=render_mode)
        self.render_mode = render_mode
        count = self.env.config["controlled_vehicles"]
        self.possible_agents = [f"av_{i}" for i in range(count)]
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}

    @functools.cache  # noqa: B019 - PettingZoo wants the same space object
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self.env.observation_space[self._index[agent]]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self.env.action_space[self._index[agent]]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        config_options = None
        if options:
            unknown = sorted(set(options) - {"config"})
            if unknown:
                warnings.warn(
                    f"reset options {unknown} are not used; only 'config' is", stacklevel=2
                )
            config_options = {k: v for k, v in options.items() if k == "config"} or None
        observations, info = self.env.reset(seed=seed, options=config_options)
        self.agents = list(self.possible_agents)
        return (
            {agent: observations[i] for i, agent in enumerate(self.agents)},
            {agent: self._agent_info(info, i) for i, agent in enumerate(self.agents)},
        )

    def step(self, actions: dict[str, int]) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        unknown = sorted(set(actions) - set(self.agents))
        if unknown:
            raise ValueError(f"actions for agents {unknown} that are not alive; alive: {self.agents}")
        joint = tuple(meta_action(actions.get(agent, IDLE), f"actions[{agent!r}]") for agent in self.possible_agents)
        observations, _, terminated, truncated, info = self.env.step(joint)
        alive = list(self.agents)
        obs = {a: observations[self._index[a]] for a in alive}
        rewards = {a: float(info["agents_rewards"][self._index[a]]) for a in alive}
        terminations = {
            a: bool(info["agents_terminated"][self._index[a]]) or terminated for a in alive
        }
        truncations = {a: bool(truncated) for a in alive}
        infos = {a: self._agent_info(info, self._index[a]) for a in alive}
        self.agents = [a for a in alive if not (terminations[a] or truncations[a])]
        return obs, rewards, terminations, truncations, infos

    @staticmethod
    def _agent_info(info: dict[str, Any], index: int) -> dict[str, Any]:
        return {"crashed": info["agents_crashed"][index], "mission": info["mission"]}

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def state(self) -> np.ndarray:
        """Positions and velocities of every vehicle, (n, 4)."""
        scene = self.env.scene()
        return np.concatenate([scene.position, scene.velocity], axis=1)
