"""The PettingZoo view passes PettingZoo's own parallel API test."""

from __future__ import annotations

import numpy as np
from pettingzoo.test import parallel_api_test

import mixedtraffic


def test_pettingzoo_parallel_api() -> None:
    env = mixedtraffic.parallel_env("merge", {"duration": 6})
    parallel_api_test(env, num_cycles=20)


def test_parallel_env_steps_alive_agents_and_drops_crashed_ones() -> None:
    env = mixedtraffic.parallel_env("exit", {"terminate_on": "never", "safety": None})
    observations, infos = env.reset(seed=0)
    assert env.agents == ["av_0", "av_1", "av_2", "av_3"]
    for _ in range(20):
        actions = {agent: 3 for agent in env.agents}  # everybody speeds up: someone crashes
        observations, rewards, terminations, truncations, infos = env.step(actions)
        for agent, done in terminations.items():
            assert done == infos[agent]["crashed"]
        if not env.agents:
            break
    assert set(rewards) <= set(env.possible_agents)
    assert all(isinstance(value, float) for value in rewards.values())
    assert env.state().shape[1] == 4 and np.isfinite(env.state()).all()


def test_views_refuse_actions_that_are_not_meta_action_ids() -> None:
    import gymnasium as gym
    import pytest

    from mixedtraffic.views import LearnerView

    view = LearnerView(gym.make("mixedtraffic/merge-v0", config={"duration": 3, "safety": None}))
    view.reset(seed=0)
    for good in (1, np.int64(3), np.array(4), np.array([0])):  # SB3 passes numpy integers
        view.step(good)
    for bad in (1.9, "2", True, np.float32(1.0), 5, -1, np.array([1, 2])):
        with pytest.raises(ValueError, match="action="):
            view.step(bad)  # type: ignore[arg-type]
    view.partner_policy = lambda observations, agents: [0.5] * len(agents)
    with pytest.raises(ValueError, match="partner action of AV 1"):
        view.step(1)
    env = mixedtraffic.parallel_env("merge", {"duration": 3, "safety": None})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\['av_0'\]=1.7"):
        env.step({"av_0": 1.7})
    env.step({"av_0": np.int64(2)})
