"""MixedTrafficEnv: spaces, per-agent outputs, scenarios, missions, validation and seeding."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mixedtraffic  # noqa: F401  (registers the ids)
from mixedtraffic.env import multi_agent_env
from mixedtraffic.policies import Blocking, KeepHeadway, Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.scene import AV, HV, MISSION
from mixedtraffic.traffic.behaviours import HumanDriver
from mixedtraffic.traffic.scenarios import AutonomousVehicle, MissionDriver
from mixedtraffic.views import LearnerView

SCENARIOS = ("merge", "exit")


def make(scenario: str, **config: Any) -> gym.Env:
    return gym.make(f"mixedtraffic/{scenario}-v0", config=config)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_defaults_spaces_and_vehicle_mix(scenario: str) -> None:
    env = make(scenario)
    obs, info = env.reset(seed=0)
    unwrapped = env.unwrapped
    assert len(obs) == 4 and env.observation_space.contains(obs)
    assert env.action_space == gym.spaces.Tuple([gym.spaces.Discrete(5)] * 4)
    vehicles = unwrapped.road.vehicles
    assert sum(isinstance(v, AutonomousVehicle) for v in vehicles) == 4
    assert sum(isinstance(v, HumanDriver) for v in vehicles) == 18
    assert sum(isinstance(v, MissionDriver) for v in vehicles) == 1
    for lane in unwrapped.road.network.lanes_list():
        assert lane.speed_limit is not None  # set explicitly, never highway-env's default
    assert {round(lane.speed_limit) for lane in unwrapped.road.network.lanes_list()} <= {25, 30}
    assert all(h.target_speed == 30.0 for h in unwrapped.humans)  # v0
    assert info["mission"] == {"status": "pending", "step": None, "time": None}


def test_merge_mission_vehicle_starts_on_the_ramp_and_exit_one_in_the_left_lane() -> None:
    merge = make("merge").unwrapped
    merge.reset(seed=1)
    assert merge.mission_vehicle.lane_index[:2] == ("j", "k")
    exit_env = make("exit").unwrapped
    exit_env.reset(seed=1)
    assert exit_env.mission_vehicle.lane_index == ("0", "1", 0)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_avs_are_interleaved_with_humans_near_the_mission_vehicle(scenario: str) -> None:
    env = make(scenario).unwrapped
    env.reset(seed=2)
    scene = env.scene()
    right = scene.lane == env.config["lanes_count"] - 1
    order = np.argsort(-scene.position[:, 0])
    kinds = [int(k) for k in scene.kind[order][right[order]]]
    first, last = kinds.index(AV), len(kinds) - 1 - kinds[::-1].index(AV)
    assert HV in kinds[first:last]  # an HV between two AVs
    mission_x = scene.position[scene.mission_slot, 0]
    assert np.min(np.abs(scene.position[scene.agents, 0] - mission_x)) < 60.0


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_per_agent_outputs(scenario: str) -> None:
    env = make(scenario, terminate_on="never")
    env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step((1, 1, 1, 1))
    assert len(info["agents_rewards"]) == 4 and len(info["agents_terminated"]) == 4
    assert reward == pytest.approx(np.mean(info["agents_rewards"]))
    assert len(info["reward_terms"]) == 4 and "svo" in info["reward_terms"][0]
    assert info["safety"]["mask"].shape == (4, 5)
    assert env.unwrapped.action_masks().shape == (4, 5)
    assert not terminated and not truncated
    assert isinstance(info["crashed"], tuple)


def test_rewards_differ_between_agents() -> None:
    env = make("merge")
    env.reset(seed=4)
    _, _, _, _, info = env.step((3, 4, 1, 1))
    assert len(set(np.round(info["agents_rewards"], 9))) > 1


def test_episode_is_truncated_at_duration() -> None:
    env = make("merge", duration=3, terminate_on="never", safety=None)
    env.reset(seed=0)
    flags = [env.step((4, 4, 4, 4))[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_a_crash_terminates_as_configured() -> None:
    def run(rule: str) -> tuple[bool, dict[str, Any]]:
        env = make("merge", terminate_on=rule, safety=None)
        env.reset(seed=5)
        for _ in range(20):
            _, _, terminated, truncated, info = env.step((3, 3, 3, 3))  # all AVs speed up
            if terminated or truncated:
                break
        return terminated, info

    terminated, info = run("av_crash")
    assert terminated and any(info["agents_crashed"])
    assert any(vid.startswith("av_") for vid in info["crashed"])
    assert all(
        t for t, c in zip(info["agents_terminated"], info["agents_crashed"], strict=True) if c
    )
    terminated, info = run("never")
    assert not terminated and info["crashed"]


def _mission_outcomes(scenario: str, policy: Any, seeds: range) -> list[str]:
    env = make(scenario, behaviour="moderate", safety=None)
    outcomes = []
    for seed in seeds:
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(policy(env.unwrapped.scene()))
            done = terminated or truncated
        outcomes.append(info["mission"]["status"])
    return outcomes


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_mission_succeeds_when_avs_yield_and_fails_when_they_block(scenario: str) -> None:
    seeds = range(8)
    yielding = _mission_outcomes(scenario, Yielding(), seeds)
    blocking = _mission_outcomes(scenario, Blocking(), seeds)
    assert yielding.count("accomplished") >= 6, yielding
    assert blocking.count("failed") >= 6, blocking
    assert "pending" not in yielding + blocking  # always resolved by the end


def test_mission_event_records_when_it_happened() -> None:
    env = make("merge", behaviour="moderate", safety=None)
    env.reset(seed=0)
    policy, step = Yielding(), 0
    while True:
        step += 1
        _, _, terminated, truncated, info = env.step(policy(env.unwrapped.scene()))
        if info["mission"]["status"] != "pending" or terminated or truncated:
            break
    assert info["mission"]["status"] == "accomplished"
    assert info["mission"]["step"] == step and info["mission"]["time"] == pytest.approx(step)
    assert env.unwrapped.scene().kind[env.unwrapped.scene().mission_slot] == MISSION


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_trajectory(scenario: str) -> None:
    def rollout(seed: int) -> np.ndarray:
        env = make(scenario, terminate_on="never", safety=None)
        env.reset(seed=seed)
        rng = np.random.default_rng(0)
        states = []
        for _ in range(6):
            env.step(tuple(int(a) for a in rng.integers(5, size=4)))
            scene = env.unwrapped.scene()
            states.append(np.concatenate([scene.position.ravel(), scene.speed]))
        return np.array(states)

    np.testing.assert_array_equal(rollout(7), rollout(7))
    assert not np.array_equal(rollout(7), rollout(8))


def test_kinematics_observation_is_relative_to_each_agent() -> None:
    env = make("merge")
    obs, _ = env.reset(seed=0)
    scene = env.unwrapped.scene()
    model = env.unwrapped._observation_model
    for i, slot in enumerate(scene.agents):
        rows = obs[i][1:][obs[i][1:, 0] == 1]
        assert rows.shape[0] > 0
        distances = np.hypot(rows[:, 1], rows[:, 2]) * model.perception_range
        assert np.all(np.diff(distances) >= -1e-6)  # nearest first
        assert np.all(distances <= model.perception_range)
        assert obs[i][0, 3] == pytest.approx(scene.velocity[slot, 0] / model.speed_scale)
        assert rows[:, 5:].sum(axis=1) == pytest.approx(1.0)  # exactly one vehicle type


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"controlled_vehicles": -1}, "controlled_vehicles=-1"),
        ({"humans_count": 0}, "humans_count=0"),
        ({"humans_count": 400}, "too many vehicles"),
        ({"behaviour": "reckless"}, "behaviour='reckless'"),
        ({"behaviour": {"lateral": 2.0, "longitudinal": 0.5}}, "lateral=2.0"),
        ({"colour": "red"}, "unknown config keys \\['colour'\\]"),
        ({"terminate_on": "sometimes"}, "terminate_on='sometimes'"),
        ({"observation": {"type": "lidar"}}, "type='lidar'"),
        ({"observation": {"vehicles_count": 0}}, "vehicles_count=0"),
        ({"lanes_count": 0}, "lanes_count=0"),
        ({"policy_frequency": 4}, "simulation_frequency=15 must be a multiple"),
        ({"safety": {"threshold": -1}}, "threshold=-1"),
        ({"safety": {"ttc": 2}}, "unknown keys \\['ttc'\\]"),
        ({"reward": 3}, "reward=3"),
        ({"safety": SafetyMask(target_speeds=(15, 20, 25, 30, 35))}, "must equal av_target_speeds"),
        ({"initial_speed": float("inf")}, "initial_speed=inf must be a positive number <= 100"),
        ({"initial_speed": 1e308}, "initial_speed=1e\\+308"),
        ({"spawn_spacing": float("inf")}, "spawn_spacing=inf"),
        ({"duration": float("nan")}, "duration=nan"),
        ({"duration": float("inf"), "terminate_on": "never"}, "duration=inf"),
        ({"speed_limit": "30"}, "speed_limit='30'"),
        ({"controlled_vehicles": 1_000_000}, "controlled_vehicles=1000000 must be in \\[1, 64\\]"),
        ({"simulation_frequency": 10**9}, "simulation_frequency=1000000000"),
        ({"av_target_speeds": [10.0, float("nan"), 30.0]}, "av_target_speeds="),
        ({"av_target_speeds": ["a", "b"]}, "av_target_speeds=\\['a', 'b'\\]"),
        ({"av_target_speeds": [{}]}, "av_target_speeds=\\[\\{\\}\\]"),
        ({"av_target_speeds": "1020"}, "av_target_speeds='1020'"),
        ({"av_target_speeds": [10.0, 500.0]}, "in \\[0, 100\\]"),
    ],
)
def test_bad_config_names_the_key_and_what_is_allowed(config: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make("merge", **config)


def test_unknown_scenario_is_rejected() -> None:
    with pytest.raises(ValueError, match="scenario='roundabout'"):
        mixedtraffic.MixedTrafficEnv(scenario="roundabout")


def test_nested_config_is_merged_not_replaced() -> None:
    env = make("merge", observation={"vehicles_count": 4})
    obs, _ = env.reset(seed=0)
    assert obs[0].shape == (5, 8)
    assert env.unwrapped.config["observation"]["perception_range"] == 100.0


@pytest.mark.parametrize("action", [(1, 1, 1), (1, 1, 1, 1, 1), (1, 1, 1, 7), (1, 1, 1, 1.5), 3])
def test_bad_actions_are_rejected_not_ignored(action: Any) -> None:
    env = make("merge")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_graded_behaviour_and_custom_counts() -> None:
    env = make("exit", behaviour=0.7, controlled_vehicles=2, humans_count=10, lanes_count=3)
    obs, _ = env.reset(seed=0)
    assert len(obs) == 2
    others = {
        h.behaviour.name for h in env.unwrapped.humans if h is not env.unwrapped.mission_vehicle
    }
    assert others == {"graded(lateral=0.7, longitudinal=0.7)"}


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_mission_driver_has_its_own_behaviour(scenario: str) -> None:
    """By default a moderate driver, whatever the traffic draws; "traffic" draws it like the
    rest."""
    for seed in range(3):
        env = make(scenario, behaviour="conservative")
        env.reset(seed=seed)
        assert env.unwrapped.mission_vehicle.behaviour.name == "moderate"
        assert env.unwrapped.mission_vehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED == 6.0
    env = make(scenario, behaviour="conservative", mission_behaviour="aggressive")
    env.reset(seed=0)
    assert env.unwrapped.mission_vehicle.behaviour.name == "aggressive"
    env = make(scenario, behaviour="conservative", mission_behaviour="traffic")
    env.reset(seed=0)
    assert env.unwrapped.mission_vehicle.behaviour.name == "conservative"


@pytest.mark.parametrize("value", ["mixed", "reckless", 3, None])
def test_a_bad_mission_behaviour_is_named(value: Any) -> None:
    with pytest.raises(ValueError, match="mission_behaviour"):
        make("merge", mission_behaviour=value)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_gymnasium_env_checker_passes_on_the_learner_view(scenario: str) -> None:
    view = LearnerView(make(scenario, duration=5), learner=1)
    check_env(view, skip_render_check=True)


def test_learner_view_returns_the_learners_reward_and_drives_partners() -> None:
    seen: list[list[int]] = []

    def partners(observations: Any, agents: Any) -> list[int]:
        seen.append(list(agents))
        return [4] * len(agents)

    view = LearnerView(make("merge"), learner=2, partner_policy=partners)
    view.reset(seed=0)
    _, reward, _, _, info = view.step(3)
    assert seen == [[0, 1, 3]]
    assert info["action"] == (4, 4, 3, 4)
    assert reward == info["agents_rewards"][2]
    with pytest.raises(ValueError, match="learner=4"):
        view.learner = 4


def test_keep_headway_policy_is_safer_than_always_faster() -> None:
    env = make("merge", behaviour="aggressive", safety=None)
    crashes = {"keep": 0, "faster": 0}
    for seed in range(4):
        for name in crashes:
            env.reset(seed=seed)
            done = False
            while not done:
                action = KeepHeadway()(env.unwrapped.scene()) if name == "keep" else (3,) * 4
                _, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            crashes[name] += any(info["agents_crashed"])
    assert crashes["keep"] < crashes["faster"]


def test_a_students_reward_term_works_end_to_end_in_the_env() -> None:
    from dataclasses import dataclass

    from mixedtraffic.rewards import RewardContext, RewardTerm, default_reward

    @dataclass(frozen=True, repr=False)
    class HarshBraking(RewardTerm):
        threshold: float = 3.0  # [m/s²]
        name: str = "harsh_braking"

        def __call__(self, ctx: RewardContext, agent: int) -> float:
            return float(-ctx.acceleration[ctx.agent_slot(agent)] > self.threshold)

    env = make("merge", reward=default_reward() - 1.0 * HarshBraking(), terminate_on="never")
    env.reset(seed=0)
    _, _, _, _, cruise = env.step((1, 1, 1, 1))
    _, _, _, _, brake = env.step((4, 4, 4, 4))  # SLOWER: -5 m/s set-point, braking > 3 m/s²
    assert [terms["harsh_braking"] for terms in cruise["reward_terms"]] == [0.0] * 4
    assert [terms["harsh_braking"] for terms in brake["reward_terms"]] == [-1.0] * 4
    plain = make("merge", terminate_on="never")
    plain.reset(seed=0)
    plain.step((1, 1, 1, 1))
    _, _, _, _, plain_brake = plain.step((4, 4, 4, 4))
    np.testing.assert_allclose(
        np.array(brake["agents_rewards"]), np.array(plain_brake["agents_rewards"]) - 1.0
    )


def test_numpy_scalars_are_accepted_where_python_numbers_are() -> None:
    env = make(
        "merge",
        controlled_vehicles=np.int64(2),
        humans_count=np.int32(6),
        initial_speed=np.float32(25.0),
        duration=np.float64(3.0),
        spawn_spacing=np.float32(25.0),
    )
    env.reset(seed=0)
    env.step((1, 1))


@pytest.mark.parametrize(
    ("value", "error"),
    [(None, TypeError), ("1", TypeError), (True, TypeError), (np.array([1.0, 2.0]), TypeError),
     (float("nan"), ValueError), (np.float32("inf"), ValueError)],
)
def test_a_reward_that_returns_no_finite_number_is_named(value: Any, error: type) -> None:
    env = make("merge", reward=lambda ctx, agent: value, duration=3)
    env.reset(seed=0)
    with pytest.raises(
        error, match="the reward returned .* for agent 0; it must return a finite number"
    ):
        env.step((1, 1, 1, 1))


def test_rewards_may_be_numpy_numbers() -> None:
    for value in (np.float32(0.5), np.int64(2), np.array(1.5)):
        env = make("merge", reward=lambda ctx, agent, value=value: value, duration=3)
        env.reset(seed=0)
        _, reward, *_ = env.step((1, 1, 1, 1))
        assert reward == pytest.approx(float(value))


@pytest.mark.parametrize("config", [[("duration", 3)], 0, False, [], "duration=3", 1.5])
def test_a_config_that_is_not_a_dict_is_refused(config: Any) -> None:
    with pytest.raises(TypeError, match="must be a dict of config keys or None"):
        mixedtraffic.MixedTrafficEnv("merge", config=config)
    with pytest.raises(TypeError, match="must be a dict of config keys or None"):
        gym.make("mixedtraffic/merge-v0", config=config)


@pytest.mark.parametrize(
    ("scenario", "spawn", "humans_range"),
    [("merge", "interleaved", range(40, 60, 2)), ("exit", "interleaved", range(40, 60, 2)),
     ("merge", "avs_ahead", range(18, 34, 2)), ("exit", "avs_ahead", range(14, 30, 2))],
)  # fmt: skip
def test_a_config_that_fits_the_road_fits_it_for_every_seed(
    scenario: str, spawn: str, humans_range: range
) -> None:
    """Near the road's capacity the construction refuses the config, or every seed resets."""
    refused = accepted = 0
    for humans in humans_range:
        try:
            config = {"humans_count": humans, "lanes_count": 2, "spawn": spawn}
            env = mixedtraffic.MixedTrafficEnv(scenario, config=config)
        except ValueError as error:
            assert "too many vehicles" in str(error) and "humans_count" in str(error)
            refused += 1
            continue
        accepted += 1
        for seed in range(30):
            env.reset(seed=seed)  # never "too many vehicles" for an unlucky seed
    assert refused and accepted  # the range straddles the capacity


