"""A PettingZoo view of the multi-agent env.

:class:`MixedTrafficParallelEnv` is a PettingZoo ``ParallelEnv`` with agents
``"av_0" .. "av_{N-1}"``. An agent that crashes is terminated and leaves ``agents``; its
vehicle stays on the road (crashed vehicles brake to a stop) and is sent IDLE.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mixedtraffic.actions import IDLE
from mixedtraffic.env.core import MixedTrafficEnv
from mixedtraffic.views.learner import meta_action

__all__ = ["MixedTrafficParallelEnv"]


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
            raise ValueError(
                f"actions for agents {unknown} that are not alive; alive: {self.agents}"
            )
        joint = tuple(
            meta_action(actions.get(agent, IDLE), f"actions[{agent!r}]")
            for agent in self.possible_agents
        )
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