@pytest.mark.parametrize("scenario", ["merge", "exit"])
def test_a_scenario_needs_only_the_config_random_generator_and_road_of_its_host(
    scenario: str,
) -> None:
    """A stand-in host with the three things of ``ScenarioHost`` gets the env's own traffic."""
    from types import SimpleNamespace

    from gymnasium.utils.seeding import np_random

    from mixedtraffic.traffic.behaviours import resolve_behaviour, sample_behaviours

    env = make(scenario)
    env.reset(seed=3)
    multi_agent = multi_agent_env(env)
    host = SimpleNamespace(config=dict(multi_agent.config), np_random=np_random(3)[0], road=None)
    host.road = multi_agent.scenario.make_road(host)
    behaviours = sample_behaviours(
        resolve_behaviour(host.config["behaviour"]), host.config["humans_count"], host.np_random
    )
    avs, humans, mission = multi_agent.scenario.make_vehicles(host, behaviours)
    np.testing.assert_allclose(
        [v.position for v in avs], [v.position for v in multi_agent.agents_vehicles]
    )
    assert [h.behaviour for h in humans] == [
        v.behaviour
        for v in multi_agent.road.vehicles
        if isinstance(v, HumanDriver) and v is not multi_agent.mission_vehicle
    ]
    np.testing.assert_allclose(mission.position, multi_agent.mission_vehicle.position)


def test_multi_agent_env_names_what_a_foreign_env_wraps() -> None:
    assert isinstance(multi_agent_env(make("merge")), mixedtraffic.MixedTrafficEnv)
    with pytest.raises(TypeError, match="must wrap a MixedTrafficEnv.*CartPoleEnv"):
        multi_agent_env(gym.make("CartPole-v1"))
